"""Observations, actions and rewards of the learning environments, on arrays with a leading batch axis.

One set of functions for the single-run environments (a batch of one) and the batched vector
environment, so the two see the same numbers for the same state.

Observation of robot i, one row of D numbers, every vector turned into robot i's body frame
(x ahead, y to the left; rotation by −φ_i), so a policy sees the same row wherever the
formation is on the floor:

    0:2    x_id − x_i: its reference point, m
    2:4    cos, sin of φ_i − θ0: its heading against the leader's path heading
    4:6    ẋ_i − ẋ_id: its velocity relative to its reference's, m/s
    6:8    v_i / v_max, ω_i / ω_max: its own speed and turn rate, normalized
    8:10   x0 − x_i: the virtual leader, m
    10:12  ẋ0: the leader's velocity, m/s
    then for each of its k nearest neighbours (nearest first): Δx, Δy (m), Δẋ, Δẏ (m/s)
    then for each of the k_obs nearest obstacles: Δx, Δy to its centre (m), rim-to-surface
        clearance (m)
    then, when the run has a payload (pybullet carry or push): Δx, Δy, Δz to its centre (m),
        cos, sin of its yaw − φ_i

k = min(neighbours, m − 1) and k_obs = min(obstacles, K), fixed for a scenario, so D is too:
D = 12 + 4 k + 3 k_obs (+ 5 with a payload).

The true state is observed (sensor noise acts on what the controllers measure, drawn from
the run's one generator; drawing again for the observation would change the run).

Action: per robot (a_v, a_ω) ∈ [−1, 1]², scaled by the robot's limits: v = a_v v_max,
ω = a_ω ω_max. With a residual base controller the scaled action is added to the controller's
command and the sum saturated to the limits (``controllers.tracking.saturate``, one factor per
robot); a zero action leaves the controller's command exactly as it is.

Reward: a sum of terms the metrics measure (``testbed.metrics``), each with a weight
(``DEFAULT_REWARD``; pass ``reward={"name": weight}`` to change some). Per-step terms are
integrated over the control period (× dt, so the sum does not depend on the control rate);
event terms count once:

    tracking_error   mean_i ρ_i, m                                 (× dt)
    shape_error      max over the formation's pairs | ‖x_i − x_j‖ − d_ij |, m   (× dt)
    progress         leader progress Δs0 over the step / path length  (once per step; Σ = leader_progress)
    payload_error    payload centre's distance to the goal, m (0 without a payload)   (× dt)
    clearance        how far the closest robot rim is inside an obstacle's surface, m   (× dt)
    separation       how far the closest pair of robots is closer than two radii, m    (× dt)
    safety           the safety filter's correction ‖u − u_nominal‖ (``SafetyResult.correction``; 0 without one)   (× dt)
    success          1 on the step the run completes, with the payload (if any) in its goal region
    dropped          1 on the step the payload is dropped
    diverged         1 on the step the run diverges (a non-finite number; the episode ends there)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.tracking import saturate

DEFAULT_REWARD = {
    "tracking_error": -1.0,
    "shape_error": -1.0,
    "progress": 10.0,
    "payload_error": 0.0,
    "clearance": -10.0,
    "separation": -10.0,
    "safety": -1.0,
    "success": 10.0,
    "dropped": -10.0,
    "diverged": -10.0,
}
PER_STEP_TERMS = ("tracking_error", "shape_error", "payload_error", "clearance", "separation", "safety")


def reward_weights(overrides: dict | None) -> dict:
    """DEFAULT_REWARD with ``overrides`` applied; an unknown term is a ValueError naming the known ones."""
    weights = dict(DEFAULT_REWARD)
    for name, value in (overrides or {}).items():
        if name not in weights:
            raise ValueError(f"reward: unknown term {name!r}; terms: {', '.join(DEFAULT_REWARD)}")
        weights[name] = float(value)
    return weights


@dataclass(frozen=True)
class Layout:
    """What one robot's observation row holds (see the module docstring) and its length."""

    num_robots: int
    neighbours: int
    obstacles: int
    payload: bool

    @property
    def size(self) -> int:
        return 12 + 4 * self.neighbours + 3 * self.obstacles + (5 if self.payload else 0)


def layout(num_robots: int, num_obstacles: int, has_payload: bool, *, neighbours: int = 3,
           obstacles: int = 2) -> Layout:
    return Layout(num_robots, min(int(neighbours), num_robots - 1), min(int(obstacles), num_obstacles), has_payload)


def _body(vx, vy, c, s):
    """World vectors (vx, vy) in the body frame of heading (cos, sin) = (c, s)."""
    return c * vx + s * vy, -s * vx + c * vy


def observe(spec: Layout, *, pose, velocity, v, omega, ref_position, ref_velocity, leader, leader_velocity,
            path_heading, obstacles, robot_radius, max_speed, max_turn_rate, payload_pose=None) -> np.ndarray:
    """(B, m, D) observations (module docstring) from (B, m, ...) state arrays.

    pose (B, m, 3); velocity (B, m, 2) world frame; v, omega (B, m) the robots' current
    speed and turn rate; ref_position, ref_velocity (B, m, 2); leader, leader_velocity (B, 2);
    path_heading (B,); obstacles (K, 3) x, y, radius; payload_pose (B, 7) or None.
    """
    px, py, phi = pose[..., 0], pose[..., 1], pose[..., 2]
    c, s = np.cos(phi), np.sin(phi)
    cols = []
    cols += _body(ref_position[..., 0] - px, ref_position[..., 1] - py, c, s)
    rel = phi - path_heading[:, None]
    cols += [np.cos(rel), np.sin(rel)]
    cols += _body(velocity[..., 0] - ref_velocity[..., 0], velocity[..., 1] - ref_velocity[..., 1], c, s)
    cols += [v / max_speed, omega / max_turn_rate]
    cols += _body(leader[:, None, 0] - px, leader[:, None, 1] - py, c, s)
    cols += _body(np.broadcast_to(leader_velocity[:, None, 0], px.shape), np.broadcast_to(leader_velocity[:, None, 1], px.shape), c, s)
    m = spec.num_robots
    if spec.neighbours:
        dx = px[:, None, :] - px[:, :, None]                     # (B, i, j): robot j seen from robot i
        dy = py[:, None, :] - py[:, :, None]
        dist = dx * dx + dy * dy
        dist[:, np.arange(m), np.arange(m)] = np.inf
        order = np.argsort(dist, axis=2, kind="stable")[:, :, :spec.neighbours]   # (B, m, k)
        take = lambda a: np.take_along_axis(a, order, axis=2)    # noqa: E731
        ndx, ndy = take(dx), take(dy)
        dvx = velocity[:, None, :, 0] - velocity[:, :, None, 0]
        dvy = velocity[:, None, :, 1] - velocity[:, :, None, 1]
        nvx, nvy = take(dvx), take(dvy)
        cc, ss = c[..., None], s[..., None]
        bx, by = _body(ndx, ndy, cc, ss)
        bvx, bvy = _body(nvx, nvy, cc, ss)
        for n in range(spec.neighbours):
            cols += [bx[..., n], by[..., n], bvx[..., n], bvy[..., n]]
    if spec.obstacles:
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        ox = obstacles[:, 0] - px[..., None]                    # (B, m, K)
        oy = obstacles[:, 1] - py[..., None]
        gap = np.sqrt(ox * ox + oy * oy) - robot_radius - obstacles[:, 2]
        order = np.argsort(gap, axis=2, kind="stable")[..., :spec.obstacles]
        take = lambda a: np.take_along_axis(a, order, axis=2)    # noqa: E731
        bx, by = _body(take(ox), take(oy), c[..., None], s[..., None])
        g = take(gap)
        for n in range(spec.obstacles):
            cols += [bx[..., n], by[..., n], g[..., n]]
    if spec.payload:
        q = payload_pose[:, 3:]
        yaw = np.arctan2(2.0 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2))
        cols += _body(payload_pose[:, None, 0] - px, payload_pose[:, None, 1] - py, c, s)
        cols.append(np.broadcast_to(payload_pose[:, None, 2], px.shape))
        cols += [np.cos(yaw[:, None] - phi), np.sin(yaw[:, None] - phi)]
    return np.stack(np.broadcast_arrays(*cols), axis=-1).astype(np.float32)


def command_from_action(action, base_v, base_omega, max_speed: float, max_turn_rate: float, residual: bool):
    """(v, ω) (…, m) from actions (…, m, 2) in [−1, 1] (clipped), directly or on top of a base command."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    v, omega = a[..., 0] * max_speed, a[..., 1] * max_turn_rate
    if not residual:
        return v, omega
    v_sum, omega_sum = saturate(base_v + v, base_omega + omega, max_speed, max_turn_rate)
    # a zero action leaves the controller's command as it is, to the bit (−0.0 + 0.0 would be +0.0)
    return np.where(a[..., 0] == 0.0, base_v, v_sum), np.where(a[..., 1] == 0.0, base_omega, omega_sum)


def reward_terms(*, rho, shape_error, progress, payload_error, clearance, separation, safety, success, dropped,
                 dt: float) -> dict:
    """The reward's terms (B,) each, per-step ones already × dt (module docstring)."""
    terms = {
        "tracking_error": rho.mean(axis=-1),
        "shape_error": shape_error,
        "payload_error": payload_error,
        "clearance": np.maximum(-clearance, 0.0),
        "separation": separation,
        "safety": safety,
    }
    terms = {k: np.asarray(val, dtype=float) * dt for k, val in terms.items()}
    terms["progress"] = np.asarray(progress, dtype=float)
    terms["success"] = np.asarray(success, dtype=float)
    terms["dropped"] = np.asarray(dropped, dtype=float)
    terms["diverged"] = np.zeros_like(terms["dropped"])   # a diverged step ends the episode before any other term
    return terms


def total_reward(terms: dict, weights: dict) -> np.ndarray:
    """(B,) Σ weight × term over the terms with a weight; zeros when every weight is 0."""
    zeros = np.zeros(np.shape(terms["diverged"]))
    return sum((weights[name] * value for name, value in terms.items() if weights[name] != 0.0), zeros)
