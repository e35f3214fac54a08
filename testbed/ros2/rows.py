"""The scenario's tracker on one robot's row (no ROS import here): what a robot node calls."""

from __future__ import annotations

import numpy as np


class RowTracker:
    """The scenario's tracker on row ``i`` alone: ``command(pose, velocity, ref_position, ref_velocity)``
    with (1, 3), (1, 2), (1, 2), (1, 2) arrays; returns (v m/s, ω rad/s) floats.

    Every tracker the testbed ships computes each robot's row from that row alone, so the one-row
    call gives the batched call's numbers bit for bit (tests/ros2/test_row_tracker.py checks it);
    a plug-in tracker that couples robots cannot be split this way.
    """

    def __init__(self, tracker, i: int):
        self.tracker, self.i = tracker, int(i)

    def command(self, pose, velocity, ref_position, ref_velocity) -> tuple[float, float]:
        v, omega = self.tracker.command(np.array([pose], dtype=float), np.array([velocity], dtype=float),
                                        np.array([ref_position], dtype=float), np.array([ref_velocity], dtype=float))
        return float(np.asarray(v)[0]), float(np.asarray(omega)[0])


def scenario_tracker(scenario, i: int) -> tuple[RowTracker, tuple[float, float]]:
    """(robot i's tracker, (v_max m/s, ω_max rad/s)), made as the in-process run makes them (the
    registry, the scenario's seed)."""
    from testbed import build

    setup = build.prepare(scenario, np.random.default_rng(scenario.seed))
    if not 0 <= i < scenario.robots.count:
        raise ValueError(f"--robot: {i} is not a robot of {scenario.name} (0 … {scenario.robots.count - 1})")
    return RowTracker(setup.tracker, i), setup.limits
