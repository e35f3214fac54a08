"""The checks on where a run starts (``testbed.build._check_start``), each refusal line whole:
robots closer than two body radii (touching is allowed), an obstacle overlapping a robot
(touching is allowed; the field is the obstacle's own index among discs and boxes), a plate that
does not cover every deck in the plate's own frame (it turns with the path's start heading), and
a payload with an extent that is not > 0."""

import math

import pytest

from testbed.build import prepare, robot_geometry
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario

R = robot_geometry().body_radius_m      # 0.15 m, as the shipped URDF gives it (to the last bit)
TWO = {"robots.count": 2, "formation.shape": "line", "formation.spacing": 0.5}


def _refusal(overrides, name="paper_fig2"):
    with pytest.raises(ScenarioError) as caught:
        prepare(load_scenario(name, overrides))
    return caught.value.field_path, caught.value.message


def test_robots_closer_than_two_radii_are_refused_naming_the_closest_pair_and_touching_ones_start():
    three = {**TWO, "robots.count": 3, "robots.start": [[1, 2, 0], [1.5, 2.2, 0], [1.52, 1.95, 0]]}
    assert _refusal(three) == ("robots.start", "robots 1 and 2 start 0.251 m apart (centre to centre), closer than "
                                               "two robot radii (0.3 m)")
    touching = prepare(load_scenario("paper_fig2", {**TWO, "robots.start": [[0, 0, 0], [2 * R, 0, 0]]}))
    assert touching.start_pose[1, 0] - touching.start_pose[0, 0] == 2 * R


def test_an_obstacle_on_a_robot_is_refused_by_its_own_index_and_one_touching_it_is_not():
    start = {**TWO, "robots.start": [[0, 0, 0], [1.0, 0.5, 0]]}
    obstacles = [{"box": {"center": [5, 5], "size": [1, 1]}}, {"at": [9, 9], "radius": 0.2},
                 {"at": [1.1, 0.4], "radius": 0.2}]
    assert _refusal({**start, "obstacles": obstacles}) == ("obstacles.2", "overlaps robot 1 at its start pose (1, 0.5)")
    on_a_box = [{"at": [9, 9], "radius": 0.2}, {"box": {"center": [0.2, -0.1], "size": [0.5, 0.5]}}]
    assert _refusal({**start, "obstacles": on_a_box}) == ("obstacles.1", "overlaps robot 0 at its start pose (0, 0)")
    # rims exactly touching (clearance 0.0 to the last bit): a disc 0.75 m off with radius 0.6, a box 0.15 m off
    touching = [{"at": [0.75, 0.0], "radius": 0.6}, {"box": {"center": [-0.65, 0.0], "size": [1.0, 1.0]}}]
    prepare(load_scenario("paper_fig2", {**TWO, "robots.start": [[0, 0, 0], [0, 4, 0]], "obstacles": touching}))


@pytest.mark.parametrize("heading_deg", [0.0, 30.0], ids=["along_x", "turned_30"])
def test_a_plate_too_small_is_refused_with_the_size_it_needs_in_its_own_frame(heading_deg):
    """The plate starts turned to the path's start heading and the formation with it: the size it
    needs is the same at any heading, 2 (max |offset| + deck radius) along each of its axes."""
    c, s = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    path = {"type": "line", "points": [[1, 2], [1 + 5 * c, 2 + 5 * s]]}
    assert _refusal({"payload.size": [1.0, 1.4, 0.05], "path": path}, "carry_triangle") == (
        "payload.size", "a 1 × 1.4 m plate does not cover robot 0's deck; it needs at least 1.39 × 1.24 m")
    assert _refusal({"payload.size": [1.4, 1.2, 0.05], "path": path}, "carry_triangle") == (
        "payload.size", "a 1.4 × 1.2 m plate does not cover robot 1's deck; it needs at least 1.39 × 1.24 m")
    prepare(load_scenario("carry_triangle", {"payload.size": [1.3948, 1.2401, 0.05], "path": path}))  # just covers


def test_a_payload_extent_that_is_not_positive_is_refused():
    assert _refusal({"payload.size": [1.4, 1.4, 0.0]}, "carry_triangle") == ("payload.size.2", "thickness must be > 0")
    push = {"payload.size": [0.4, 0.8, -0.1], "backend": "kinematic"}
    assert _refusal(push, "push_line") == ("payload.size", "every extent must be > 0")
