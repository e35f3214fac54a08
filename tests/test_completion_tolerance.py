"""Completion's tolerance met exactly (testbed.completion): within tolerance means ≤, for every ρ_i and
for the shape error, each tested at an error the check computes to exactly the tolerance; and a goal
shift is computed from the payload pose the world reports."""

import numpy as np

from testbed import build
from testbed.completion import CompletionCheck
from testbed.scenario import load_scenario
from test_completion_at_rest import World


class Step:
    payload_pose = None


def at_path_end(tolerance=0.05):
    setup = build.prepare(load_scenario("paper_fig2", {"completion.tolerance": tolerance, "rates.control_hz": 10}))
    setup.coordinator.s0 = setup.path.length
    return setup


def test_robots_off_their_references_by_exactly_the_tolerance_complete():
    position = at_path_end().coordinator.positions() + np.array([0.03, -0.04])   # every robot shifted alike
    tolerance = float(at_path_end().coordinator.tracking_errors(position).max())
    setup = at_path_end(tolerance)
    assert setup.formation.shape_error(position) < tolerance
    assert CompletionCheck(setup, World(position))(Step())
    assert not CompletionCheck(at_path_end(np.nextafter(tolerance, 0.0)), World(position))(Step())


def test_a_shape_error_of_exactly_the_tolerance_completes():
    """The formation stretched by 10 % about its centre: shape error 0.1 m on unit sides, each ρ_i smaller."""
    references = at_path_end().coordinator.positions()
    centre = references.mean(axis=0)
    position = centre + 1.1 * (references - centre)
    tolerance = float(at_path_end().formation.shape_error(position))
    setup = at_path_end(tolerance)
    assert float(setup.coordinator.tracking_errors(position).max()) < tolerance
    assert CompletionCheck(setup, World(position))(Step())
    assert not CompletionCheck(at_path_end(np.nextafter(tolerance, 0.0)), World(position))(Step())


def test_the_goal_shift_is_computed_from_the_world_s_payload_pose():
    setup = at_path_end()
    payload = np.array([4.0, 0.5, 0.1, 0.0, 0.0, 0.0, 1.0])
    seen = []

    def goal_shift(payload_pose, positions, s0):
        seen.append(payload_pose)
        return np.zeros(2)

    CompletionCheck(setup, World(setup.coordinator.positions(), payload), goal_shift=goal_shift)(Step())
    assert len(seen) == 1 and np.array_equal(seen[0], payload)
