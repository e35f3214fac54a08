"""The coordination layer of §II: a virtual leader on p0(s0) and m virtual vehicles.

State: the leader's path parameter s0 and the virtual vehicles' formation-frame positions
x̃_1d … x̃_md. Per control step, given the measured tracking errors ρ_i = ‖x_i − x_id‖:

    ṡ_i  = c · e^(−α_i ρ_i)                               (evolution of the reference points)
    x̃̇_id = −∂F(x̃_d)/∂x̃_id · ṡ_i                         (steepest descent on F)
    ṡ0   = c0 / ‖∂p0(s0)/∂s0‖ · e^(−α0 ρ_a),  ρ_a = Σ_i ρ_i (+ any extra error, e.g. a pushed crate's)

and the references handed to the trackers are x_id = p0(s0) + R x̃_id, where R = I in the
paper's translating frame (``frame="translating"``) and R = R(θ0(s0)) turns with the path
tangent in ``frame="path"`` (a formation that keeps its orientation relative to the path, as
pushing needs). The leader stops at the end of the path.

Beyond the paper, a waiting rule (``hold_error``, m; None: the paper's law unchanged): the
exponential only slows the leader behind a robot that cannot move (a stalled robot's ρ_i grows,
ṡ0 falls but never to 0, and a carried plate is pulled off the stuck robot's deck). With it set,
once any ρ_i > hold_error the leader and the virtual vehicles hold, ṡ0 = ṡ_i = 0, and they stay
held until every ρ_i < RESUME_FRACTION · hold_error (0.9: the hysteresis). The robots lag their
references by ρ ≈ ṡ0/γ while they follow (the tracker's v = γρ cos Δφ), and the leader runs on
for as long as a stalled robot's ρ_i takes to grow from that lag to hold_error: a threshold
just above the lag makes the leader wait at once. Resuming below 0.9 of it asks every robot to
be back within its ordinary lag; a deeper hysteresis only makes each hold that sensor noise
trips (ρ_i jitters by the noise around the lag) wait longer for every robot to close in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.formation import FormationConstraint
from controllers.paths import ReferencePath

EPS = float(np.finfo(float).eps)

FRAMES = ("translating", "path")
RESUME_FRACTION = 0.9   # held until every ρ_i < RESUME_FRACTION · hold_error (see the module docstring)
_IDENTITY = np.eye(2)
_IDENTITY.setflags(write=False)


@dataclass(frozen=True)
class _PathFrame:
    s0: float
    point: np.ndarray
    tangent: np.ndarray
    speed: float        # ‖∂p0/∂s0‖
    curvature: float
    rotation: np.ndarray


@dataclass(frozen=True)
class Reference:
    """What the coordinator hands to the trackers at one instant.

    position: (m, 2) x_id, m.          velocity: (m, 2) ẋ_id, m/s.
    leader: (2,) x0 = p0(s0), m.       leader_velocity: (2,) ẋ0, m/s.
    s0: leader path parameter, m.      s0_dot: ṡ0, m/s.
    s_dot: (m,) ṡ_i.                   formation_value: F(x̃_d).
    rho: (m,) the tracking errors ρ_i the rates were computed from, m.
    extra_error: what was added to ρ_a besides them, m.
    holding: the waiting rule holds the leader and the virtual vehicles (ṡ0 = ṡ_i = 0) this step.
    """

    position: np.ndarray
    velocity: np.ndarray
    leader: np.ndarray
    leader_velocity: np.ndarray
    s0: float
    s0_dot: float
    s_dot: np.ndarray
    formation_value: float
    rho: np.ndarray
    extra_error: float
    holding: bool = False


class Coordinator:
    """Virtual leader + virtual vehicles (§II), integrated so that F never increases.

    Integration of the gradient flow: explicit Euler substeps whose length is bounded by the
    local curvature of F, h ≤ 1 / max_i(ṡ_i L_i) with L_i the per-robot curvature bound of
    ``FormationConstraint.evaluate`` (|vᵀ∇²F v| ≤ Σ_i L_i ‖v_i‖²). For such h the descent
    lemma gives F(x̃⁺) ≤ F(x̃) − (h/2) Σ_i ṡ_i ‖∂F/∂x̃_i‖². Because the bound is taken at the
    start of a substep, every substep is also checked and halved until F(x̃⁺) ≤ F(x̃) holds in
    floating point, so F is non-increasing for any control step dt a caller picks; a stiff
    formation (large c, many robots, long edges) just takes more substeps.

    Args:
        formation: the formation constraint F.
        path: the leader's reference path p0 (arc-length parameterized).
        c: gain of ṡ_i (> 0).
        alpha: α_i (> 0), scalar or (m,).
        c0: leader speed gain (> 0), m/s on an arc-length path.
        alpha0: α0 (> 0).
        frame: "translating" (the paper) or "path".
        initial_offsets: (m, 2) x̃_d at t = 0 in the formation frame; default
            ``formation.offsets``.
        s0: initial leader parameter, m.
        hold_error: the waiting rule's threshold on ρ_i (m, > 0; see the module docstring), or
            None for the paper's law.
    """

    def __init__(
        self,
        formation: FormationConstraint,
        path: ReferencePath,
        *,
        c: float = 1.0,
        alpha=1.0,
        c0: float = 0.2,
        alpha0: float = 1.0,
        frame: str = "translating",
        initial_offsets=None,
        s0: float = 0.0,
        hold_error: float | None = None,
    ):
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
        for name, value in (("c", c), ("c0", c0), ("alpha0", alpha0)) + ((("hold_error", hold_error),)
                                                                       if hold_error is not None else ()):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        m = formation.num_robots
        self.alpha = np.broadcast_to(np.asarray(alpha, dtype=float), (m,)).copy()
        if not np.all(np.isfinite(self.alpha) & (self.alpha > 0)):
            raise ValueError("alpha must be finite and > 0")
        offsets = formation.offsets if initial_offsets is None else initial_offsets
        if offsets is None:
            raise ValueError("initial_offsets are needed: the formation has no known configuration")
        self.formation = formation
        self.path = path
        self.c = float(c)
        self.c0 = float(c0)
        self.alpha0 = float(alpha0)
        self.frame = frame
        self.num_robots = m
        self.s0 = float(np.clip(s0, 0.0, path.length))
        self.offsets = np.array(offsets, dtype=float).reshape(m, 2)
        self._eval = formation.evaluate(self.offsets)
        self._frame_cache = None
        self.substeps_last = 0
        self.hold_error = None if hold_error is None else float(hold_error)
        self.holding = False   # the waiting rule's state: held at the last step
        self.hold_exempt = None   # (m,) bool: robots the waiting rule does not wait for (kept off by a failed one)
        self._measured_against = (None, None, None)   # (leader frame, x̃_d, x_id) of the last tracking_errors

    # -- state ----------------------------------------------------------------------------

    def reform(self, formation: FormationConstraint) -> None:
        """Descend a new F from here on (beyond the paper: F rebuilt over the robots left when one
        fails, ``testbed.shapes.formation_over``); the virtual vehicles start from where they are."""
        if formation.num_robots != self.num_robots:
            raise ValueError(f"the new formation has {formation.num_robots} robots, the coordinator {self.num_robots}")
        self.formation = formation
        self._eval = formation.evaluate(self.offsets)

    def replan(self, path: ReferencePath, s0: float = 0.0) -> None:
        """Put the virtual leader on a new path p0 at s0 (beyond the paper: a pushed crate's
        recovery, ``testbed.planning.recovery``); the virtual vehicles x̃_d keep their offsets."""
        self.path = path
        self.s0 = float(np.clip(s0, 0.0, path.length))
        self._frame_cache = None

    @property
    def at_end(self) -> bool:
        """The virtual leader has reached the end of its path."""
        return self.s0 >= self.path.length

    @property
    def formation_value(self) -> float:
        """F(x̃_d) of the current virtual vehicles."""
        return self._eval.value

    def leader(self) -> np.ndarray:
        """x0 = p0(s0)."""
        return self._leader_frame().point

    def _leader_frame(self) -> "_PathFrame":
        """p0, ∂p0/∂s, κ and the formation rotation R at the current s0, computed once per s0."""
        frame = self._frame_cache
        if frame is None or frame.s0 != self.s0:
            s0 = self.s0
            point, tangent, heading, curvature = self.path.frame_at(s0)
            if self.frame == "translating":
                rotation = _IDENTITY
            else:
                c, s = math.cos(heading), math.sin(heading)
                rotation = np.array([[c, -s], [s, c]])
            # ‖∂p0/∂s0‖ is 1 on these arc-length paths; ṡ0 still divides by it, as the paper writes it
            frame = self._frame_cache = _PathFrame(
                s0, point, tangent, math.hypot(tangent[0], tangent[1]), curvature, rotation,
            )
        return frame

    def rotation(self) -> np.ndarray:
        """R (2, 2): the formation frame's rotation at s0 (the identity in the translating frame)."""
        return self._leader_frame().rotation

    def positions(self) -> np.ndarray:
        """x_id = p0(s0) + R x̃_id, (m, 2): the reference points, without the rates."""
        frame = self._leader_frame()
        if self.frame == "translating":
            return frame.point + self.offsets
        return frame.point + self.offsets @ frame.rotation.T

    def tracking_errors(self, positions) -> np.ndarray:
        """ρ_i = ‖x_i − x_id‖, m, of robots at ``positions`` (m, 2): the errors ``rates`` takes.

        A square root of the squared sum rather than np.hypot, which costs several times more
        and guards against over/underflow that distances in metres never reach.
        """
        references = self.positions()
        self._measured_against = (self._frame_cache, self.offsets, references)   # ``reference`` hands these on
        offset = np.asarray(positions, dtype=float) - references
        dx, dy = offset[:, 0], offset[:, 1]
        return np.sqrt(dx * dx + dy * dy)

    def to_formation_frame(self, positions) -> np.ndarray:
        """x̃ = Rᵀ (x − p0(s0)): world positions expressed in the formation frame."""
        frame = self._leader_frame()
        return (np.asarray(positions, dtype=float) - frame.point) @ frame.rotation

    # -- the paper's rates ----------------------------------------------------------------

    def holds(self, rho) -> bool:
        """The waiting rule for this step's ρ_i: held while any ρ_i > hold_error, and after that
        until every ρ_i < RESUME_FRACTION · hold_error (False without a hold_error)."""
        if self.hold_error is None:
            return False
        if self.hold_exempt is not None and self.hold_exempt.any():
            rho = np.asarray(rho)[~self.hold_exempt]
            if not rho.size:
                return False
        worst = _largest(np.asarray(rho, dtype=float))
        return worst >= RESUME_FRACTION * self.hold_error if self.holding else worst > self.hold_error

    def rates(self, rho, extra_error: float = 0.0) -> tuple[np.ndarray, float]:
        """ṡ_i = c e^(−α_i ρ_i) and ṡ0 = c0/‖∂p0/∂s0‖ e^(−α0 ρ_a); ṡ0 = 0 at the path end.

        ``extra_error`` (m, ≥ 0) is added to ρ_a = Σ ρ_i, so anything else the formation must
        wait for (a pushed crate off its course) slows the leader the same way. Under the
        waiting rule (``holds``) both are 0.
        """
        rho = np.asarray(rho, dtype=float)
        if rho.shape != (self.num_robots,):
            rho = np.broadcast_to(rho, (self.num_robots,))
        return self._rates(rho, extra_error, self.hold_error is not None and self.holds(rho))

    def _rates(self, rho: np.ndarray, extra_error, holding: bool) -> tuple[np.ndarray, float]:
        """``rates`` of ρ (m,) with the waiting rule's answer for it, ``holding``, already known."""
        if holding:
            return np.zeros(self.num_robots), 0.0
        s_dot = self.c * np.exp(-self.alpha * rho)
        if self.at_end:
            return s_dot, 0.0
        rho_a = float(rho.sum()) + float(extra_error)
        return s_dot, self.c0 / self._leader_frame().speed * math.exp(-self.alpha0 * rho_a)

    def reference(self, rho, extra_error: float = 0.0) -> Reference:
        """References and their velocities at the current state, for tracking errors ρ.

        ẋ_id = ∂p0/∂s0 ṡ0 + R x̃̇_id + Ṙ x̃_id, with Ṙ = θ̇0 R J (J the 90° rotation) in the path
        frame, θ̇0 = κ(s0) ṡ0 on an arc-length path, and Ṙ = 0 in the translating frame.
        """
        rho = np.asarray(rho, dtype=float)
        each = rho if rho.shape == (self.num_robots,) else np.broadcast_to(rho, (self.num_robots,))
        holding = self.holds(each)   # once: for the rates and for the reference's ``holding``
        s_dot, s0_dot = self._rates(each, extra_error, holding)
        frame = self._leader_frame()
        offsets_dot = self._eval.gradient * (-s_dot)[:, None]
        leader_velocity = frame.tangent * s0_dot
        frame_then, offsets_then, position = self._measured_against
        if frame_then is not frame or offsets_then is not self.offsets:   # not the state ρ was measured at
            position = self.positions()
        self._measured_against = (None, None, None)   # handed on once: the reference owns it
        if self.frame == "translating":
            velocity = leader_velocity + offsets_dot
        else:
            theta_dot = frame.curvature * s0_dot
            turned = position - frame.point
            velocity = (leader_velocity + offsets_dot @ frame.rotation.T
                        + theta_dot * np.column_stack([-turned[:, 1], turned[:, 0]]))
        return Reference(
            position=position,
            velocity=velocity,
            leader=frame.point,
            leader_velocity=leader_velocity,
            s0=self.s0,
            s0_dot=s0_dot,
            s_dot=s_dot,
            formation_value=self._eval.value,
            rho=rho,
            extra_error=float(extra_error),
            holding=holding,
        )

    def descent_substeps(self, dt: float) -> int:
        """About how many substeps ``descend`` takes per control step of ``dt`` s now.

        Each substep is at most 1.5 / max_i(ṡ_i L_i) long and ṡ_i ≤ c, so a step needs about
        c · max_i L_i · dt / 1.5 of them (L_i the curvature bound of F at the current x̃_d): the
        work grows with the gain c, the formation's size and weights, and the control period.
        """
        return int(math.ceil(self.c * float(np.max(self._eval.curvature)) * dt / 1.5))

    # -- integration ----------------------------------------------------------------------

    def advance(self, rho, dt: float, extra_error: float = 0.0, *, reference: Reference | None = None) -> None:
        """Advance (s0, x̃_d) by dt with the rates of tracking errors ρ held over the step.

        ``reference``: what ``reference`` returned for this step. The rates depend only on ρ,
        the extra error and s0, so when those three are the reference's, its rates are reused
        instead of computed a second time; otherwise they are computed afresh.
        """
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if (reference is not None and reference.s0 == self.s0 and reference.extra_error == extra_error
                and (reference.rho is rho or np.array_equal(reference.rho, rho))):
            s_dot, s0_dot = reference.s_dot, reference.s0_dot
            if self.hold_error is not None:
                # the rule's answer for this ρ from this state (applying it twice gives it again)
                self.holding = reference.holding
        else:
            s_dot, s0_dot = self.rates(rho, extra_error)
            if self.hold_error is not None:
                self.holding = self.holds(rho)
        self.s0 = min(self.s0 + s0_dot * dt, self.path.length)
        self.offsets, self._eval, self.substeps_last = descend(self.formation, self.offsets, s_dot, dt, self._eval)


_SHORT = 64   # up to this many robots, Python's max of a list costs less than numpy's reduction


def _largest(values: np.ndarray) -> float:
    """float(values.max()), NaN when some value is NaN; on a short array from its list."""
    if values.size > _SHORT or values.ndim != 1:
        return float(values.max())
    listed = values.tolist()
    if math.isnan(sum(listed)):   # a NaN (or inf − inf): numpy's max says which
        return float(values.max())
    return max(listed)


def descend(formation: FormationConstraint, x, s_dot, duration: float, evaluation=None):
    """Integrate x̃̇ = −∇F(x̃)·ṡ over ``duration`` by curvature-bounded, checked Euler substeps.

    Substep h = min(remaining, 1.5 / max_i(ṡ_i L_i)): with the curvature bound L_i of
    ``FormationConstraint.evaluate``, max_i ṡ_i L_i bounds the eigenvalues of diag(ṡ) ∇²F
    (|uᵀ D^½ ∇²F D^½ u| ≤ Σ_i ṡ_i L_i ‖u_i‖², D = diag(ṡ)), and any h < 2 / λ_max decreases F.
    A substep whose F does not decrease (the bound was taken at its start) is halved until it
    does. The flow has converged, and the remaining time is skipped, once F is down to its
    rounding floor, or once a failed substep's first-order decrease h ∇F·(ṡ∇F) is below the
    rounding of F where it is (robots with ṡ_i ≈ 0 hold the others at a minimum with F > 0:
    halving further only finds rounding noise, and would creep on by ever smaller substeps).

    Returns (x̃, evaluation at x̃, number of substeps).
    """
    ev = formation.evaluate(x) if evaluation is None else evaluation
    remaining = float(duration)
    floor = formation.rounding_floor
    substeps = 0
    scale = None
    while remaining > 0.0:
        stiffness = _largest(s_dot * ev.curvature)
        h = remaining if stiffness * remaining <= 1.5 else 1.5 / stiffness
        if scale is not None:
            h = min(h, scale)
        step_dir = ev.gradient * s_dot[:, None]
        while True:
            candidate = x - h * step_dir
            trial = formation.evaluate(candidate)
            if trial.value <= ev.value:
                break
            if ev.value <= floor:  # converged to rounding: nothing left to descend
                return x, ev, substeps
            if h * float(np.sum(ev.gradient * step_dir)) <= floor + 64.0 * EPS * ev.value:
                return x, ev, substeps   # the decrease left is below F's rounding here
            h *= 0.5
            scale = h  # the bound was optimistic here; keep the smaller step for this call
        x, ev = candidate, trial
        remaining -= h
        substeps += 1
    return x, ev, substeps
