"""The paper's obstacle term (eq. 1 of §IV.A) for trackers other than Algorithm III.1.

A baseline tracker adds the same steering term and approach brake the paper's tracker uses, so
a comparison on a scenario with obstacles compares the tracking laws, not "avoids obstacles"
against "does not". The term is ``controllers.tracking.obstacle_avoidance``, the one the paper's
tracker uses (one implementation):

    ω += Σ_ob w_OA(d) (φ_OA − φ),  w_OA = 1/d² for d < d_OA,  v *= approach brake.
"""

from __future__ import annotations

import numpy as np

from controllers.tracking import obstacle_avoidance


class ObstacleTerm:
    """eq. (1)'s steering term and the approach brake, for obstacles (x_m, y_m, radius_m) and boxes
    (x_m, y_m, length_x_m, length_y_m, yaw_rad).

    obstacle_distance: d_OA ≥ 0, m (0 or no obstacles: the term is off).
    brake: slow approach to obstacles within d_OA (the testbed's addition to eq. 1, see
    ``controllers.tracking``).
    """

    def __init__(self, obstacles=(), *, obstacle_distance: float = 0.6, robot_radius: float = 0.0,
                 brake: bool = True, boxes=()):
        rows = np.asarray(list(obstacles), dtype=float).reshape(-1, 3)
        self.obstacles, self.obstacle_radius = rows[:, :2], rows[:, 2]
        self.boxes = np.asarray(list(boxes), dtype=float).reshape(-1, 5)
        self.obstacle_distance = float(obstacle_distance)
        self.robot_radius = float(robot_radius)
        self.brake = bool(brake)

    @property
    def active(self) -> bool:
        return bool(len(self.obstacles) or len(self.boxes)) and self.obstacle_distance > 0

    def apply(self, pose: np.ndarray, v: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v · brake, ω + steering) for robots at ``pose`` (m, 3) commanded (v, ω)."""
        if not self.active:
            return v, omega
        steer, factor = obstacle_avoidance(np.asarray(pose, dtype=float), np.asarray(v, dtype=float), self.obstacles,
                                           self.obstacle_radius, robot_radius=self.robot_radius,
                                           obstacle_distance=self.obstacle_distance, brake=self.brake,
                                           boxes=self.boxes)
        return v * factor, omega + steer


def from_context(context, obstacle_distance: float, brake: bool) -> ObstacleTerm:
    """The term for a run's obstacles and robot radius (``context`` None: no obstacles)."""
    if not obstacle_distance >= 0:
        raise ValueError(f"obstacle_distance must be ≥ 0, got {obstacle_distance}")
    if context is None:
        return ObstacleTerm((), obstacle_distance=obstacle_distance, brake=brake)
    return ObstacleTerm(context.obstacles, obstacle_distance=obstacle_distance, robot_radius=context.robot_radius,
                        brake=brake, boxes=getattr(context, "boxes", ()))   # contexts made by hand may have none
