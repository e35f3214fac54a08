"""When a run ends by itself: ``CompletionCheck`` (completed) and ``payload_drop_check`` (failed).

Both are called by ``testbed.loop.Simulation`` after each step, on the state the step left.
"""

from __future__ import annotations

import numpy as np

from testbed import build
from testbed.loop import Step


class CompletionCheck:
    """Completed: leader at the path end, every ρ_i and the shape error within tolerance, payload at rest
    (failed robots left out: their ρ_i, and the formation's shape error over the others).

    Judged on the state *after* the step — the robots where the plant left them, measured
    against the references the coordinator advanced to — since a step's own ρ was measured
    before the leader moved (with a fast leader the path end is reached in one step, while
    the robots are still at its start). Uses the true poses (no noise draws: the run's
    random stream is untouched), read only once the leader is at the end.
    """

    def __init__(self, setup: build.Setup, world, goal_shift=None, failed=None):
        self.setup = setup
        self.world = world
        self.goal_shift = goal_shift   # a slid plate's goal shift (testbed.realism.payload): ρ is measured against it
        self.tolerance = setup.scenario.completion.tolerance
        self.payload_speed = setup.scenario.completion.payload_speed
        self.dt = 1.0 / setup.scenario.rates.control_hz
        self.failed = failed   # (m,) bool, updated in place by the faults: failed robots are left out

    def __call__(self, step: Step) -> bool:
        coordinator = self.setup.coordinator
        if not coordinator.at_end:
            return False
        payload_before = step.payload_pose
        if payload_before is not None:
            payload_after = self.world.payload_pose()
            if np.hypot(*(payload_after[:2] - payload_before[:2])) / self.dt > self.payload_speed:
                return False
        position = self.world.sense().position
        shift = None if self.goal_shift is None else self.goal_shift(self.world.payload_pose(), position, coordinator.s0)
        rho = coordinator.tracking_errors(position if shift is None else position - shift)
        formation = self.setup.formation
        if self.failed is not None and self.failed.any():   # out of the formation: F was rebuilt without them
            rho = rho[~self.failed]
            formation = getattr(coordinator, "formation", formation)
        return float(rho.max()) <= self.tolerance and formation.shape_error(position) <= self.tolerance


def payload_drop_check(world):
    """Ends a carry run once the world says the payload is dropped (only worlds with a payload)."""
    if world.payload_pose() is None:
        return None
    return lambda step: "payload_dropped" if world.payload_dropped() else None

