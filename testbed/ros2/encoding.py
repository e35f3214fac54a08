"""Planar poses and velocities in nav_msgs/Odometry, exact both ways (no ROS import here: plain floats).

The robot node reads a simulated robot's odometry the way it reads a real one's:

    θ = atan2(2 (w z + x y), 1 − 2 (y² + z²))          the yaw of any quaternion
    twist in the frame ``child_frame_id`` names (nav_msgs/Odometry's definition): the robot's
    own frame (u forward, v left) for a real robot, turned into the world frame with θ;
    the world frame when ``child_frame_id`` is the world frame (what the testbed's world sends)

A lockstep run must equal the in-process run bit for bit, and PyBullet amplifies a rounding error
in one command to ~1e-4 m over a run (measured on carry_triangle). So the world sends its
velocity in the world frame (no rotation to round) and the heading as the unit quaternion, out of
the floats next to (sin θ/2, cos θ/2), that decodes to θ exactly: for ~99 % of headings with
x = y = 0 and (z, w) within a few ulps; for the rest with a pitch component y ≤ ~1e-8 (the
quaternion is planar to 2e-8 rad, its norm 1 to 1e-16). A heading outside [−π, π] (a noisy
measurement is not wrapped) has no exact quaternion; the nearest is sent and the miss counted.
"""

from __future__ import annotations

import math
from itertools import product

_ULPS = (0, 1, -1, 2, -2, 3, -3, 4, -4)
_PITCH = (0.0, *(2.0 ** -28 * j for j in range(1, 256)))   # y values tried, smallest first


def _step(x: float, k: int) -> float:
    toward = math.inf if k > 0 else -math.inf
    for _ in range(abs(k)):
        x = math.nextafter(x, toward)
    return x


def _same(a: float, b: float) -> bool:
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)   # -0.0 is not 0.0


def yaw(x: float, y: float, z: float, w: float) -> float:
    """The heading (rad) of a quaternion: its rotation about the world z axis."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def heading_quaternion(theta: float) -> tuple[tuple[float, float, float, float], bool]:
    """((x, y, z, w), exact): a unit quaternion of heading θ (rad); exact: ``yaw(x, y, z, w) == θ``."""
    theta = float(theta)
    z0, w0 = math.sin(0.5 * theta), math.cos(0.5 * theta)
    if -math.pi <= theta <= math.pi:
        for y in _PITCH:
            for dz, dw in product(_ULPS, _ULPS):
                z, w = _step(z0, dz), _step(w0, dw)
                if _same(yaw(0.0, y, z, w), theta):
                    return (0.0, y, z, w), True
    return (0.0, 0.0, z0, w0), False


def to_world(theta: float, u: float, v: float) -> tuple[float, float]:
    """A body-frame velocity (u forward, v left; m/s) in the world frame, for a robot heading θ (rad)."""
    c, s = math.cos(theta), math.sin(theta)
    return c * u - s * v, s * u + c * v
