"""When a run completes (testbed.completion): each condition of the definition — the leader at
the path end, every ρ_i and the shape error within the tolerance, the payload at rest — is
needed, each on its own, at the tolerance's edge; and when a carry run fails (payload dropped)."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.completion import CompletionCheck, payload_drop_check
from testbed.scenario import load_scenario
from testbed.worlds import RobotStates

TOLERANCE = 0.05


class FakeWorld:
    """Robots at ``position``; the payload at ``payload`` (or none); ``dropped`` as told."""

    def __init__(self, position, payload=None, dropped=False):
        self.position = np.asarray(position, dtype=float)
        self.payload = None if payload is None else np.asarray(payload, dtype=float)
        self.dropped = dropped

    def sense(self):
        m = len(self.position)
        return RobotStates(np.column_stack([self.position, np.zeros(m)]), np.zeros((m, 2)), np.zeros(m))

    def payload_pose(self):
        return self.payload

    def payload_dropped(self):
        return self.dropped


class StepAt:
    """The step's payload pose (what the loop hands the check: the pose before the step)."""

    def __init__(self, payload_pose=None):
        self.payload_pose = payload_pose


def _setup(name="paper_fig2"):
    setup = build.prepare(load_scenario(name, {"completion.tolerance": TOLERANCE, "completion.payload_speed": 0.01,
                                                "rates.control_hz": 10}))
    setup.coordinator.s0 = setup.path.length    # the leader at the path end
    return setup


def test_robots_on_their_references_at_the_path_end_complete():
    setup = _setup()
    check = CompletionCheck(setup, FakeWorld(setup.coordinator.positions()))
    assert check(StepAt())


def test_not_before_the_leader_reaches_the_path_end():
    setup = _setup()
    setup.coordinator.s0 = setup.path.length * (1 - 1e-9)
    assert not CompletionCheck(setup, FakeWorld(setup.coordinator.positions()))(StepAt())


@pytest.mark.parametrize("off, done", [(TOLERANCE * 0.999, True), (TOLERANCE * 1.001, False)])
def test_every_robot_within_the_tolerance_of_its_reference(off, done):
    """The whole formation translated by ``off``: each ρ_i = off, the shape error 0."""
    setup = _setup()
    position = setup.coordinator.positions() + np.array([0.0, off])
    assert CompletionCheck(setup, FakeWorld(position))(StepAt()) is done


def test_the_shape_error_must_be_within_the_tolerance_too():
    """The formation scaled about its centre: ρ_i = k·r_i, the shape error k·d_ij — the largest edge
    is longer than the largest radius, so a scale exists where every ρ passes and the shape does not."""
    setup = _setup()
    slots = setup.coordinator.positions()
    centre = slots.mean(axis=0)
    k = 0.99 * TOLERANCE / np.linalg.norm(slots - centre, axis=1).max()   # largest ρ_i just inside
    position = centre + (1 + k) * (slots - centre)
    shape = setup.formation.shape_error(position)
    assert float(setup.coordinator.tracking_errors(position).max()) <= TOLERANCE < shape
    assert not CompletionCheck(setup, FakeWorld(position))(StepAt())


@pytest.mark.parametrize("moved_m, done", [(0.0009, True), (0.0011, False)])
def test_the_payload_must_be_at_rest(moved_m, done):
    """payload_speed 0.01 m/s at 10 Hz: at rest means it moved at most 1 mm in the step."""
    setup = _setup("carry_triangle")
    before = np.array([1.0, 2.0, 0.1, 0, 0, 0, 1.0])
    after = before.copy()
    after[:2] += np.array([0.6, 0.8]) * moved_m
    check = CompletionCheck(setup, FakeWorld(setup.coordinator.positions(), payload=after))
    assert check(StepAt(before)) is done


def test_a_goal_shift_moves_the_references_the_robots_are_judged_against():
    """A slid plate shifts the goal: robots off their references by exactly the shift complete."""
    setup = _setup()
    shift = np.array([0.3, -0.2])
    position = setup.coordinator.positions() + shift
    seen = []

    def goal_shift(payload, positions, s0):
        seen.append(s0)
        return shift

    assert not CompletionCheck(setup, FakeWorld(position))(StepAt())
    assert CompletionCheck(setup, FakeWorld(position), goal_shift=goal_shift)(StepAt())
    assert seen == [setup.path.length]


def test_the_drop_check_names_a_dropped_payload_and_nothing_else():
    assert payload_drop_check(FakeWorld(np.zeros((3, 2)))) is None          # no payload: no check
    world = FakeWorld(np.zeros((3, 2)), payload=np.zeros(7))
    check = payload_drop_check(world)
    assert check(StepAt()) is None
    world.dropped = True
    assert check(StepAt()) == "payload_dropped"


# -- completion's conditions met exactly ------------------------------------------------------------
# Completion's conditions met exactly (testbed.completion): within tolerance means ≤, for every ρ_i
# and for the shape error, each tested at an error the check computes to exactly the tolerance; at rest
# means a payload speed over the step of at most ``completion.payload_speed``, equal to it still
# counting; and a goal shift is computed from the payload pose the world reports.


def at_path_end(tolerance=0.05):
    setup = build.prepare(load_scenario("paper_fig2", {"completion.tolerance": tolerance, "rates.control_hz": 10}))
    setup.coordinator.s0 = setup.path.length
    return setup


def test_robots_off_their_references_by_exactly_the_tolerance_complete():
    position = at_path_end().coordinator.positions() + np.array([0.03, -0.04])   # every robot shifted alike
    tolerance = float(at_path_end().coordinator.tracking_errors(position).max())
    setup = at_path_end(tolerance)
    assert setup.formation.shape_error(position) < tolerance
    assert CompletionCheck(setup, FakeWorld(position))(StepAt())
    assert not CompletionCheck(at_path_end(np.nextafter(tolerance, 0.0)), FakeWorld(position))(StepAt())


def test_a_shape_error_of_exactly_the_tolerance_completes():
    """The formation stretched by 10 % about its centre: shape error 0.1 m on unit sides, each ρ_i smaller."""
    references = at_path_end().coordinator.positions()
    centre = references.mean(axis=0)
    position = centre + 1.1 * (references - centre)
    tolerance = float(at_path_end().formation.shape_error(position))
    setup = at_path_end(tolerance)
    assert float(setup.coordinator.tracking_errors(position).max()) < tolerance
    assert CompletionCheck(setup, FakeWorld(position))(StepAt())
    assert not CompletionCheck(at_path_end(np.nextafter(tolerance, 0.0)), FakeWorld(position))(StepAt())


def test_the_goal_shift_is_computed_from_the_world_s_payload_pose():
    setup = at_path_end()
    payload = np.array([4.0, 0.5, 0.1, 0.0, 0.0, 0.0, 1.0])
    seen = []

    def goal_shift(payload_pose, positions, s0):
        seen.append(payload_pose)
        return np.zeros(2)

    CompletionCheck(setup, FakeWorld(setup.coordinator.positions(), payload), goal_shift=goal_shift)(StepAt())
    assert len(seen) == 1 and np.array_equal(seen[0], payload)


@pytest.mark.parametrize("moved, done", [(0.0625, True), (np.nextafter(0.0625, 1.0), False)])
def test_a_payload_moving_exactly_at_the_rest_speed_is_at_rest(moved, done):
    """At 8 Hz (dt = 1/8 s, exact in binary) a 0.0625 m move is 0.5 m/s, exactly payload_speed."""
    setup = build.prepare(load_scenario("carry_triangle", {"completion.payload_speed": 0.5, "rates.control_hz": 8}))
    setup.coordinator.s0 = setup.path.length    # the leader at the path end, robots on their references
    before = np.array([0.0, 2.0, 0.1, 0.0, 0.0, 0.0, 1.0])   # x = 0: the move is added without rounding
    after = before.copy()
    after[0] += moved
    check = CompletionCheck(setup, FakeWorld(setup.coordinator.positions(), payload=after))
    assert check(StepAt(before)) is done
