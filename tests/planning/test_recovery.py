"""A knocked crate's recovery (testbed.planning.recovery): the new path, when it is made, the status line."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import controllers as C
from controllers.paths import ReferencePath
from testbed.planning.recovery import MIN_INTERVAL_S, CrateRecovery, turn_then_straight, yaw_of
from testbed.recording.frames import STATUS_SEPARATOR, step_event


@pytest.mark.parametrize("start, goal", [((0.9, 0.35, 0.1), (4.0, 0.0)), ((0.9, 0.33, 0.0), (3.0, 3.0)),
                                          ((0.0, 0.0, 2.5), (5.0, -1.0))])
def test_turn_then_straight_turns_towards_the_goal_then_runs_straight_into_it(start, goal):
    radius = 0.8
    segments = turn_then_straight(start, goal, radius)
    path = ReferencePath(np.array(start[:2]), start[2], segments)
    np.testing.assert_allclose(path.position(path.length), goal, atol=1e-9)
    (arc, kappa), (straight, flat) = segments
    assert flat == 0.0 and abs(kappa) == pytest.approx(1 / radius) and arc < 2 * math.pi * radius
    x, y, th = start
    left = -math.sin(th) * (goal[0] - x) + math.cos(th) * (goal[1] - y) > 0
    assert (kappa > 0) == left                                        # the turn is to the goal's side
    end_heading = float(path.heading(path.length))
    assert math.remainder(end_heading - math.atan2(goal[1] - path.position(path.length - straight)[1],
                                                   goal[0] - path.position(path.length - straight)[0]), 2 * math.pi) \
        == pytest.approx(0.0, abs=1e-9)


def test_a_goal_inside_the_turning_circle_gets_no_path():
    assert turn_then_straight((0.0, 0.0, 0.0), (0.1, 0.5), 0.8) is None      # only a loop reaches it


def _pose(x, y, yaw=0.0):
    return np.array([x, y, 0.15, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


def test_a_crate_off_its_course_puts_the_leader_on_a_new_path_from_the_crate_to_the_goal():
    coordinator = C.Coordinator(C.line(2, 0.45, axis="lateral"), C.straight([0, 0], [4, 0]), frame="path",
                                s0=1.0)
    recovery = CrateRecovery(coordinator, 0.05, 0.8, 0.15)
    assert not recovery(8.0, _pose(1.0, 0.04)) and coordinator.s0 == 1.0           # within the threshold
    assert recovery(8.5, _pose(1.0, 0.35, yaw=0.2 + math.pi))                        # knocked (and turned round)
    assert recovery.replans == 1 and coordinator.s0 == 0.0
    np.testing.assert_allclose(coordinator.leader(), [1.0, 0.35], atol=1e-12)      # the leader is on the crate
    assert float(coordinator.path.heading(0.0)) == pytest.approx(0.2)                # its face nearest the old heading
    end = coordinator.path.position(coordinator.path.length)
    np.testing.assert_allclose(end, [4.0, 0.0], atol=1e-9)                           # the goal is kept
    coordinator.s0 = 1.0
    th = float(coordinator.path.heading(1.0))
    far = _pose(*coordinator.leader() + 0.3 * np.array([-math.sin(th), math.cos(th)]))
    assert not recovery(8.5 + 0.9 * MIN_INTERVAL_S, far)                           # not again at once
    assert recovery(8.5 + 1.1 * MIN_INTERVAL_S, far) and recovery.replans == 2
    assert not recovery(30.0, _pose(3.9, 0.1))                                       # in the goal region: left alone


def test_the_status_line_shows_the_replans():
    step = SimpleNamespace(faults=("push payload",), safety=None, replans=2)
    assert step_event(step).split(STATUS_SEPARATOR) == ["FAULT push payload", "replans 2"]
    assert step_event(SimpleNamespace(faults=(), safety=None, replans=0)) == ""


def test_yaw_of_a_tilted_body_is_its_heading():
    import pybullet

    for roll, pitch, yaw in ((0.3, -0.2, 1.1), (-0.1, 0.25, -2.8), (0.0, 0.0, 0.5)):
        q = pybullet.getQuaternionFromEuler([roll, pitch, yaw])
        assert yaw_of(q) == pytest.approx(yaw, abs=1e-9)


@pytest.mark.parametrize("start, goal", [((2.0, 0.0, math.pi / 2), (1.5, 3.0)), ((0.0, 0.0, 0.2), (3.0, 0.3))],
                         ids=["heading_y_goal_left", "goal_right_close_to_the_axis"])
def test_the_turn_is_to_the_goals_side_off_the_origin(start, goal):
    segments = turn_then_straight(start, goal, 0.8)
    x, y, th = start
    left = -math.sin(th) * (goal[0] - x) + math.cos(th) * (goal[1] - y) > 0
    assert (segments[0][1] > 0) == left
    path = ReferencePath(np.array(start[:2]), start[2], segments)
    np.testing.assert_allclose(path.position(path.length), goal, atol=1e-9)


def test_a_goal_straight_ahead_is_one_straight_and_one_on_or_past_the_circle_is_decided_by_the_circle():
    (straight,) = turn_then_straight((1.0, 2.0, 0.0), (4.0, 2.0), 0.8)
    assert straight == pytest.approx((3.0, 0.0))
    assert turn_then_straight((0.0, 0.0, 0.0), (0.8, 0.8), 0.8) is None        # on the turning circle itself
    segments = turn_then_straight((0.0, 0.0, 0.0), (1.2, 0.8), 0.8)           # 1.5 radii from its centre
    assert segments is not None and segments[0][1] == pytest.approx(1 / 0.8)


def _recovery(threshold=0.05, radius=0.1, goal_radius=0.15, goal_xy=None, start=(0.0, 1.0), end=(4.0, 1.0), s0=1.0):
    coordinator = C.Coordinator(C.line(2, 0.45, axis="lateral"), C.straight(list(start), list(end)), frame="path",
                                s0=s0)
    return coordinator, CrateRecovery(coordinator, threshold, radius, goal_radius, goal_xy=goal_xy)


def test_the_goal_is_the_paths_end_or_the_one_given_with_the_end_heading():
    coordinator, recovery = _recovery(start=(1.0, 2.0), end=(4.0, 5.0))
    assert recovery.goal == pytest.approx((4.0, 5.0, math.pi / 4)) and recovery.original_length_m == pytest.approx(
        math.hypot(3.0, 3.0))
    _, given = _recovery(start=(1.0, 2.0), end=(4.0, 5.0), goal_xy=(3, 6))
    assert given.goal == pytest.approx((3.0, 6.0, math.pi / 4)) and all(type(v) is float for v in given.goal)


def test_the_lateral_offset_is_across_the_path_at_the_leader():
    coordinator, recovery = _recovery(start=(1.0, 2.0), end=(4.0, 5.0), s0=1.0)
    leader = coordinator.leader()
    normal = np.array([-1.0, 1.0]) / math.sqrt(2.0)        # left of the 45° path
    for d in (0.3, -0.2):
        pose = np.array([*(leader + d * normal), 0.15, 0, 0, 0, 1])
        assert recovery.lateral_offset(pose) == pytest.approx(d, abs=1e-12)
    along = np.array([*(leader + 0.5 * np.array([1.0, 1.0]) / math.sqrt(2.0)), 0.15, 0, 0, 0, 1])
    assert recovery.lateral_offset(along) == pytest.approx(0.0, abs=1e-12)


def test_the_replan_edges_exactly_at_the_threshold_the_interval_and_the_goal_radius():
    coordinator, recovery = _recovery(threshold=0.25)
    assert not recovery(5.0, _pose(1.0, 1.25))                        # offset exactly the threshold: left alone
    assert recovery(5.0, _pose(1.0, 1.5)) and recovery.replans == 1
    th = float(coordinator.path.heading(coordinator.s0))
    off = _pose(*coordinator.leader() + 0.5 * np.array([-math.sin(th), math.cos(th)]))
    assert recovery(5.0 + MIN_INTERVAL_S, off) and recovery.replans == 2   # exactly the interval later: again
    _, near = _recovery(goal_radius=0.25)
    assert not near(5.0, _pose(4.0, 1.25))                            # exactly goal_radius from the goal
    _, past = _recovery(goal_radius=0.2)
    assert past(5.0, _pose(3.8, 1.1)) and past.replans == 1           # 0.22 m off the goal on both axes
    _, past = _recovery(goal_radius=0.15)
    assert past(5.0, _pose(3.9, 1.2))
    _, looped = _recovery(radius=2.0)                                  # the goal inside the turning circle
    assert not looped(5.0, _pose(3.5, 1.3)) and looped.replans == 0


def test_the_new_heading_is_the_crates_face_nearest_the_paths_heading_on_a_turned_path():
    coordinator, recovery = _recovery(start=(1.0, 2.0), end=(6.0, 7.0), s0=1.0)
    leader = coordinator.leader()
    knocked = leader + 0.4 * np.array([-1.0, 1.0]) / math.sqrt(2.0)
    assert recovery(5.0, _pose(*knocked, yaw=math.pi / 4 + 0.3 + math.pi))
    assert float(coordinator.path.heading(0.0)) == pytest.approx(math.pi / 4 + 0.3)


def test_progress_is_measured_in_the_original_paths_length():
    coordinator, recovery = _recovery(s0=1.0)
    assert recovery.progress_s0() == pytest.approx(1.0)
    assert recovery(5.0, _pose(1.0, 1.5))
    left = float(coordinator.path.length - coordinator.s0)
    assert recovery.original_length_m == 4.0 and 0.0 < 4.0 - left < 4.0
    assert recovery.progress_s0() == pytest.approx(4.0 - left)
    coordinator.s0 = float(coordinator.path.length)
    assert recovery.progress_s0() == 4.0
    coordinator.replan(C.straight([0.0, 0.0], [10.0, 0.0]))            # more left than the whole original
    assert recovery.progress_s0() == 0.0
