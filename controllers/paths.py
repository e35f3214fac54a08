"""Reference paths p0(s) for the virtual leader (§II: x0(t) = p0(s0(t))).

Every path here is parameterized by arc length s ∈ [0, length], so ‖∂p0/∂s‖ = 1 everywhere
— the paper's smoothness assumption ‖∂p0(s0)/∂s0‖ ≠ 0 holds by construction, and the
coordinator's ṡ0 = c0 / ‖∂p0/∂s0‖ · e^(−α0 ρa) moves the leader at c0 m/s when the robots
track well. Polylines are made tangent-continuous by replacing each corner with a circular
arc, so the heading is continuous too.

All methods are vectorized: ``s`` may be a scalar or an array; it is clamped to [0, length].
A Python or numpy float takes a scalar fast path (``bisect`` and ``math`` instead of numpy on
0-d arrays, which costs microseconds a call): the same formulas, so the same values up to
the last bit of the sine and cosine.
"""

from __future__ import annotations

import bisect
import math

import numpy as np


class PathError(ValueError):
    """A degenerate path: too few points, repeated points, zero radius, NaN."""


def _finite(name: str, *values) -> None:
    for v in values:
        if not np.all(np.isfinite(np.asarray(v, dtype=float))):
            raise PathError(f"{name} must be finite")


class ReferencePath:
    """A chain of straight and circular-arc segments parameterized by arc length.

    Each segment k starts at s_k with start point q_k and start heading θ_k and has signed
    curvature κ_k (0 for a line). Segments join with matching position and heading.
    """

    def __init__(self, start, heading_rad: float, segments):
        """segments: sequence of (length_m, curvature_1_per_m)."""
        _finite("path start", start, heading_rad)
        lengths = np.array([seg[0] for seg in segments], dtype=float)
        curvature = np.array([seg[1] for seg in segments], dtype=float)
        _finite("path segments", lengths, curvature)
        if len(lengths) == 0 or np.any(lengths <= 0):
            raise PathError("every path segment must have a length > 0")
        self._length = lengths
        self._kappa = curvature
        self._s = np.concatenate([[0.0], np.cumsum(lengths)])
        n = len(lengths)
        self._q = np.zeros((n, 2))
        self._theta = np.zeros(n)
        q = np.asarray(start, dtype=float).reshape(2)
        theta = float(heading_rad)
        for k in range(n):
            self._q[k], self._theta[k] = q, theta
            q, theta = self._advance(q, theta, lengths[k], curvature[k])
        self.length = float(self._s[-1])
        self._s_list = self._s[:-1].tolist()   # segment starts, for the scalar fast path
        self._segments = list(zip(self._q[:, 0].tolist(), self._q[:, 1].tolist(),
                                  self._theta.tolist(), self._kappa.tolist()))

    @staticmethod
    def _advance(q, theta, s, kappa):
        """Point and heading after arc length s on a segment of curvature kappa (vectorized in s)."""
        half = 0.5 * kappa * s
        chord = s * np.sinc(half / np.pi)
        mid = theta + half
        x = q[..., 0] + chord * np.cos(mid)
        y = q[..., 1] + chord * np.sin(mid)
        return np.stack([x, y], axis=-1), theta + kappa * s

    def _locate(self, s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        k = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._length) - 1)
        return s, k, s - self._s[k]

    def _locate_scalar(self, s: float):
        """(segment, arc length into it) for one s, as ``_locate`` does for arrays."""
        s = min(max(float(s), 0.0), self.length)
        k = max(bisect.bisect_right(self._s_list, s) - 1, 0)
        return self._segments[k], s - self._s_list[k]

    def position(self, s) -> np.ndarray:
        """p0(s), shape s.shape + (2,)."""
        if isinstance(s, (float, int)):
            return self.frame_at(s)[0]
        s, k, local = self._locate(s)
        point, _ = self._advance(self._q[k], self._theta[k], local, self._kappa[k])
        return point

    def frame_at(self, s: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(p0(s), ∂p0/∂s, heading, curvature) at one s, from one segment lookup."""
        (qx, qy, theta, kappa), local = self._locate_scalar(s)
        half = 0.5 * kappa * local
        y = math.pi * (half / math.pi)   # np.sinc's own steps, so the scalar path rounds alike
        chord = local * (math.sin(y) / y if y else 1.0)
        mid = theta + half
        heading = theta + kappa * local
        return (np.array([qx + chord * math.cos(mid), qy + chord * math.sin(mid)]),
                np.array([math.cos(heading), math.sin(heading)]), heading, kappa)

    def frames(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``frame_at`` for an array of s (N,): p0 (N, 2), ∂p0/∂s (N, 2), heading (N,), curvature (N,),
        from one segment lookup (the batched coordinator's leader frames)."""
        s, k, local = self._locate(s)
        kappa = self._kappa[k]
        point, heading = self._advance(self._q[k], self._theta[k], local, kappa)
        return point, np.stack([np.cos(heading), np.sin(heading)], axis=-1), heading, kappa

    def heading(self, s) -> np.ndarray:
        """Tangent direction atan2(∂p0y/∂s, ∂p0x/∂s), rad (continuous, not wrapped)."""
        if isinstance(s, (float, int)):
            (_, _, theta, kappa), local = self._locate_scalar(s)
            return np.float64(theta + kappa * local)
        s, k, local = self._locate(s)
        return self._theta[k] + self._kappa[k] * local

    def derivative(self, s) -> np.ndarray:
        """∂p0/∂s, shape s.shape + (2,); unit length by the arc-length parameterization."""
        theta = self.heading(s)
        if isinstance(s, (float, int)):
            return np.array([math.cos(theta), math.sin(theta)])
        return np.stack([np.cos(theta), np.sin(theta)], axis=-1)

    def curvature(self, s) -> np.ndarray:
        """Signed curvature dθ/ds, 1/m (left turns positive)."""
        if isinstance(s, (float, int)):
            return np.float64(self._locate_scalar(s)[0][3])
        _, k, _ = self._locate(s)
        return self._kappa[k]

    def sample(self, spacing_m: float = 0.05) -> np.ndarray:
        """(N, 2) points along the whole path, including both ends (for drawing)."""
        n = max(2, int(np.ceil(self.length / spacing_m)) + 1)
        return self.position(np.linspace(0.0, self.length, n))


def straight(start, end) -> ReferencePath:
    """The segment from ``start`` to ``end``."""
    start = np.asarray(start, dtype=float).reshape(2)
    end = np.asarray(end, dtype=float).reshape(2)
    _finite("line end points", start, end)
    delta = end - start
    length = float(np.hypot(*delta))
    if length <= 0:
        raise PathError("line start and end are the same point")
    return ReferencePath(start, np.arctan2(delta[1], delta[0]), [(length, 0.0)])


def arc(center, radius: float, start_angle_rad: float, sweep_rad: float) -> ReferencePath:
    """Circular arc about ``center``; positive sweep turns left (counter-clockwise)."""
    _finite("arc", center, radius, start_angle_rad, sweep_rad)
    if not radius > 0:
        raise PathError(f"arc radius must be > 0, got {radius}")
    if sweep_rad == 0:
        raise PathError("arc sweep must not be 0")
    center = np.asarray(center, dtype=float).reshape(2)
    start = center + radius * np.array([np.cos(start_angle_rad), np.sin(start_angle_rad)])
    direction = np.sign(sweep_rad)
    heading = start_angle_rad + direction * 0.5 * np.pi
    return ReferencePath(start, heading, [(abs(sweep_rad) * radius, direction / radius)])


def circle(center, radius: float, start_angle_rad: float = -0.5 * np.pi, *, clockwise: bool = False) -> ReferencePath:
    """One full turn about ``center`` (default start: the bottom point, heading +x)."""
    return arc(center, radius, start_angle_rad, -2.0 * np.pi if clockwise else 2.0 * np.pi)


def polyline(points, corner_radius: float) -> ReferencePath:
    """Straight legs through the waypoints, each interior corner rounded by a circular arc.

    The arc of radius r at a corner of turning angle β is tangent to both legs, so it cuts
    r·tan(β/2) off each of them. A leg too short for the cuts at its two ends is an error
    (the corner radius is too large for those waypoints); collinear corners need no arc.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise PathError("polyline points must be a list of [x, y] pairs")
    _finite("polyline points", pts)
    if len(pts) < 2:
        raise PathError("a polyline needs at least 2 points")
    legs = np.diff(pts, axis=0)
    leg_len = np.hypot(legs[:, 0], legs[:, 1])
    if np.any(leg_len <= 1e-9):
        k = int(np.argmax(leg_len <= 1e-9))
        raise PathError(f"polyline points {k} and {k + 1} are the same point")
    _finite("corner_radius", corner_radius)
    if len(pts) > 2 and not corner_radius > 0:
        raise PathError(f"corner_radius must be > 0, got {corner_radius}")
    heading = np.arctan2(legs[:, 1], legs[:, 0])
    turn = np.angle(np.exp(1j * np.diff(heading)))  # signed turning angle at each interior corner
    if np.any(np.abs(turn) > np.pi - 1e-6):
        k = int(np.argmax(np.abs(turn) > np.pi - 1e-6)) + 1
        raise PathError(f"polyline turns back on itself at point {k}")
    cut = corner_radius * np.tan(0.5 * np.abs(turn)) if len(turn) else np.zeros(0)
    cut_start = np.concatenate([[0.0], cut])
    cut_end = np.concatenate([cut, [0.0]])
    straight_len = leg_len - cut_start - cut_end
    if np.any(straight_len < -1e-9):
        k = int(np.argmax(straight_len < -1e-9))
        raise PathError(
            f"corner_radius {corner_radius:g} m is too large for the leg from point {k} to {k + 1} "
            f"({leg_len[k]:g} m long)"
        )
    segments = []
    for k in range(len(legs)):
        if straight_len[k] > 1e-9:
            segments.append((straight_len[k], 0.0))
        if k < len(turn) and abs(turn[k]) > 1e-9:
            segments.append((corner_radius * abs(turn[k]), np.sign(turn[k]) / corner_radius))
    return ReferencePath(pts[0], heading[0], segments)
