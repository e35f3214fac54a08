"""A knocked crate's recovery (testbed.planning.recovery): the new path, when it is made, the status line."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import controllers as C
from controllers.paths import ReferencePath
from testbed.planning.recovery import MIN_INTERVAL_S, CrateRecovery, turn_then_straight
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
