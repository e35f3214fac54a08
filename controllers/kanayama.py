"""Kanayama's unicycle reference-tracking law: ``tracker: {type: kanayama}`` (defaults: ``testbed.factories``).

Source: Y. Kanayama, Y. Kimura, F. Miyazaki, T. Noguchi, "A stable tracking control method for
an autonomous mobile robot", Proc. IEEE ICRA 1990, pp. 384–389. With the reference posture
(x_r, y_r, θ_r) moving at (v_r, ω_r) and the robot at (x, y, θ), the error in the robot frame

    e_x = cos θ (x_r − x) + sin θ (y_r − y),   e_y = −sin θ (x_r − x) + cos θ (y_r − y),
    e_θ = θ_r − θ,

and the command (their eq. for "v" and "ω", Lyapunov-stable for K_x, K_y, K_θ > 0, v_r > 0)

    v = v_r cos e_θ + K_x e_x,    ω = ω_r + v_r (K_y e_y + K_θ sin e_θ).

The tracker contract hands a reference point and its velocity ẋ_r only, so the reference
posture is made from them: v_r = ‖ẋ_r‖ and θ_r = atan2(ẏ_r, ẋ_r). A reference slower than
``V_STILL`` has no heading; θ_r is then held at its last value (at the start, the robot's own
heading, so e_θ = 0). ω_r, the reference's heading rate, would need the reference acceleration,
which the contract does not give: it is the backward difference wrap(θ_r,k − θ_r,k−1) / dt of
successive calls (one control period dt apart, one step late), and 0 on the first call and on a
call where the reference starts moving (θ_r jumps from the held value to the new direction).

With v_r = 0 (the reference stands still, e.g. at the path end) the law reduces to v = K_x e_x,
ω = 0: a lateral error left then stays, as in the original. Units: K_x 1/s, K_y 1/m², K_θ 1/m.
The paper's obstacle term (eq. 1, ``controllers.avoidance``) is added on top, as the paper's
tracker does, so the comparison is between tracking laws.
"""

from __future__ import annotations

import numpy as np

from controllers.angles import wrap_angle
from controllers.avoidance import ObstacleTerm

V_STILL = 1e-3  # m/s: below this the reference's velocity gives no heading


class Kanayama:
    """Kanayama et al. (1990) for m unicycles at once; keeps θ_r of the last call per robot.

    Args:
        k_x: K_x > 0, 1/s.  k_y: K_y > 0, 1/m².  k_theta: K_θ > 0, 1/m.
        control_dt: the period between calls, s (for ω_r's difference).
        obstacle_term: the eq. (1) term to add (None: none).
    """

    def __init__(self, *, k_x: float, k_y: float, k_theta: float, control_dt: float,
                 obstacle_term: ObstacleTerm | None = None):
        for name, value in (("k_x", k_x), ("k_y", k_y), ("k_theta", k_theta), ("control_dt", control_dt)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        self.k_x, self.k_y, self.k_theta = float(k_x), float(k_y), float(k_theta)
        self.control_dt = float(control_dt)
        self.obstacle_term = obstacle_term
        self._theta_r = None   # (m,) reference heading of the last call, rad
        self._moving = None    # (m,) whether the reference was moving then

    def command(self, pose, velocity, ref_position, ref_velocity):
        """(v, ω), (m,) each, for robots at ``pose`` (m, 3) tracking points ``ref_position``
        (m, 2) moving with ``ref_velocity`` (m, 2). ``velocity`` is not used by the law."""
        pose = np.asarray(pose, dtype=float)
        ref_velocity = np.asarray(ref_velocity, dtype=float)
        theta = pose[:, 2]
        v_r = np.sqrt(ref_velocity[:, 0] ** 2 + ref_velocity[:, 1] ** 2)
        moving = v_r > V_STILL
        held = theta if self._theta_r is None else self._theta_r
        theta_r = np.where(moving, np.arctan2(ref_velocity[:, 1], ref_velocity[:, 0]), held)
        if self._theta_r is None:
            omega_r = np.zeros(len(pose))
        else:
            omega_r = np.where(moving & self._moving, wrap_angle(theta_r - self._theta_r) / self.control_dt, 0.0)
        self._theta_r, self._moving = theta_r, moving

        delta = np.asarray(ref_position, dtype=float) - pose[:, :2]
        c, s = np.cos(theta), np.sin(theta)
        e_x = c * delta[:, 0] + s * delta[:, 1]
        e_y = -s * delta[:, 0] + c * delta[:, 1]
        e_theta = wrap_angle(theta_r - theta)
        v = v_r * np.cos(e_theta) + self.k_x * e_x
        omega = omega_r + v_r * (self.k_y * e_y + self.k_theta * np.sin(e_theta))
        if self.obstacle_term is not None:
            v, omega = self.obstacle_term.apply(pose, v, omega)
        return v, omega
