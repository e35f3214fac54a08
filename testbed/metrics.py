"""End-of-run report: the metrics.json of a run, computed from its log.

Definitions (also in the README):
* settled — from the first control step at which the robots' own shape error is at most
  ``completion.tolerance``; ``shape_error_max_settled`` is the largest shape error from then on
  (null if the formation never settled).
* shape error — max over the formation's pairs of | ‖x_i − x_j‖ − d_ij |, actual robot positions.
* completed — after a control step, the leader is at the path end, every ρ_i and the shape
  error are within the tolerance, and the payload (if any) is at rest.
* success — completed, the payload (if any) not dropped and its centre within
  ``payload.goal_radius`` of its goal: what a campaign counts.
* end_reason — completed | payload_dropped | duration | interrupted | diverged | error;
  ``end_detail`` names the first non-finite quantity of a diverged run (``rho``,
  ``command.v``, …) or says what stopped a run with ``error`` (a failed log write; a plug-in that
  raised or returned a malformed value: ``tracker: RuntimeError: …``, the section first).
* payload.moved — the payload's centre got farther than ``completion.tolerance`` from where it
  started (false for a crate the robots cannot move); ``payload.distance_moved`` is that
  largest distance, m. Pushing: ``payload.contact_fraction`` is the fraction of the steps
  since the first contact in which every robot touched the crate (near 1 with ``moved: false``:
  the push cannot work, not the controller).
* payload.dropped — a carried payload fell off or tilted past the world's limit.
* payload.max_contact_loss_s — pushing: the longest time any one robot was out of contact
  with the crate (after its first contact).
* estimation_error_mean, estimation_error_max — ‖estimated − true position‖ of the robots over
  the run, m (0 when the controllers see the truth).
"""

from __future__ import annotations

import numpy as np

from testbed.build import Setup
from testbed.loop import Outcome


def quaternion_tilt_rad(quaternion_xyzw: np.ndarray) -> np.ndarray:
    """Angle between the body z axis and the world z axis, rad."""
    q = np.asarray(quaternion_xyzw, dtype=float)
    x, y = q[..., 0], q[..., 1]
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)    # the zz entry of the rotation matrix
    return np.arccos(np.clip(cos_tilt, -1.0, 1.0))


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D boolean array."""
    if not mask.any():
        return 0
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return int(np.max(edges[1::2] - edges[::2]))


def _num(value):
    return None if value is None or not np.isfinite(value) else float(value)


def finite_json(value):
    """``value`` with every NaN or ±inf float replaced by None, so it is valid JSON (a diverged run's report)."""
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def compute_metrics(log: dict, setup: Setup, outcome: Outcome, *, wall_time: float, payload_dropped: bool | None,
                    formation_value_final: float, s0_final: float) -> dict:
    scenario = setup.scenario
    dt = 1.0 / scenario.rates.control_hz
    tolerance = scenario.completion.tolerance
    rows = len(log.get("t", ()))
    shape = log.get("shape_error", np.zeros(0))
    rho = log.get("rho", np.zeros((0, 0)))
    settled = np.flatnonzero(shape <= tolerance)
    metrics = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "backend": scenario.backend,
        "controllers": dict(setup.types),
        "num_robots": scenario.robots.count,
        "end_reason": outcome.reason,
        "end_detail": outcome.detail,
        "success": False,
        "steps": rows,
        "sim_time": outcome.sim_time,
        "wall_time": wall_time,
        "real_time_factor": outcome.sim_time / wall_time if wall_time > 0 else None,
        "completed": outcome.completed,
        "interrupted": outcome.interrupted,
        "formation_error_final": float(formation_value_final),
        "shape_error_final": _num(shape[-1]) if rows else None,
        "shape_error_max_settled": _num(shape[settled[0]:].max()) if len(settled) else None,
        "settled_time": float(settled[0] * dt) if len(settled) else None,
        "tracking_error_max": _num(rho.max()) if rho.size else None,
        "tracking_error_mean": _num(rho.mean()) if rho.size else None,
        "leader_progress": float(s0_final / setup.path.length),
        "min_obstacle_clearance": _num(log["clearance"].min()) if "clearance" in log and rows else None,
        "min_robot_separation": _num(log["separation"].min()) if rows and scenario.robots.count > 1 else None,
        "payload": _payload_metrics(log, setup, payload_dropped, dt),
        # the safety filter (None without one): share of steps it changed a command, steps it braked
        "safety_active_fraction": float(log["safety_active"].mean()) if "safety_active" in log and rows else None,
        "safety_infeasible_steps": int(log["safety_infeasible"].sum()) if "safety_infeasible" in log else None,
    }
    metrics.update(_estimation_metrics(log))
    payload = metrics["payload"]
    metrics["success"] = bool(outcome.completed and not payload["dropped"] and payload["in_goal"] is not False)
    return finite_json(metrics)


def _estimation_metrics(log: dict) -> dict:
    """estimation_error_mean / _max: ‖estimated − true position‖ over robots and steps, m
    (0 when the controllers see the truth)."""
    pose, estimate = log.get("pose"), log.get("estimate")
    if pose is None or not len(pose):
        return {"estimation_error_mean": None, "estimation_error_max": None}
    if estimate is None:
        return {"estimation_error_mean": 0.0, "estimation_error_max": 0.0}
    error = np.hypot(estimate[..., 0] - pose[..., 0], estimate[..., 1] - pose[..., 1])
    return {"estimation_error_mean": float(error.mean()), "estimation_error_max": float(error.max())}


def _payload_metrics(log: dict, setup: Setup, dropped: bool | None, dt: float) -> dict:
    payload = setup.scenario.payload
    out = {"mode": payload.mode, "dropped": None, "final_position_error": None, "in_goal": None,
           "max_tilt_deg": None, "max_contact_loss_s": None, "moved": None, "distance_moved": None,
           "contact_fraction": None}
    pose = log.get("payload_pose")
    if payload.mode == "none" or pose is None or not len(pose):
        return out
    error = float(np.hypot(*(pose[-1, :2] - setup.goal)))
    distance_moved = float(np.hypot(*(pose[:, :2] - pose[0, :2]).T).max())
    out.update(
        dropped=bool(dropped) if dropped is not None else None,
        final_position_error=error,
        in_goal=bool(error <= payload.goal_radius),
        max_tilt_deg=float(np.degrees(quaternion_tilt_rad(pose[:, 3:]).max())),
        moved=bool(distance_moved > setup.scenario.completion.tolerance),
        distance_moved=distance_moved,
    )
    contact = log.get("payload_contact")
    if contact is not None and len(contact):
        losses = []
        for i in range(contact.shape[1]):
            touched = np.flatnonzero(contact[:, i])
            losses.append(longest_run(~contact[touched[0]:, i]) if len(touched) else len(contact))
        out["max_contact_loss_s"] = float(max(losses) * dt)
        everyone = contact.all(axis=1)
        touched = np.flatnonzero(contact.any(axis=1))
        out["contact_fraction"] = float(everyone[touched[0]:].mean()) if len(touched) else 0.0
    return out
