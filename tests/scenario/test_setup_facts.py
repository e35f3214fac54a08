"""The scene's facts a setup gives its observers (``testbed.build.Setup`` from ``prepare``): where
the payload starts and should end, pushers lined up a gap behind the crate, the obstacles as
discs and boxes with each clearance column's scenario index, the saturation limits, and the type
name of each plug-in section."""

import math

import numpy as np
import pytest

from testbed.build import prepare
from testbed.scenario import load_scenario

PATH = {"type": "line", "points": [[1, 2], [5, 5]]}      # heading atan2(3, 4), leader starting off the origin


def _setup(name, **over):
    return prepare(load_scenario(name, {"backend": "kinematic", **over}))


def test_a_carried_plate_starts_over_the_robots_centroid_turned_to_the_path_and_ends_at_its_end():
    setup = _setup("carry_triangle", path=PATH, **{"payload.size": [1.4, 1.4, 0.05]})
    x, y, yaw = setup.payload_start
    np.testing.assert_allclose([x, y], setup.start_pose[:, :2].mean(axis=0), atol=1e-15)
    assert yaw == pytest.approx(math.atan2(3, 4), abs=1e-15)
    np.testing.assert_allclose(setup.goal, [5, 5], atol=1e-12)
    given = _setup("carry_triangle", path=PATH, **{"payload.goal": [4.5, 4.0]})
    assert given.goal.tolist() == [4.5, 4.0] and given.goal.dtype == np.float64


def test_pushers_start_a_gap_behind_the_crates_rear_face_and_the_crate_at_the_leader():
    setup = _setup("push_line", path=PATH, **{"payload.size": [0.6, 0.8, 0.3], "payload.gap": 0.04})
    # in the path frame the crate's rear face is 0.3 m behind the leader; the rims 0.04 m behind that
    front = setup.formation.offsets[:, 0].max()
    assert front == pytest.approx(-(0.3 + setup.geometry.body_radius_m + 0.04), abs=1e-12)
    np.testing.assert_allclose(setup.formation.offsets[:, 1], [-0.225, 0.225], atol=1e-12)   # across, unchanged
    np.testing.assert_allclose(setup.payload_start, [1, 2, math.atan2(3, 4)], atol=1e-12)
    assert setup.formation.evaluate(setup.formation.offsets).value == pytest.approx(0.0, abs=1e-20)


def test_obstacles_are_split_into_discs_and_boxes_and_each_column_names_its_scenario_index():
    obstacles = [{"box": {"center": [6, -3], "size": [1, 0.5], "yaw": 90}}, {"at": [4, 3], "radius": 0.25},
                 {"box": {"center": [-6, 3], "size": [2, 0.5]}}, {"at": [-4, 5], "radius": 0.5}]
    setup = _setup("carry_triangle", obstacles=obstacles, **{"payload.mode": "none"})
    assert setup.obstacles.tolist() == [[4, 3, 0.25], [-4, 5, 0.5]]
    np.testing.assert_allclose(setup.boxes, [[6, -3, 1, 0.5, math.pi / 2], [-6, 3, 2, 0.5, 0]], atol=1e-15)
    assert setup.obstacle_fields == [1, 3, 0, 2]
    bare = _setup("carry_triangle", **{"payload.mode": "none"})
    assert bare.obstacles.shape == (0, 3) and bare.boxes.shape == (0, 5) and bare.obstacle_fields == []


def test_the_limits_are_the_robots_and_each_section_keeps_its_type_name():
    setup = _setup("paper_fig2", **{"robots.max_speed": 0.8, "robots.max_turn_rate": 2.5, "tracker.type": "kanayama"})
    assert setup.limits == (0.8, 2.5) and setup.robot_radius == setup.geometry.body_radius_m
    assert setup.types == {"coordinator": "paper", "tracker": "kanayama", "safety": "none"}
    assert setup.payload_start is None and setup.goal is None and setup.plan is None
