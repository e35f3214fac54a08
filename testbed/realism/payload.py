"""Payload-aware correction for carrying: the plate, not the formation's centre, ends on the goal.

The coordinator steers the formation's references to the path end; a carried plate that has
slid on the decks (a push, a bump) then ends off its goal by however far it slid. Here the
plate's offset on the decks,

    δ = (plate centre − robots' centroid) − (the same at the start),   world frame, m,

is measured every step (the plate's pose comes from the world, as an overhead tracker would
give it) and the references handed to the trackers are translated by

    b = −soft(δ) · clip((s0 − (L − ramp)) / ramp, 0, 1),

so over the path's last ``ramp`` metres the formation moves its goal by the slide. A
translation of every x_id leaves F and the shape unchanged; the robots' ρ_i are measured
against the shifted references, so the leader waits for the shift as for any tracking error.
``soft`` ignores slides below ``DEADBAND_M`` (the plate's usual creep of millimetres, so a run
in which nothing slid is the uncorrected run bit for bit) and is continuous above it.

A failed robot (``fail``) stays where it stopped, so the centroid is then taken over the robots
left, and measured against where their centroid sits in the formation: δ = plate − centroid of
the robots left − (plate − robots' centroid at the start) − R (x̄ − x̄_left), x̄ the mean of the
virtual vehicles' formation-frame offsets at the start and x̄_left that of the robots left now
(R the formation frame's rotation). Without this the failed robot, far behind, drags the
centroid back and the shift would carry the plate away from its goal.
"""

from __future__ import annotations

import numpy as np

DEADBAND_M = 0.02
RAMP_M = 1.0


class PlateCorrection:
    """The reference shift b (2,) for a carried plate (see the module docstring).

    start_offset: (2,) plate centre − robots' centroid at the start, m.
    path_length: L, m.
    failed: (m,) bool, updated in place by the faults (``FaultSchedule.failed``), or None.
    coordinator: the coordinator (its ``offsets`` x̃ and formation rotation), needed with ``failed``.
    """

    def __init__(self, start_offset: np.ndarray, path_length: float, *, ramp_m: float = RAMP_M,
                 deadband_m: float = DEADBAND_M, failed: np.ndarray | None = None, coordinator=None):
        self.start_offset = np.asarray(start_offset, dtype=float)
        self.path_length = float(path_length)
        self.ramp_m = float(ramp_m)
        self.deadband_m = float(deadband_m)
        if failed is not None and coordinator is None:
            raise ValueError("failed robots need the coordinator (where the robots left sit in the formation)")
        self.failed = failed
        self.coordinator = coordinator
        self._centre = None if coordinator is None else np.asarray(coordinator.offsets, dtype=float).mean(axis=0)

    def offset(self, payload_pose: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """δ (2,): how far the plate has slid on the decks since the start, m."""
        if self.failed is None or not self.failed.any():
            return payload_pose[:2] - positions.mean(axis=0) - self.start_offset
        left = ~self.failed
        coordinator = self.coordinator
        apart = (self._centre - np.asarray(coordinator.offsets, dtype=float)[left].mean(axis=0)) @ coordinator.rotation().T
        return payload_pose[:2] - np.asarray(positions, dtype=float)[left].mean(axis=0) - self.start_offset - apart

    def __call__(self, payload_pose: np.ndarray | None, positions: np.ndarray, s0: float) -> np.ndarray | None:
        """b (2,), or None while nothing needs shifting."""
        if payload_pose is None:
            return None
        weight = (s0 - (self.path_length - self.ramp_m)) / self.ramp_m
        if weight <= 0:
            return None
        delta = self.offset(payload_pose, positions)
        size = float(np.hypot(delta[0], delta[1]))
        if size <= self.deadband_m:
            return None
        return -min(weight, 1.0) * (1.0 - self.deadband_m / size) * delta
