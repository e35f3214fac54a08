"""Proportional + feed-forward tracking: ``tracker: {type: proportional}``, the law a user writes first.

(Defaults and the section's fields: ``testbed.factories``.)

The wanted velocity of each robot is its reference's velocity plus a gain times the position
error, and a unicycle is steered to it through a point a look-ahead distance b ahead of its
centre (the input–output linearization of the unicycle; B. Siciliano, L. Sciavicco, L. Villani,
G. Oriolo, "Robotics: Modelling, Planning and Control", Springer 2009, §11.6.3):

    u = ẋ_r + K (x_r − x)                      (feed-forward + proportional, world frame, m/s)
    v = u · (cos θ, sin θ),   ω = u · (−sin θ, cos θ) / b.

The error is taken at the robot's centre (not at the look-ahead point, as the book does), so
it is the centre that converges onto the reference: once the heading has turned onto u (at
rate ‖u‖/b) the centre moves with ẋ = u and the error decays as e^(−K t). The price is a small
residual: the heading stops turning once ‖u‖ is small, so an error of about b across the
heading is left when the reference stands still, and on a curve of curvature κ the heading
lags u by asin(b κ). Keep b well below the completion tolerance. The paper's obstacle term
(eq. 1, ``controllers.avoidance``) is added on top, as the paper's tracker does.
"""

from __future__ import annotations

import numpy as np

from controllers.avoidance import ObstacleTerm


class Proportional:
    """u = ẋ_r + K (x_r − x) mapped to (v, ω) through a look-ahead point, for m unicycles.

    Args:
        gain: K > 0, 1/s.  lookahead: b > 0, m.  obstacle_term: the eq. (1) term (None: none).
    """

    def __init__(self, *, gain: float, lookahead: float, obstacle_term: ObstacleTerm | None = None):
        for name, value in (("gain", gain), ("lookahead", lookahead)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        self.gain = float(gain)
        self.lookahead = float(lookahead)
        self.obstacle_term = obstacle_term

    def command(self, pose, velocity, ref_position, ref_velocity):
        """(v, ω), (m,) each, for robots at ``pose`` (m, 3) tracking ``ref_position`` (m, 2)
        moving with ``ref_velocity`` (m, 2). ``velocity`` is not used by the law."""
        pose = np.asarray(pose, dtype=float)
        u = np.asarray(ref_velocity, dtype=float) + self.gain * (np.asarray(ref_position, dtype=float) - pose[:, :2])
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        v = c * u[:, 0] + s * u[:, 1]
        omega = (c * u[:, 1] - s * u[:, 0]) / self.lookahead
        if self.obstacle_term is not None:
            v, omega = self.obstacle_term.apply(pose, v, omega)
        return v, omega
