"""Recovery of a knocked crate (beyond the paper): re-plan the leader's path from where the crate is.

A push drives the crate (its centre is the virtual leader x0) along p0 with the robots in a
line behind it, in the path frame. A crate knocked sideways leaves the robots' lane: the
course error (``testbed.build.course_error``) can only slow the leader, while the robots go
on along the old lane past the crate. With ``payload.replan_error`` set, once the crate's
lateral offset from the leader's path passes it, the leader's path is re-planned: a Dubins
path (``testbed.planning.dubins``, turning radius ``path.corner_radius``) from the crate's
pose to the goal pose (the old path's end and its heading), and the leader is put at its
start, on the crate. The formation turns with the new path frame, so the robots' references
move round behind the crate; their tracking errors jump, and the waiting rule
(``coordinator.hold_error``) holds the leader while they get there, then they push it back
on course.

The crate's pose gives the new path's start heading: its yaw, taken modulo π (a box is
pushed on either of its two faces across the path) nearest the old path's heading there.
Near the goal the shortest Dubins path to the goal heading can be a loop; when it is longer
than the chord by more than half a turn, the goal heading is taken along the chord instead
(a straight push into the goal region). Re-plans are at least ``MIN_INTERVAL_S`` apart (a
crate still sliding from the knock is re-planned from again once it has settled), and none is
made once the crate is in its goal region.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.paths import ReferencePath

MIN_INTERVAL_S = 1.0


def yaw_of(quaternion) -> float:
    """Heading (rad) of a body with orientation quaternion (x, y, z, w)."""
    x, y, z, w = (float(q) for q in quaternion)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def turn_then_straight(start, goal_xy, radius_m: float) -> list[tuple[float, float]] | None:
    """The shortest forward path from pose ``start`` to the point ``goal_xy`` with turning radius
    ``radius_m`` and a free final heading: one arc towards the goal's side until the goal is
    straight ahead, then a straight line (Dubins' CS to a point). None when the goal is inside
    that turning circle (only a loop reaches it)."""
    x, y, th = (float(v) for v in start)
    gx, gy = (float(v) for v in goal_xy)
    side = 1.0 if -math.sin(th) * (gx - x) + math.cos(th) * (gy - y) >= 0 else -1.0   # left: +1
    cx, cy = x - side * radius_m * math.sin(th), y + side * radius_m * math.cos(th)
    distance = math.hypot(gx - cx, gy - cy)
    if distance > radius_m * (1.0 + 1e-9):
        phi = math.atan2(gy - cy, gx - cx)
        beta = math.acos(radius_m / distance)
        tangent = phi - side * beta                              # where the line to the goal leaves the circle
        at = math.atan2(y - cy, x - cx)
        sweep = (side * (tangent - at)) % (2.0 * math.pi)
        segments = [(sweep * radius_m, side / radius_m)] if sweep * radius_m > 1e-9 else []
        segments.append((math.sqrt(distance * distance - radius_m * radius_m), 0.0))
        end = ReferencePath(np.array([x, y]), th, segments).position(sum(s for s, _ in segments))
        if math.hypot(end[0] - gx, end[1] - gy) < 1e-6 * max(1.0, distance):
            return segments
    return None


class CrateRecovery:
    """Called by the loop at each step's start with (t, payload pose); ``replans`` counts.

    Args:
        coordinator: the paper's coordinator (has ``replan``).
        threshold_m: ``payload.replan_error``: the crate's lateral offset that triggers a re-plan.
        turn_radius_m: the Dubins curves' turning radius.
        goal_radius_m: no re-plan once the crate centre is this close to the goal.
        goal_xy: where the crate should end (default the path's end); the goal heading is the path's at its end.
    """

    def __init__(self, coordinator, threshold_m: float, turn_radius_m: float, goal_radius_m: float, goal_xy=None):
        self.coordinator = coordinator
        self.threshold_m = float(threshold_m)
        self.turn_radius_m = float(turn_radius_m)
        self.goal_radius_m = float(goal_radius_m)
        path = coordinator.path
        end = path.position(path.length) if goal_xy is None else np.asarray(goal_xy, dtype=float)
        self.goal = (float(end[0]), float(end[1]), float(path.heading(path.length)))
        self.original_length_m = float(path.length)
        self.replans = 0
        self._last_t = -math.inf

    def lateral_offset(self, payload_pose) -> float:
        """The crate centre's offset across the leader's path at the leader, m."""
        coordinator = self.coordinator
        leader = coordinator.leader()
        theta = float(coordinator.path.heading(coordinator.s0))
        dx, dy = payload_pose[0] - leader[0], payload_pose[1] - leader[1]
        return -math.sin(theta) * dx + math.cos(theta) * dy

    def __call__(self, t: float, payload_pose) -> bool:
        """Re-plan if the crate is off its course (see the module docstring); True if it did."""
        if payload_pose is None or t - self._last_t < MIN_INTERVAL_S:
            return False
        if abs(self.lateral_offset(payload_pose)) <= self.threshold_m:
            return False
        gx, gy, gth = self.goal
        x, y = float(payload_pose[0]), float(payload_pose[1])
        if math.hypot(gx - x, gy - y) <= self.goal_radius_m:
            return False
        coordinator = self.coordinator
        theta = float(coordinator.path.heading(coordinator.s0))
        yaw = yaw_of(payload_pose[3:7])
        heading = theta + math.remainder(yaw - theta, math.pi)     # the crate's face nearest the old heading
        start = (x, y, heading)
        segments = turn_then_straight(start, (gx, gy), self.turn_radius_m)
        if segments is None:
            return False
        coordinator.replan(ReferencePath(np.array([x, y]), heading, segments))
        self.replans += 1
        self._last_t = t
        return True

    def progress_s0(self) -> float:
        """The leader's progress in the original path's length: what is left of the current path
        subtracted from the original length (its s0 when no re-plan was made)."""
        coordinator = self.coordinator
        left = float(coordinator.path.length - coordinator.s0)
        return float(np.clip(self.original_length_m - left, 0.0, self.original_length_m))
