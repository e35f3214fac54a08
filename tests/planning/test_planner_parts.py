"""The planner's steps after the search, on states given by hand (no OMPL): the Dubins pieces merged
into segments, the translating frame's points deduplicated and rounded, the verification done at the
formation's fixed heading, a plan's poses and what ``plan.json`` holds."""

import math

import numpy as np
import pytest

from controllers.paths import ReferencePath
from testbed.errors import ScenarioError
from testbed.planning.footprint import Footprint, ShapelyChecker, clearance
from testbed.planning.planner import (
    VERIFY_STEP_M,
    Plan,
    _dedupe,
    _merge,
    _to_path,
    formation_poses,
)

NO_DISCS = np.zeros((0, 3))
NO_BOXES = np.zeros((0, 5))
# one robot 0.5 m ahead of the leader: which way the formation faces moves it
AHEAD = Footprint(np.array([[0.5, 0.0, 0.1]]), NO_BOXES, 0.02)


def test_merge_joins_runs_of_one_curvature_and_drops_empty_pieces_anywhere():
    assert _merge([(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)]) == [(6.0, 0.0)]
    assert _merge([(0.5, 2.0), (1.0, 0.0), (2.0, 0.0)]) == [(0.5, 2.0), (3.0, 0.0)]
    assert _merge([(0.5, 2.0), (0.0, 0.0), (1e-9, 1.0), (1.0, -2.0), (0.25, -2.0), (1.0, 0.0)]) == \
        [(0.5, 2.0), (1.25, -2.0), (1.0, 0.0)]   # a piece of 1e-9 m or less is empty
    assert _merge([(1.0, 0.5), (1.0, -0.5)]) == [(1.0, 0.5), (1.0, -0.5)]


def test_dedupe_keeps_the_first_point_and_drops_only_repeats_within_a_micrometre():
    points = np.array([[1.0, 0.0], [1.0, 0.0], [1.0 + 1e-6, 0.0], [1.5, 0.0], [1.5, 0.5], [1.5, 0.5 + 5e-7]])
    assert _dedupe(points).tolist() == [[1.0, 0.0], [1.5, 0.0], [1.5, 0.5]]


def test_dubins_states_become_one_tangent_continuous_path_through_every_state():
    states = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 1.0, 0.5 * math.pi], [3.0, 2.5, 0.5 * math.pi]])
    path, segments, radius, gap = _to_path(states, AHEAD, NO_DISCS, NO_BOXES, "path", 0.0, 1.0, states[0])
    assert radius == 1.0 and gap == math.inf
    assert segments == [(2.0, 0.0), pytest.approx((0.5 * math.pi, 1.0)), pytest.approx((1.5, 0.0))]
    assert path.length == pytest.approx(3.5 + 0.5 * math.pi)
    for state in states:   # every planner state is on the path, with its heading
        s = np.linspace(0.0, path.length, 20001)
        k = np.argmin(np.hypot(*(path.position(s) - state[:2]).T))
        assert np.hypot(*(path.position(s[k]) - state[:2])) < 1e-3
        assert abs(math.remainder(float(path.heading(s[k])) - state[2], 2 * math.pi)) < 1e-3


def test_the_translating_frame_is_verified_at_the_start_heading():
    """The robot ahead of the leader passes a post 0.3 m beside the straight way only when the formation
    faces along the way: turned a quarter, it would hit the post. So a plan facing along x verifies and
    one facing y (the same points) does not."""
    post = np.array([[1.0, 0.45, 0.1]])
    points = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    path, segments, radius, gap = _to_path(points, AHEAD, post, NO_BOXES, "translating", 0.0, 0.5, (0, 0, 0))
    assert gap == pytest.approx(0.45 - 0.2 - 0.02) and segments == [(2.0, 0.0)]
    assert _to_path(points, AHEAD, post, NO_BOXES, "translating", 0.5 * math.pi, 0.5, (0, 0, 0)) is None


def test_corners_are_rounded_with_the_largest_halved_radius_that_fits_and_verifies():
    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])     # a right-angle corner, legs of 1 m
    path, segments, radius, gap = _to_path(points, AHEAD, NO_DISCS, NO_BOXES, "translating", 0.0, 4.0, (0, 0, 0))
    assert radius == 1.0                           # 4 and 2 m arcs need longer legs than 1 m
    assert [k for _, k in segments] == [1.0]       # the whole corner is one quarter arc of radius 1
    with pytest.raises(ScenarioError, match="same point") as error:
        _to_path(np.array([[1.0, 1.0], [1.0, 1.0]]), AHEAD, NO_DISCS, NO_BOXES, "translating", 0.0, 1.0, (1, 1, 0))
    assert error.value.field_path == "path.goal"


def _plan(path, frame, heading, footprint=AHEAD):
    return Plan(path, frame, "rrtstar", 3, (0.0, 0.0, 0.0), (3.0, 4.0, 0.0), np.zeros((2, 3)), [(1.0, 0.0)],
                1.0, heading, 0.25, 0.1, footprint.margin, footprint)


ARC = ReferencePath((0.0, 0.0), 0.0, [(1.0, 0.0), (0.5 * math.pi, 2.0), (1.0, 0.0)])


def test_a_plans_poses_are_the_verifiers_for_its_frame_heading_and_reach():
    plan = _plan(ARC, "translating", 0.7)
    poses = plan.poses()
    assert np.all(poses[:, 2] == 0.7)
    assert np.array_equal(poses, formation_poses(ARC, "translating", 0.7, AHEAD.reach_m, VERIFY_STEP_M))
    turning = _plan(ARC, "path", 0.0)
    coarse = turning.poses(0.05)
    assert np.array_equal(coarse, formation_poses(ARC, "path", 0.0, 0.6, 0.05))
    tip = coarse[:, :2] + 0.6 * np.column_stack([np.cos(coarse[:, 2]), np.sin(coarse[:, 2])])
    step = np.hypot(*np.diff(tip, axis=0).T)       # the footprint's far point (0.6 m ahead)
    assert step.max() <= 0.05 * (1 + 1e-9) and step.max() >= 0.9 * 0.05


def test_plan_json_holds_the_plan_and_samples_the_path_every_5_cm():
    plan = _plan(ARC, "path", 0.0)
    data = plan.to_json()
    assert data["frame"] == "path" and data["planner"] == "rrtstar" and data["seed"] == 3
    assert data["start"] == [0.0, 0.0, 0.0] and data["goal"] == [3.0, 4.0, 0.0]
    assert data["length_m"] == pytest.approx(2.0 + 0.5 * math.pi) and data["straight_line_m"] == 5.0
    assert (data["planning_time_s"], data["min_clearance_m"], data["margin_m"], data["turn_radius_m"]) == \
        (0.25, 0.1, 0.02, 1.0)
    assert data["waypoints"] == [[0.0] * 3] * 2 and data["segments"] == [[1.0, 0.0]]
    assert data["footprint"] == {"discs": [[0.5, 0.0, 0.1]], "boxes": []}
    xy = np.array(data["samples_xy"])
    assert xy[0].tolist() == [0.0, 0.0] and np.allclose(xy[-1], ARC.position(ARC.length), atol=1e-6)
    step = np.hypot(*np.diff(xy, axis=0).T)
    assert step.max() <= 0.05 and step.min() >= 0.04     # along s every 5 cm at most (chords on the arc)
    assert all(round(v, 6) == v for v in xy.ravel())
    assert len(xy) == math.ceil(ARC.length / 0.05) + 1          # the fewest samples that are 5 cm apart at most


def test_the_verified_clearance_is_the_least_over_the_poses():
    post = np.array([[1.0, 0.45, 0.1]])
    plan = _plan(ReferencePath((0.0, 0.0), 0.0, [(2.0, 0.0)]), "translating", 0.0)
    assert clearance(AHEAD, plan.poses(), post, NO_BOXES).min() == pytest.approx(0.45 - 0.2 - 0.02)


def test_placed_parts_are_turned_and_moved_with_the_formation_frame():
    footprint = Footprint(np.array([[0.5, 0.2, 0.1]]), np.array([[-0.3, 0.1, 0.8, 0.4, 0.25]]), 0.0)
    discs, boxes = footprint.placed([[1.0, 2.0, 0.5 * math.pi], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(discs, [[[1.0 - 0.2, 2.0 + 0.5, 0.1]], [[0.5, 0.2, 0.1]]], atol=1e-12)
    np.testing.assert_allclose(boxes, [[[1.0 - 0.1, 2.0 - 0.3, 0.8, 0.4, 0.25 + 0.5 * math.pi]],
                                       [[-0.3, 0.1, 0.8, 0.4, 0.25]]], atol=1e-12)


def test_a_path_that_just_touches_an_obstacle_verifies():
    """Clearance ≥ 0 is collision-free (the margin is already in it): the robot ahead passes a post at
    exactly its rim's distance (binary-exact numbers, so the least gap is 0.0, not a rounding)."""
    touching = Footprint(np.array([[0.5, 0.0, 0.125]]), NO_BOXES, 0.0)
    post = np.array([[1.0, 0.375, 0.25]])
    result = _to_path(np.array([[0.0, 0.0], [1.0, 0.0]]), touching, post, NO_BOXES, "translating", 0.0, 0.5, (0, 0, 0))
    assert result is not None and result[3] == 0.0


def test_the_planners_checker_turns_an_obstacle_box_by_its_yaw_in_radians():
    """A 2 m × 0.2 m box at yaw π/2 stands along y: a small disc on the y axis inside it is in collision,
    one on the x axis is free, as the numpy clearance says."""
    box = np.array([[0.0, 0.0, 2.0, 0.2, 0.5 * math.pi]])
    small = Footprint(np.array([[0.0, 0.0, 0.05]]), NO_BOXES, 0.0)
    checker = ShapelyChecker(small, NO_DISCS, box, 0.0)
    assert not checker.free(0.0, 0.8, 0.0) and checker.free(0.8, 0.0, 0.0)
    assert clearance(small, [[0.0, 0.8, 0.0], [0.8, 0.0, 0.0]], NO_DISCS, box).tolist() == \
        [pytest.approx(-0.15), pytest.approx(0.65)]


def test_a_dubins_path_through_an_obstacle_is_refused_and_one_that_just_touches_it_verifies():
    states = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    touching = Footprint(np.array([[0.5, 0.0, 0.125]]), NO_BOXES, 0.0)
    result = _to_path(states, touching, np.array([[1.0, 0.375, 0.25]]), NO_BOXES, "path", 0.0, 1.0, states[0])
    assert result is not None and result[3] == 0.0                 # clearance exactly 0: free
    assert _to_path(states, touching, np.array([[1.0, 0.3, 0.25]]), NO_BOXES, "path", 0.0, 1.0, states[0]) is None


def test_the_smallest_corner_radius_is_still_tried():
    from testbed.planning.planner import MIN_CORNER_RADIUS_M

    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    result = _to_path(points, AHEAD, NO_DISCS, NO_BOXES, "translating", 0.0, MIN_CORNER_RADIUS_M, (0, 0, 0))
    assert result is not None and result[2] == MIN_CORNER_RADIUS_M


def test_a_plan_shorter_than_a_sample_step_has_its_two_ends_in_plan_json():
    short = _plan(ReferencePath((0.0, 0.0), 0.0, [(0.03, 0.0)]), "path", 0.0)
    assert short.to_json()["samples_xy"] == [[0.0, 0.0], [0.03, 0.0]]


def test_the_search_bounds_hold_start_goal_and_every_obstacle_grown_by_the_footprints_reach_and_margin():
    from testbed.planning.planner import _bounds

    discs = np.array([[-5.0, -4.0, 1.0], [6.0, 2.0, 0.5]])
    boxes = np.array([[2.0, 8.0, 2.0, 1.0, 0.0]])
    low, high = _bounds(AHEAD, discs, boxes, (0.0, 0.0, 0.0), (3.0, -7.0, 0.0))
    grow = AHEAD.reach_m + AHEAD.margin                        # 0.6 + 0.02
    np.testing.assert_allclose(low, [-6.0 - grow, -7.0 - grow], atol=1e-12)
    np.testing.assert_allclose(high, [6.5 + grow, 8.5 + grow], atol=1e-12)


def test_dedupe_drops_a_point_exactly_a_micrometre_on():
    assert _dedupe(np.array([[0.0, 0.0], [1e-6, 0.0], [0.5, 0.0]])).tolist() == [[0.0, 0.0], [0.5, 0.0]]
