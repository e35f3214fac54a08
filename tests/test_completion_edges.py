"""Completion's conditions met exactly (testbed.completion): within tolerance means ≤, for every ρ_i
and for the shape error, each tested at an error the check computes to exactly the tolerance; at rest
means a payload speed over the step of at most ``completion.payload_speed``, equal to it still
counting; and a goal shift is computed from the payload pose the world reports. The fake world and
step are test_completion's."""

import numpy as np
import pytest

from testbed import build
from testbed.completion import CompletionCheck
from testbed.scenario import load_scenario
from test_completion import FakeWorld, StepAt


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
