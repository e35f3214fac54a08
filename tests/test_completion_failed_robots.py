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


class _PlugInCoordinator:
    """A coordinator of a plug-in without a ``formation`` attribute (only what the check calls)."""

    def __init__(self, inner):
        self.inner = inner

    at_end = property(lambda self: self.inner.at_end)
    s0 = property(lambda self: self.inner.s0)

    def tracking_errors(self, position):
        return self.inner.tracking_errors(position)


def test_a_coordinator_without_its_own_formation_is_judged_on_the_setups():
    setup = _setup()
    failed = np.zeros(setup.formation.num_robots, dtype=bool)
    failed[1] = True
    position = setup.coordinator.positions().copy()
    setup.coordinator = _PlugInCoordinator(setup.coordinator)
    assert CompletionCheck(setup, FakeWorld(position), failed=failed)(StepAt())      # on the slots: the shape holds
    position[1] += [0.4, -0.3]                 # the failed robot breaks the whole formation's shape
    assert not CompletionCheck(setup, FakeWorld(position), failed=failed)(StepAt())
