"""The coordinator (§II) and the tracker (Algorithm III.1, eq. 1) over a leading batch axis.

B independent copies of one scenario — same formation, path, gains structure and obstacles,
each with its own state — are advanced as one array program: every array carries a leading
axis of B environments, so one numpy call does the work of B Python-level calls. The
formulas are those of ``controllers.coordinator`` and ``controllers.tracking``, applied to
(B, m, ...) arrays; ``tests/envs/test_batched.py`` checks that each environment's trajectory
equals the unbatched run of the same scenario and seed (to 1e-12: F's sums are grouped
differently here, so they round differently in the last bits). That holds wherever the
closed loop itself does not amplify rounding: a robot chattering against an obstacle at
low gains grows a 1e-16 difference by a constant factor per step, as it would between two
builds of numpy.

The one data-dependent part is the descent on F: the number of curvature-bounded Euler
substeps (and of halvings of a substep whose F did not decrease) differs between
environments. ``descend`` keeps a per-environment mask of which copies are still
integrating and which substeps are still being halved, and updates only those, so each
environment takes exactly the sequence of substeps its unbatched run takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.angles import wrap_angle
from controllers.coordinator import EPS, RESUME_FRACTION, Coordinator
from controllers.formation import FormationConstraint
from controllers.tracking import Tracker, smoothed_heading


@dataclass(frozen=True)
class BatchedEvaluation:
    """F, ∇F and the per-robot curvature bound of ``FormationConstraint.evaluate``, per environment.

    value: (B,).  gradient: (B, m, 2).  curvature: (B, m).
    """

    value: np.ndarray
    gradient: np.ndarray
    curvature: np.ndarray


class BatchedFormation:
    """``FormationConstraint.evaluate`` for positions of shape (B, m, 2).

    The same three kinds of term (pair, leader, anchor) and the same curvature bound (see
    ``FormationConstraint.evaluate``), with pair and leader terms as the rows of one incidence
    matrix B (+1 at i and −1 at j in a pair row, +1 at i in robot i's leader row) as the small
    formations' path does: r = B x̃ holds every x̃_i − x̃_j and x̃_i (exactly: two nonzero ±1
    products per row), ∇F = Bᵀ (c ⊙ r), and the stretch sums are one more product. The batch
    of B environments forms the rows of each product, so a step of all of them is a handful
    of matrix products of (B × m) by (m × rows) and back.
    """

    def __init__(self, formation: FormationConstraint):
        m = formation.num_robots
        live = formation.edge_weight > 0
        edges = formation.edges[live]
        i, j = edges[:, 0], edges[:, 1]
        leaders = np.flatnonzero(formation.leader_weight > 0)
        rows = len(i) + len(leaders)
        pair_rows, leader_rows = np.arange(len(i)), len(i) + np.arange(len(leaders))
        incidence = np.zeros((rows, m))
        touch = np.zeros((rows, m))
        np.add.at(incidence, (pair_rows, i), 1.0)
        np.add.at(incidence, (pair_rows, j), -1.0)
        incidence[leader_rows, leaders] = 1.0
        np.add.at(touch, (pair_rows, i), 2.0)     # 2 Σ_{e∋i} (4 w_e res_e)⁺ for pairs, once for the leader term
        np.add.at(touch, (pair_rows, j), 2.0)
        touch[leader_rows, leaders] = 1.0
        self.formation = formation
        self.num_robots = m
        self._rows = rows
        self._incidence_t = np.ascontiguousarray(incidence.T)   # (m, rows): r = x̃ @ Bᵀ, row-vector form
        self._incidence = incidence                             # (rows, m): ∇F = (c ⊙ r) @ B
        self._touch = 3.0 * touch
        self._w4 = np.concatenate([4.0 * formation.edge_weight[live], 4.0 * formation.leader_weight[leaders]])
        self._delta = np.concatenate([formation.edge_sq_length[live], formation.leader_sq_distance[leaders]])
        self._kappa = formation.anchor_weight.copy()
        self._kappa2 = 2.0 * formation.anchor_weight
        self._anchor = formation.anchor.copy()
        self._has_anchor = bool(np.any(formation.anchor_weight > 0))
        self.curvature_floor = formation.curvature_floor
        self.rounding_floor = formation.rounding_floor

    def evaluate(self, x: np.ndarray) -> BatchedEvaluation:
        """F, ∇F and the curvature bound at x̃ of shape (B, m, 2) (formulas: ``FormationConstraint.evaluate``)."""
        x = np.asarray(x, dtype=float)
        batch, m = x.shape[0], self.num_robots
        px, py = x[..., 0].copy(), x[..., 1].copy()       # contiguous: the products run on plain rows
        if self._rows:
            rx = px @ self._incidence_t
            ry = py @ self._incidence_t
            res = rx * rx + ry * ry - self._delta
            coef = self._w4 * res                          # 4 w (‖r‖² − δ), pair and leader rows alike
            value = 0.25 * np.einsum("br,br->b", coef, res)
            gx = (coef * rx) @ self._incidence
            gy = (coef * ry) @ self._incidence
            np.maximum(coef, 0.0, out=res)
            stretch = res @ self._touch
        else:
            value, gx, gy, stretch = np.zeros(batch), np.zeros((batch, m)), np.zeros((batch, m)), np.zeros((batch, m))
        if self._has_anchor:
            dx, dy = px - self._anchor[:, 0], py - self._anchor[:, 1]
            gx += self._kappa2 * dx
            gy += self._kappa2 * dy
            value += (dx * dx + dy * dy) @ self._kappa
        stretch += self.curvature_floor
        return BatchedEvaluation(value, np.stack([gx, gy], axis=-1), stretch)


def descend(formation: BatchedFormation, x, s_dot, duration: float, evaluation: BatchedEvaluation):
    """``controllers.coordinator.descend`` for every environment at once: x̃̇ = −∇F(x̃)·ṡ over ``duration``.

    Per environment: substep h = min(remaining, 1.5 / max_i(ṡ_i L_i)), halved (and the halved
    length kept as a cap for the rest of the call) while F does not decrease, and the rest of
    the time skipped once F is at its rounding floor or the decrease left is below F's rounding.
    ``running`` marks the environments still integrating, ``pending`` those whose current
    substep is not yet accepted; only they are updated, so each environment takes its own
    unbatched sequence of substeps.

    Args:
        x: (B, m, 2) x̃_d.  s_dot: (B, m) ṡ_i.  evaluation: F at x.
    Returns (x̃, evaluation at x̃, substeps (B,) int).
    """
    batch = x.shape[0]
    x = x.copy()
    value, gradient, curvature = evaluation.value.copy(), evaluation.gradient.copy(), evaluation.curvature.copy()
    remaining = np.full(batch, float(duration))
    cap = np.full(batch, np.inf)             # the coordinator's ``scale``: inf until a substep was halved
    substeps = np.zeros(batch, dtype=np.intp)
    floor = formation.rounding_floor
    running = remaining > 0.0
    while running.any():
        stiffness = (s_dot * curvature).max(axis=1)
        with np.errstate(divide="ignore"):
            h = np.where(stiffness * remaining <= 1.5, remaining, 1.5 / stiffness)
        np.minimum(h, cap, out=h)
        step_dir = gradient * s_dot[..., None]
        pending = running.copy()
        while pending.any():
            candidate = x - h[:, None, None] * step_dir
            trial = formation.evaluate(candidate)
            accept = pending & (trial.value <= value)
            if accept.any():
                x[accept] = candidate[accept]
                value[accept] = trial.value[accept]
                gradient[accept] = trial.gradient[accept]
                curvature[accept] = trial.curvature[accept]
                remaining[accept] -= h[accept]
                substeps[accept] += 1
            rejected = pending & ~accept
            # converged to rounding: F at its floor, or the decrease left below F's rounding here
            resolvable = h * np.sum(gradient * step_dir, axis=(1, 2)) > floor + 64.0 * EPS * value
            converged = rejected & ((value <= floor) | ~resolvable)
            running &= ~converged
            halve = rejected & ~converged
            h[halve] *= 0.5
            cap[halve] = h[halve]
            pending = halve
        running &= remaining > 0.0
    return x, BatchedEvaluation(value, gradient, curvature), substeps


@dataclass(frozen=True)
class BatchedReference:
    """``controllers.coordinator.Reference`` with a leading batch axis.

    position, velocity: (B, m, 2).  leader, leader_velocity: (B, 2).  s0, s0_dot: (B,).
    s_dot: (B, m).  formation_value: (B,).  rho: (B, m).  extra_error: (B,).
    holding: (B,) bool, the waiting rule holds that copy this step.
    """

    position: np.ndarray
    velocity: np.ndarray
    leader: np.ndarray
    leader_velocity: np.ndarray
    s0: np.ndarray
    s0_dot: np.ndarray
    s_dot: np.ndarray
    formation_value: np.ndarray
    rho: np.ndarray
    extra_error: np.ndarray
    holding: np.ndarray | None = None


class BatchedCoordinator:
    """B copies of ``Coordinator`` (virtual leader + virtual vehicles, §II), each with its own (s0, x̃_d).

    Built from one coordinator, whose gains, formation, path and frame every copy shares and
    whose current state every copy starts from (``reset`` puts chosen copies back there), and
    its waiting rule (``hold_error``: each copy holds on its own ρ, with the same hysteresis).
    """

    def __init__(self, coordinator: Coordinator, num_envs: int):
        self.template = coordinator
        self.formation = BatchedFormation(coordinator.formation)
        self.path = coordinator.path
        self.c, self.c0, self.alpha0 = coordinator.c, coordinator.c0, coordinator.alpha0
        self.alpha = coordinator.alpha.copy()
        self.frame = coordinator.frame
        self.hold_error = coordinator.hold_error
        self.num_robots = coordinator.num_robots
        self.num_envs = int(num_envs)
        self._s0_start = float(coordinator.s0)
        self._offsets_start = coordinator.offsets.copy()
        start = self.formation.evaluate(self._offsets_start[None])
        self._eval_start = start
        self.s0 = np.full(self.num_envs, self._s0_start)
        self.offsets = np.repeat(self._offsets_start[None], self.num_envs, axis=0)
        self._eval = BatchedEvaluation(np.repeat(start.value, self.num_envs), np.repeat(start.gradient, self.num_envs, 0),
                                       np.repeat(start.curvature, self.num_envs, 0))
        self._frame = None
        self.substeps_last = np.zeros(self.num_envs, dtype=np.intp)
        self._holding_start = bool(coordinator.holding)
        self.holding = np.full(self.num_envs, self._holding_start)

    def reset(self, mask) -> None:
        """Put the copies where ``mask`` (B,) is True back to the start state."""
        mask = np.asarray(mask, dtype=bool)
        self.s0[mask] = self._s0_start
        self.offsets[mask] = self._offsets_start
        self._eval.value[mask] = self._eval_start.value[0]
        self._eval.gradient[mask] = self._eval_start.gradient[0]
        self._eval.curvature[mask] = self._eval_start.curvature[0]
        self.holding[mask] = self._holding_start
        self._frame = None

    @property
    def at_end(self) -> np.ndarray:
        """(B,) the virtual leader has reached the end of its path."""
        return self.s0 >= self.path.length

    @property
    def formation_value(self) -> np.ndarray:
        return self._eval.value

    def leader_frame(self):
        """(p0(s0) (B, 2), ∂p0/∂s (B, 2), heading (B,), curvature (B,)), computed once per s0."""
        cached = self._frame
        if cached is None or not np.array_equal(cached[0], self.s0):
            s0 = self.s0.copy()
            cached = self._frame = (s0, *self.path.frames(s0))
        return cached[1:]

    def _rotate(self, offsets, heading):
        """R(θ0) x̃ for (B, m, 2) offsets: the path frame's rotation."""
        c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
        out = np.empty_like(offsets)
        out[..., 0] = offsets[..., 0] * c - offsets[..., 1] * s
        out[..., 1] = offsets[..., 0] * s + offsets[..., 1] * c
        return out

    def positions(self) -> np.ndarray:
        """x_id = p0(s0) + R x̃_id, (B, m, 2)."""
        point, _, heading, _ = self.leader_frame()
        if self.frame == "translating":
            return point[:, None, :] + self.offsets
        return point[:, None, :] + self._rotate(self.offsets, heading)

    def tracking_errors(self, positions) -> np.ndarray:
        """ρ_i = ‖x_i − x_id‖ (B, m), m."""
        offset = np.asarray(positions, dtype=float) - self.positions()
        dx, dy = offset[..., 0], offset[..., 1]
        return np.sqrt(dx * dx + dy * dy)

    def holds(self, rho) -> np.ndarray:
        """(B,) ``Coordinator.holds`` per copy: any ρ_i > hold_error, or held and some ρ_i still
        ≥ RESUME_FRACTION · hold_error (all False without a hold_error)."""
        if self.hold_error is None:
            return np.zeros(self.num_envs, dtype=bool)
        worst = np.max(rho, axis=1)
        return np.where(self.holding, worst >= RESUME_FRACTION * self.hold_error, worst > self.hold_error)

    def rates(self, rho, extra_error=0.0):
        """ṡ_i = c e^(−α_i ρ_i) (B, m) and ṡ0 = c0/‖∂p0/∂s0‖ e^(−α0 ρ_a) (B,), 0 at the path end;
        both 0 in the copies the waiting rule holds."""
        s_dot = self.c * np.exp(-self.alpha * rho)
        _, tangent, _, _ = self.leader_frame()
        speed = np.hypot(tangent[:, 0], tangent[:, 1])
        rho_a = rho.sum(axis=1) + extra_error
        s0_dot = np.where(self.at_end, 0.0, self.c0 / speed * np.exp(-self.alpha0 * rho_a))
        if self.hold_error is not None:
            held = self.holds(rho)
            s_dot[held] = 0.0
            s0_dot[held] = 0.0
        return s_dot, s0_dot

    def reference(self, rho, extra_error=0.0) -> BatchedReference:
        """References x_id and their velocities ẋ_id for tracking errors ρ (B, m): ``Coordinator.reference``."""
        rho = np.asarray(rho, dtype=float)
        extra = np.broadcast_to(np.asarray(extra_error, dtype=float), (self.num_envs,))
        s_dot, s0_dot = self.rates(rho, extra)
        point, tangent, heading, curvature = self.leader_frame()
        offsets_dot = self._eval.gradient * (-s_dot)[..., None]
        leader_velocity = tangent * s0_dot[:, None]
        position = self.positions()
        if self.frame == "translating":
            velocity = leader_velocity[:, None, :] + offsets_dot
        else:
            theta_dot = (curvature * s0_dot)[:, None]
            turned = position - point[:, None, :]
            velocity = leader_velocity[:, None, :] + self._rotate(offsets_dot, heading)
            velocity[..., 0] -= theta_dot * turned[..., 1]
            velocity[..., 1] += theta_dot * turned[..., 0]
        return BatchedReference(position, velocity, point, leader_velocity, self.s0.copy(), s0_dot, s_dot,
                                self._eval.value.copy(), rho, extra.copy(), self.holds(rho))

    def advance(self, reference: BatchedReference, dt: float) -> None:
        """Advance every copy's (s0, x̃_d) by dt with the rates of ``reference`` held over the step."""
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if reference.holding is not None:
            self.holding = reference.holding.copy()
        self.s0 = np.minimum(self.s0 + reference.s0_dot * dt, self.path.length)
        self.offsets, self._eval, self.substeps_last = descend(self.formation, self.offsets, reference.s_dot, dt,
                                                               self._eval)


@dataclass(frozen=True)
class BatchedCommand:
    """``TrackingCommand`` with a leading batch axis: v, omega, rho, delta_phi, heading_ref, avoidance (B, m)."""

    v: np.ndarray
    omega: np.ndarray
    rho: np.ndarray
    delta_phi: np.ndarray
    heading_ref: np.ndarray
    avoidance: np.ndarray


class BatchedTracker:
    """``Tracker.command`` (Algorithm III.1 with the ε-smoothed heading, eq. 1 avoidance and the
    approach brake) for poses of shape (B, m, 3).

    The gains γ and k may differ per environment: ``gamma`` and ``k`` of shape (B,) override
    the template tracker's (a population of gains evaluated as one batch).
    """

    def __init__(self, tracker: Tracker, num_envs: int, *, gamma=None, k=None):
        if len(getattr(tracker, "boxes", ())):   # its avoidance term is the discs' alone: say so, not ignore walls
            raise ValueError("box obstacles are not supported by the batched tracker (round obstacles only)")
        self.template = tracker
        self.num_envs = int(num_envs)
        self.gamma = self._per_env("gamma", tracker.gamma if gamma is None else gamma)
        self.k = self._per_env("k", tracker.k if k is None else k)
        self.epsilon = tracker.epsilon
        self.max_speed = tracker.max_speed
        self.max_turn_rate = tracker.max_turn_rate
        self.obstacle_distance = tracker.obstacle_distance
        self.robot_radius = tracker.robot_radius
        self.min_obstacle_distance = tracker.min_obstacle_distance
        self.obstacle_brake = tracker.obstacle_brake
        self.obstacles = tracker.obstacles
        self.obstacle_radius = tracker.obstacle_radius
        self._avoiding = bool(len(self.obstacles)) and self.obstacle_distance > 0

    def _per_env(self, name, value) -> np.ndarray:
        value = np.broadcast_to(np.asarray(value, dtype=float), (self.num_envs,)).copy()
        if not np.all(value > 0):
            raise ValueError(f"{name} must be > 0 in every environment")
        return value[:, None]

    def command(self, pose, velocity, ref_position, ref_velocity) -> BatchedCommand:
        """(v, ω) (B, m) for robots at ``pose`` (B, m, 3) moving with ``velocity`` (B, m, 2),
        tracking ``ref_position`` (B, m, 2) moving with ``ref_velocity`` (B, m, 2).

        The formulas of ``Tracker.command``, element by element, on contiguous (B, m) planes
        (x, y, φ, …): numpy's loops run several times faster on them than on strided columns.
        """
        px, py, phi = (np.ascontiguousarray(pose[..., c]) for c in range(3))
        vx, vy = np.ascontiguousarray(ref_velocity[..., 0]), np.ascontiguousarray(ref_velocity[..., 1])
        dx = ref_position[..., 0] - px
        dy = ref_position[..., 1] - py
        ddx = vx - velocity[..., 0]
        ddy = vy - velocity[..., 1]
        sq = dx * dx + dy * dy
        rho = np.sqrt(sq)
        cross = dx * ddy - dy * ddx                                   # ρ² φ̇_d
        phi_d = np.arctan2(dy, dx)
        eps = self.epsilon
        heading_ref = phi_d
        phi_d_dot = cross / np.maximum(sq, eps * eps)
        near = rho <= eps
        if near.any():
            heading_ref = phi_d.copy()
            heading_ref[near], phi_d_dot[near] = smoothed_heading(
                rho[near], dx[near], dy[near], ddx[near], ddy[near], vx[near], vy[near], phi[near], phi_d[near],
                cross[near], eps)
        delta_phi = wrap_angle(heading_ref - phi)
        v = self.gamma * rho * np.cos(delta_phi)
        omega = self.k * delta_phi + phi_d_dot
        if self._avoiding:
            avoidance, brake = self._obstacles(px, py, phi, v)
            v = v * brake
            omega = omega + avoidance
        else:
            avoidance = np.zeros_like(v)
        if self.max_speed < np.inf or self.max_turn_rate < np.inf:
            v, omega = saturate(v, omega, self.max_speed, self.max_turn_rate)
        return BatchedCommand(v, omega, rho, delta_phi, heading_ref, avoidance)

    def _obstacles(self, px, py, phi, v):
        """Eq. (1)'s steering term and the approach brake, (B, m) each: ``Tracker._obstacles``."""
        steer = np.zeros_like(px)
        factor = np.ones_like(px)
        d_min = min(self.min_obstacle_distance, 0.5 * self.obstacle_distance)
        for (ox, oy), radius in zip(self.obstacles, self.obstacle_radius):   # K is small: planes per obstacle
            tx, ty = ox - px, oy - py
            d = np.hypot(tx, ty) - self.robot_radius - radius
            active = d < self.obstacle_distance
            if not active.any():
                continue
            weight = np.where(active, 1.0 / np.maximum(d, self.min_obstacle_distance) ** 2, 0.0)
            bearing = np.arctan2(ty, tx)
            steer += weight * wrap_angle((np.pi + bearing) - phi)
            if self.obstacle_brake:
                approach = v * np.cos(bearing - phi) > 0
                room = np.clip((d - d_min) / (self.obstacle_distance - d_min), 0.0, 1.0)
                np.minimum(factor, np.where(active & approach, room, 1.0), out=factor)
        return steer, factor


def saturate(v, omega, max_speed: float, max_turn_rate: float):
    """``controllers.tracking.saturate`` without its fast path: one factor per robot so
    |v| ≤ v_max, |ω| ≤ ω_max. A robot within its limits gets factor 1, so its command is
    returned exactly as the fast path returns it."""
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.minimum(max_speed / np.abs(v), max_turn_rate / np.abs(omega))
    np.minimum(scale, 1.0, out=scale)
    return v * scale, omega * scale


def unicycle_step(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """The kinematic world's exact unicycle integral (``testbed.worlds.unicycle_step``) for
    poses (..., 3): the chord form Δ = v·dt·sinc(ω dt / 2)·(cos, sin)(φ + ω dt / 2)."""
    half = 0.5 * omega * dt
    sinc = np.divide(np.sin(half), half, out=np.ones_like(half), where=half != 0.0)
    chord = v * dt * sinc
    mid = pose[..., 2] + half
    out = np.empty_like(pose)
    out[..., 0] = pose[..., 0] + chord * np.cos(mid)
    out[..., 1] = pose[..., 1] + chord * np.sin(mid)
    out[..., 2] = wrap_angle(pose[..., 2] + omega * dt)
    return out
