"""Completion with failed robots (``testbed.completion.CompletionCheck``, ``failed``): a failed
robot's ρ is left out, and the shape error is judged on F rebuilt over the others (the
coordinator's, after ``reform``), not on the whole formation the failed robot breaks."""

from __future__ import annotations

import numpy as np

from testbed.completion import CompletionCheck
from testbed.shapes import formation_over
from tests.test_completion import TOLERANCE, FakeWorld, StepAt, _setup


def test_a_failed_robot_off_its_reference_does_not_hold_up_completion_the_others_do():
    setup = _setup()
    failed = np.zeros(setup.formation.num_robots, dtype=bool)
    check = CompletionCheck(setup, None, failed=failed)
    slots = setup.coordinator.positions()
    position = slots.copy()
    position[1] += [0.4, -0.3]                         # stopped 0.5 m away from where it should be
    check.world = FakeWorld(position)
    assert not check(StepAt())                         # not failed (yet): it holds the run up
    failed[1] = True                                   # the faults mark it, in place
    setup.coordinator.reform(formation_over(setup.scenario, setup.formation, np.flatnonzero(~failed)))
    assert setup.formation.shape_error(position) > TOLERANCE     # the whole formation is broken by it
    assert check(StepAt())
    position[0] += [0.0, 1.5 * TOLERANCE]              # a robot still in the formation, out of tolerance
    assert not check(StepAt())


def test_without_a_failure_the_setups_formation_judges_the_shape():
    setup = _setup()
    failed = np.zeros(setup.formation.num_robots, dtype=bool)
    slots = setup.coordinator.positions()
    assert CompletionCheck(setup, FakeWorld(slots), failed=failed)(StepAt())
    assert CompletionCheck(setup, FakeWorld(slots), failed=None)(StepAt())
