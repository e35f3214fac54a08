"""The tracking layer of §III and §IV.A: Algorithm III.1 for unicycles, with obstacle avoidance.

For each robot at (x, y, φ) tracking its reference point x_d moving with velocity ẋ_d:

    Δ = x_d − x,  ρ = ‖Δ‖,  φ_d = atan2(Δy, Δx)
    v = γ ρ cos Δφ,   ω = k Δφ + φ̇_d + Σ_ob w_OA(d) (φ_OA − φ)          (Algorithm III.1, eq. 1)

with Δφ = φ̂_d − φ and the smoothed heading φ̂_d of §III for ρ ≤ ε,

    φ̂_d = [φ_d (−2ρ³ + 3ερ²) + θ_r (−2(ε−ρ)³ + 3ε(ε−ρ)²)] / ε³,

which is the smoothstep blend θ_r + w(ρ) (φ_d − θ_r) with w = 3u² − 2u³, u = ρ/ε (the two
weights of the paper sum to 1). The difference φ_d − θ_r is wrapped to (−π, π], i.e. the two
angles are taken on the same branch, so the blend turns the short way. θ_r is the heading of
the reference velocity (the robot's own heading when the reference stands still).

φ̇_d = (Δx Δẏ − Δy Δẋ) / ρ², from Δ̇ = ẋ_d − ẋ (reference velocity minus the robot's own).
Inside the ε-ball the feedforward is the derivative of the blend, w φ̇_d + ẇ (φ_d − θ_r),
written without dividing by ρ so it is finite at ρ = 0; the rate of θ_r itself is not fed
forward (it needs the reference acceleration) and is left to the k Δφ term.

Obstacle avoidance (eq. 1): w_OA(d) = 1/d² for d < d_OA and 0 otherwise,
φ_OA = π + atan2(y_ob − y, x_ob − x). Here d is measured from the robot's rim to the surface
of a round obstacle (both radii 0 give the paper's point robot and point obstacle), and is
floored at ``min_obstacle_distance`` so the weight stays finite on contact. For a box obstacle
(walls, doorways) (x_ob, y_ob) is the box's point nearest the robot's centre — for a disc that
point lies on the line to the centre, so the two bearings agree — and d is the rim's distance to it.

One addition to the paper, on by default (``obstacle_brake``): eq. (1) only steers, and
v = γρ cos Δφ turns negative when the robot faces away from a reference that lies behind an
obstacle — a robot that has just turned away then backs straight into it. So while the
robot's motion (the sign of v along its heading) points towards an obstacle closer than
d_OA, v is scaled by (d − d_min) / (d_OA − d_min), d_min = ``min_obstacle_distance``: approach
slows to zero before contact and moving away is never slowed. Turn it off to get the paper's behaviour exactly.

Commands are saturated to |v| ≤ v_max, |ω| ≤ ω_max by one common factor per robot, which
keeps the commanded curvature ω / v.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.angles import wrap_angle
from controllers.geometry import box_distance


@dataclass(frozen=True)
class TrackingCommand:
    """(v, ω) per robot and the quantities they came from.

    v: (m,) m/s.  omega: (m,) rad/s.  rho: (m,) ρ, m.  delta_phi: (m,) Δφ, rad.
    heading_ref: (m,) φ̂_d, rad.  avoidance: (m,) the obstacle term of ω, rad/s.
    """

    v: np.ndarray
    omega: np.ndarray
    rho: np.ndarray
    delta_phi: np.ndarray
    heading_ref: np.ndarray
    avoidance: np.ndarray

    def __iter__(self):
        """``v, omega = tracker.command(...)``: the tracker contract (controllers.protocols)."""
        return iter((self.v, self.omega))


class Tracker:
    """Algorithm III.1 with the ε-smoothed heading and reactive obstacle avoidance, vectorized.

    Args:
        gamma: γ > 0, 1/s.
        k: k > 0, 1/s.
        epsilon: ε > 0, radius of the smoothed-heading ball, m.
        max_speed: v_max > 0, m/s (inf for none).
        max_turn_rate: ω_max > 0, rad/s (inf for none).
        obstacle_distance: d_OA ≥ 0, m (0 turns avoidance off).
        obstacles: (K, 2) obstacle centres, m.
        obstacle_radius: (K,) or scalar obstacle radii, m.
        robot_radius: robot rim radius, m.
        min_obstacle_distance: floor on d in w_OA = 1/d², m.
        obstacle_brake: slow approach to obstacles closer than d_OA (see the module notes).
        boxes: (B, 5) box obstacles x, y, length_x, length_y (m), yaw (rad); their d and bearing
            are to the box's nearest point, their columns after the discs' in ``clearance``.
    """

    def __init__(
        self,
        *,
        gamma: float = 2.0,
        k: float = 3.0,
        epsilon: float = 0.05,
        max_speed: float = np.inf,
        max_turn_rate: float = np.inf,
        obstacle_distance: float = 0.0,
        obstacles=None,
        obstacle_radius=0.0,
        robot_radius: float = 0.0,
        min_obstacle_distance: float = 0.02,
        obstacle_brake: bool = True,
        boxes=None,
    ):
        for name, value in (("gamma", gamma), ("k", k), ("epsilon", epsilon),
                            ("max_speed", max_speed), ("max_turn_rate", max_turn_rate),
                            ("min_obstacle_distance", min_obstacle_distance)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not obstacle_distance >= 0 or not robot_radius >= 0:
            raise ValueError("obstacle_distance and robot_radius must be ≥ 0")
        self.gamma = float(gamma)
        self.k = float(k)
        self.epsilon = float(epsilon)
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        self.obstacle_distance = float(obstacle_distance)
        self.robot_radius = float(robot_radius)
        self.min_obstacle_distance = float(min_obstacle_distance)
        self.obstacle_brake = bool(obstacle_brake)
        self.obstacles = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, dtype=float).reshape(-1, 2)
        self.obstacle_radius = np.broadcast_to(np.asarray(obstacle_radius, dtype=float), (len(self.obstacles),)).copy()
        self.boxes = np.zeros((0, 5)) if boxes is None else np.asarray(boxes, dtype=float).reshape(-1, 5)

    def command(self, pose, velocity, ref_position, ref_velocity) -> TrackingCommand:
        """(v, ω) for robots at ``pose`` (m, 3) moving with ``velocity`` (m, 2), tracking
        reference points ``ref_position`` (m, 2) that move with ``ref_velocity`` (m, 2)."""
        pose = np.asarray(pose, dtype=float)
        ref_position = np.asarray(ref_position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        ref_velocity = np.asarray(ref_velocity, dtype=float)
        law = self._few(pose, velocity, ref_position, ref_velocity) if len(pose) <= _FEW else None
        v, omega, rho, delta_phi, heading_ref = law or self._law(pose, velocity, ref_position, ref_velocity)
        if self._avoiding:
            avoidance, brake = self._obstacles(pose, v)
            v = v * brake
            omega = omega + avoidance
        else:
            avoidance = np.zeros(len(v))
        if self.max_speed < np.inf or self.max_turn_rate < np.inf:
            v, omega = saturate(v, omega, self.max_speed, self.max_turn_rate)
        return TrackingCommand(v, omega, rho, delta_phi, heading_ref, avoidance)

    def _few(self, pose, velocity, ref_position, ref_velocity):
        """``_law`` for a few robots outside the ε-ball, on Python floats: the same operations in the
        same order, correctly rounded alike, with numpy's arctan2 and cos on arrays laid out as
        ``_law`` has them (so any SIMD variant numpy picks is the one it picks there). A numpy call
        on a handful of numbers costs about as much as on hundreds: this does eight where ``_law``
        does thirty. None (``_law`` decides) when a robot is inside the ε-ball or ρ is NaN."""
        m = len(pose)
        eps = self.epsilon
        floor = eps * eps
        if not (m and floor > 0 and pose.shape == (m, 3) and velocity.shape == ref_position.shape
                == ref_velocity.shape == (m, 2)):
            return None
        deltas, rho, rates = [], [], []
        for (x, y, _), (x_d, y_d), (vx, vy), (vx_d, vy_d) in zip(pose.tolist(), ref_position.tolist(),
                                                                 velocity.tolist(), ref_velocity.tolist()):
            dx, dy = x_d - x, y_d - y
            sq = dx * dx + dy * dy
            distance = math.sqrt(sq)
            if not distance > eps:
                return None
            deltas.append((dx, dy))
            rho.append(distance)
            rates.append((dx * (vy_d - vy) - dy * (vx_d - vx)) / (sq if sq >= floor else floor))
        delta = np.array(deltas)
        phi_d = np.arctan2(delta[:, 1], delta[:, 0])
        turn = [heading - phi for heading, phi in zip(phi_d.tolist(), pose[:, 2].tolist())]
        if all(-math.pi < a < math.pi for a in turn):   # wrap_angle's common case
            delta_phi = np.array(turn)
        else:
            delta_phi = wrap_angle(np.array(turn))
            turn = delta_phi.tolist()
        gamma, k = self.gamma, self.k
        v = [gamma * r * c for r, c in zip(rho, np.cos(delta_phi).tolist())]
        omega = [k * a + rate for a, rate in zip(turn, rates)]
        return np.array(v), np.array(omega), np.array(rho), delta_phi, phi_d

    def _law(self, pose, velocity, ref_position, ref_velocity):
        """(v, ω, ρ, Δφ, φ̂_d) of Algorithm III.1 without the obstacle term, as arrays."""
        phi = pose[:, 2]
        delta = ref_position - pose[:, :2]
        delta_dot = ref_velocity - velocity
        dx, dy = delta[:, 0], delta[:, 1]
        sq = dx * dx + dy * dy
        rho = np.sqrt(sq)        # not np.hypot: several times slower, and no ρ here under/overflows
        cross = dx * delta_dot[:, 1] - dy * delta_dot[:, 0]   # ρ² φ̇_d
        phi_d = np.arctan2(dy, dx)

        # Outside the ε-ball φ̂_d = φ_d and φ̇_d = ρ²φ̇_d / ρ² (there ρ² > ε², so the floor on
        # the divisor changes nothing); the robots inside are overwritten.
        eps = np.float64(self.epsilon)   # a numpy scalar: ε so small that ε³ underflows gives inf, not ZeroDivisionError
        heading_ref = phi_d
        phi_d_dot = cross / np.maximum(sq, eps * eps)
        if len(rho) and not _smallest(rho) > eps:   # (a NaN ρ does not hide the others)
            near = np.flatnonzero(rho <= eps)   # indices: the gathers below cost O(few), not O(m)
            heading_ref = phi_d.copy()
            heading_ref[near], phi_d_dot[near] = smoothed_heading(
                rho[near], dx[near], dy[near], delta_dot[near, 0], delta_dot[near, 1], ref_velocity[near, 0],
                ref_velocity[near, 1], phi[near], phi_d[near], cross[near], eps)

        delta_phi = wrap_angle(heading_ref - phi)
        v = self.gamma * rho * np.cos(delta_phi)
        omega = self.k * delta_phi + phi_d_dot
        return v, omega, rho, delta_phi, heading_ref

    @property
    def _avoiding(self) -> bool:
        return bool(len(self.obstacles) or len(self.boxes)) and self.obstacle_distance > 0

    def avoidance(self, pose) -> np.ndarray:
        """Σ_ob w_OA(d) · wrap(φ_OA − φ) per robot (eq. 1), rad/s."""
        return self._obstacles(np.asarray(pose, dtype=float), np.zeros(len(pose)))[0]

    def _obstacles(self, pose, v):
        """The eq. (1) steering term and the approach brake factor on v, per robot."""
        if not self._avoiding:
            m = len(pose)
            return np.zeros(m), np.ones(m)
        return obstacle_avoidance(pose, v, self.obstacles, self.obstacle_radius, robot_radius=self.robot_radius,
                                  obstacle_distance=self.obstacle_distance,
                                  min_obstacle_distance=self.min_obstacle_distance, brake=self.obstacle_brake,
                                  boxes=self.boxes)

    def clearance(self, positions) -> np.ndarray:
        """(m, K + B) rim-to-surface distance of each robot to each disc, then each box, m."""
        to_ob = self.obstacles[None, :, :] - np.asarray(positions, dtype=float)[:, None, :2]
        discs = np.hypot(to_ob[..., 0], to_ob[..., 1]) - self.robot_radius - self.obstacle_radius[None, :]
        if not len(self.boxes):
            return discs
        boxes = box_distance(np.asarray(positions, dtype=float)[:, :2], self.boxes).distance - self.robot_radius
        return np.concatenate([discs, boxes], axis=1)


_SHORT = 64   # up to this many robots, Python's min of a list costs less than numpy's reduction
_FEW = 8      # up to this many robots, the tracking law on Python floats costs less than numpy's (``_few``)
_FEW_TESTS = 16   # up to this many values, Python's abs and max of a list cost less than numpy's


def _smallest(values: np.ndarray) -> float:
    """min(values), or NaN, for ``not _smallest(values) > eps``: the robots inside the ε-ball.

    On a short list Python's min skips a NaN unless it comes first (then it returns it): either
    way the test is True whenever some value that is not NaN is ≤ ε, as with numpy's min."""
    if len(values) > _SHORT:
        return values.min()
    return min(values.tolist())


def smoothed_heading(rho, dx, dy, ddx, ddy, vx, vy, phi, phi_d, cross, eps):
    """§III inside the ε-ball, for the robots with ρ ≤ ε (gathered arrays of any one shape):
    (φ̂_d = θ_r + w (φ_d − θ_r), its rate w φ̇_d + ẇ (φ_d − θ_r)), w = 3u² − 2u³, u = ρ/ε.

    (dx, dy) = x_d − x, (ddx, ddy) its rate, (vx, vy) = ẋ_d, cross = ρ² φ̇_d. Written without
    dividing by ρ, so it is finite at ρ = 0. Shared by ``Tracker`` and the batched tracker.
    """
    dot = dx * ddx + dy * ddy                                                 # ρ ρ̇
    u = rho / eps
    weight = u * u * (3.0 - 2.0 * u)
    theta_r = np.where(vx * vx + vy * vy > 1e-18, np.arctan2(vy, vx), phi)   # ‖ẋ_d‖ > 1e-9
    gap = wrap_angle(phi_d - theta_r)
    # w φ̇_d = (3/ε² − 2ρ/ε³) ρ² φ̇_d ; ẇ = 6 (1 − u)/ε² · ρ ρ̇
    rate = (3.0 / eps**2 - 2.0 * rho / eps**3) * cross + 6.0 * (1.0 - u) / eps**2 * dot * gap
    return theta_r + weight * gap, rate


def obstacle_avoidance(pose, v, obstacles, obstacle_radius, *, robot_radius: float, obstacle_distance: float,
                       min_obstacle_distance: float = 0.02, brake: bool = True, boxes=None):
    """Eq. (1)'s obstacle term for any tracker: (steer (m,) rad/s to add to ω, factor (m,) on v).

    steer = Σ_ob w_OA(d) · wrap(φ_OA − φ), w_OA(d) = 1/max(d, d_min)² for d < d_OA, else 0, with
    d the robot's rim to the obstacle's surface and φ_OA = π + bearing to the obstacle (the
    paper's term). ``brake``: the testbed's addition (module notes): while the motion sign(v)
    points towards an obstacle within d_OA, v is scaled by (d − d_min)/(d_OA − d_min) ∈ [0, 1].

    pose (m, 3); v (m,) the command the brake applies to; obstacles (K, 2) centres, m;
    obstacle_radius (K,), m; boxes (B, 5) x, y, length_x, length_y (m), yaw (rad) or None: for a
    box, d is the rim's distance to the box's point nearest the robot's centre and the bearing is
    to that point (for a disc that point lies on the line to the centre: the same bearing).
    """
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 2)
    obstacle_radius = np.asarray(obstacle_radius, dtype=float)
    m = len(pose)
    to_ob = obstacles[None, :, :] - pose[:, None, :2]          # (m, K, 2)
    centre = np.hypot(to_ob[..., 0], to_ob[..., 1])
    d = centre - robot_radius - obstacle_radius[None, :]
    bearing = np.arctan2(to_ob[..., 1], to_ob[..., 0])
    if boxes is not None and len(boxes):
        near = box_distance(pose[:, :2], boxes)
        # towards a box is against its outward normal (from inside too, where the way out is ahead)
        d = np.concatenate([d, near.distance - robot_radius], axis=1)
        bearing = np.concatenate([bearing, np.arctan2(-near.normal[..., 1], -near.normal[..., 0])], axis=1)
    active = d < obstacle_distance
    weight = np.where(active, 1.0 / np.maximum(d, min_obstacle_distance) ** 2, 0.0)
    phi_oa = np.pi + bearing
    steer = np.sum(weight * wrap_angle(phi_oa - pose[:, 2:3]), axis=1)
    if not brake:
        return steer, np.ones(m)
    # moving towards obstacle k: the motion direction sign(v)·(cos φ, sin φ) has a positive
    # component along the bearing to it
    approach = v[:, None] * np.cos(bearing - pose[:, 2:3]) > 0
    d_min = min(min_obstacle_distance, 0.5 * obstacle_distance)
    room = np.clip((d - d_min) / (obstacle_distance - d_min), 0.0, 1.0)
    factor = np.where(active & approach, room, 1.0)
    return steer, np.min(factor, axis=1)


def clearance(positions, obstacles, robot_radius: float, boxes=None) -> np.ndarray:
    """(m, K + B) distance from each robot's rim to each round obstacle's surface, then to each box, m.

    positions (m, 2); obstacles (K, 3) x, y, radius (the scene's, ``testbed.build.Setup.obstacles``);
    boxes (B, 5) x, y, length_x, length_y, yaw rad (``Setup.boxes``) or None.
    """
    positions = np.asarray(positions, dtype=float)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    to_ob = obstacles[None, :, :2] - positions[:, None, :2]
    discs = np.hypot(to_ob[..., 0], to_ob[..., 1]) - robot_radius - obstacles[None, :, 2]
    if boxes is None or not len(boxes):
        return discs
    return np.concatenate([discs, box_distance(positions[:, :2], boxes).distance - robot_radius], axis=1)


def saturate(v, omega, max_speed: float, max_turn_rate: float):
    """Scale (v, ω) of each robot by one factor so |v| ≤ v_max and |ω| ≤ ω_max (keeps ω/v)."""
    v = np.asarray(v, dtype=float)
    omega = np.asarray(omega, dtype=float)
    if v.shape == omega.shape and (not v.size or (_within(v, max_speed) and _within(omega, max_turn_rate))):
        return v.copy(), omega.copy()   # nothing to scale: the common case, no division to guard
    speed, turn = np.abs(v), np.abs(omega)
    with np.errstate(divide="ignore"):
        scale = np.minimum(max_speed / speed, max_turn_rate / turn)
    np.minimum(scale, 1.0, out=scale)
    return v * scale, omega * scale


def _within(values: np.ndarray, limit: float) -> bool:
    """max |values| ≤ limit, False when some value is NaN (as ``np.abs(values).max() <= limit``);
    on a short array from its list, cheaper than two numpy calls."""
    if values.size > _FEW_TESTS or values.ndim != 1:
        return bool(np.abs(values).max() <= limit)
    listed = values.tolist()
    if math.isnan(sum(listed)):   # a NaN (Python's max would skip it unless first), or inf − inf
        return bool(np.abs(values).max() <= limit)
    return max(map(abs, listed)) <= limit
