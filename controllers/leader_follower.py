"""Leader–follower formation control: ``coordinator: {type: leader_follower}``, a coordinator not the paper's.

(Defaults and the section's fields: ``testbed.factories``.)

Source: J. P. Desai, J. P. Ostrowski, V. Kumar, "Modeling and control of formations of
nonholonomic mobile robots", IEEE Trans. Robotics and Automation 17(6), 2001, pp. 905–908: each
follower j keeps a distance l_ij and a bearing ψ_ij to its leader i (their l–ψ control).

Why this one and not distance-based consensus: it differs from the paper's scheme in exactly
the two choices a comparison should isolate, and still carries a plate along a path. (1) A
follower's reference is placed relative to its leader's *measured* position, not on a virtual
structure, so the leader's errors pass down to the followers. (2) The lead robot drives its
path at a constant speed c0 and never waits for anyone (the paper's leader slows with
e^(−α0 ρ_a)). Consensus on distances alone has no path and no leader to compare with.

Here, with the formation's slots o_j (formation frame, x ahead along the path), the lead robot L
and each follower j's leader i (L itself, or robot j − 1 with ``chain``):

    s0 advances at ṡ0 = c0 (m/s on the arc-length path) until the path's end,
    x_Ld = p0(s0) + R o_L,                 x_jd = x_i + R (o_j − o_i) = x_i + l_ij R (cos ψ_ij, sin ψ_ij),

where R turns the formation frame into the world: R(θ0(s0)) with the path tangent in the path
frame, and R(θ0(0)) fixed in the paper's translating frame. Desai et al. measure ψ from the
leader robot's heading; the coordinator contract hands positions only, so the bearing is taken
in the formation frame (the path's tangent at the virtual point p0(s0) in the path frame: the
heading a leader on the path has). Reference velocities are the feed-forward of the references'
own motion: ẋ_Ld = ∂p0/∂s0 ṡ0 + θ̇ J R o_L, ẋ_jd = ẋ_id + θ̇ J R (o_j − o_i), θ̇ = κ(s0) ṡ0 in the
path frame (0 in the translating frame), J the 90° rotation: the leader's *reference* velocity
stands in for its measured one, which the contract does not give.

There are no virtual vehicles: ṡ_i is reported as 0, the pushed crate's ``extra_error`` is
ignored (nobody waits), and ``formation_value`` is F of the current references in the
formation frame.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.coordinator import FRAMES, Reference
from controllers.formation import FormationConstraint
from controllers.paths import ReferencePath


def _rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


class LeaderFollower:
    """l–ψ leader–follower references for m robots; a ``controllers.protocols.CoordinatorLaw``.

    Args:
        formation: F (for ``formation_value``).  path: the lead robot's path p0, arc length.
        offsets: (m, 2) formation-frame slots o_j, m.  frame: "translating" or "path".
        c0: the lead robot's speed along the path, m/s (> 0).  leader: index of the lead robot.
        chain: follower j follows robot j − 1 (j > L) or j + 1 (j < L) instead of the lead robot.
        s0: initial path parameter, m.
    """

    def __init__(self, formation: FormationConstraint, path: ReferencePath, offsets, *, frame: str = "translating",
                 c0: float = 0.2, leader: int = 0, chain: bool = False, s0: float = 0.0):
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
        if not (np.isfinite(c0) and c0 > 0):
            raise ValueError(f"c0 must be a finite number > 0, got {c0}")
        self.offsets = np.array(offsets, dtype=float).reshape(-1, 2)
        m = self.num_robots = len(self.offsets)
        if not (int(leader) == leader and 0 <= leader < m):
            raise ValueError(f"leader must be a robot index 0..{m - 1}, got {leader}")
        self.formation, self.path, self.frame = formation, path, frame
        self.c0, self.leader_index, self.chain = float(c0), int(leader), bool(chain)
        self.s0 = float(np.clip(s0, 0.0, path.length))
        idx = np.arange(m)
        near = np.where(idx > self.leader_index, idx - 1, idx + 1)
        self.leader_of = np.where(idx == self.leader_index, -1, near if chain else self.leader_index)
        # robots in an order where each one's leader comes before it (the lead robot first)
        self._order = sorted(range(m), key=lambda j: abs(j - self.leader_index) if chain else j != self.leader_index)
        lead = np.where(self.leader_of < 0, idx, self.leader_of)
        self.relative = self.offsets - self.offsets[lead]              # o_j − o_i, formation frame
        self.distance = np.hypot(self.relative[:, 0], self.relative[:, 1])   # l_ij, m
        self.bearing = np.arctan2(self.relative[:, 1], self.relative[:, 0])  # ψ_ij, rad
        self._heading0 = float(path.heading(0.0))
        self._measured = None

    @property
    def at_end(self) -> bool:
        """The lead robot's reference has reached the end of its path."""
        return self.s0 >= self.path.length

    def leader(self) -> np.ndarray:
        """x0 = p0(s0), the path point the lead robot's slot is placed from (what a pushed crate's
        course error is measured against, as for the paper's virtual leader)."""
        return self.path.frame_at(self.s0)[0]

    def _frame(self):
        point, tangent, heading, curvature = self.path.frame_at(self.s0)
        rotation = _rotation(heading if self.frame == "path" else self._heading0)
        return point, tangent, rotation, (curvature if self.frame == "path" else 0.0)

    def _references(self, measured) -> np.ndarray:
        point, _, rotation, _ = self._frame()
        world = self.relative @ rotation.T
        refs = np.empty((self.num_robots, 2))
        for j in self._order:
            i = self.leader_of[j]
            if i < 0:
                refs[j] = point + rotation @ self.offsets[j]
            else:   # before any measurement, on the leader's reference
                refs[j] = (refs[i] if measured is None else measured[i]) + world[j]
        return refs

    def positions(self) -> np.ndarray:
        """x_jd (m, 2) at the current s0, from the positions last given to ``tracking_errors``."""
        return self._references(self._measured)

    def tracking_errors(self, positions) -> np.ndarray:
        """ρ_j = ‖x_j − x_jd‖, m, with the references placed from these measured ``positions`` (m, 2)."""
        self._measured = np.array(positions, dtype=float).reshape(self.num_robots, 2)
        offset = self._measured - self._references(self._measured)
        return np.hypot(offset[:, 0], offset[:, 1])

    @property
    def formation_value(self) -> float:
        """F of the current references, in the formation frame (x̃ = Rᵀ (x_d − p0))."""
        point, _, rotation, _ = self._frame()
        return float(self.formation.value((self.positions() - point) @ rotation))

    def reference(self, rho, extra_error: float = 0.0) -> Reference:
        """References and their feed-forward velocities (module notes); ``extra_error`` is not used."""
        point, tangent, rotation, curvature = self._frame()
        s0_dot = 0.0 if self.at_end else self.c0
        theta_dot = curvature * s0_dot
        position = self.positions()
        turned = np.column_stack([-self.relative[:, 1], self.relative[:, 0]]) @ rotation.T * theta_dot
        velocity = np.empty_like(position)
        leader_velocity = tangent * s0_dot
        for j in self._order:
            i = self.leader_of[j]
            if i < 0:
                o = rotation @ self.offsets[j]
                velocity[j] = leader_velocity + theta_dot * np.array([-o[1], o[0]])
            else:
                velocity[j] = velocity[i] + turned[j]
        return Reference(position=position, velocity=velocity, leader=point, leader_velocity=leader_velocity,
                         s0=self.s0, s0_dot=s0_dot, s_dot=np.zeros(self.num_robots),
                         formation_value=self.formation_value, rho=np.asarray(rho, dtype=float),
                         extra_error=float(extra_error))

    def advance(self, rho, dt: float, extra_error: float = 0.0, *, reference: Reference | None = None) -> None:
        """s0 += c0 dt, stopping at the path's end (the lead robot does not wait)."""
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if not self.at_end:
            self.s0 = min(self.s0 + self.c0 * dt, self.path.length)
