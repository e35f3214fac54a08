"""Dubins curves as (length, curvature) segments, the form ``controllers.paths.ReferencePath`` takes.

OMPL's ``DubinsStateSpace`` connects two planar poses by the shortest forward path of bounded
curvature (Dubins 1957: one of the six words LSL, RSR, LSR, RSL, RLR, LRL), but its Python
bindings give only the length. The words are solved here in closed form (the normalized
formulas of LaValle, *Planning Algorithms* §15.3.1, with α, β the start and goal headings
relative to the chord and d the chord length in turning radii); every candidate is kept only
if its segments, integrated, end at the goal pose, so a slip in a formula cannot produce a
wrong curve, only a missing candidate (the tests compare the shortest length with OMPL's).
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi
STRAIGHT_EPS = 1e-12   # p² (turning radii²) at or below which LSL and RSR may have no straight (p ≤ 1e-6 r)


def _mod(angle: float) -> float:
    return angle % TWO_PI


def _words(alpha: float, beta: float, d: float):
    """(word, t, p, q) candidates; t, p, q are normalized segment lengths (radians or chord/r)."""
    sa, sb, ca, cb = math.sin(alpha), math.sin(beta), math.cos(alpha), math.cos(beta)
    cab = math.cos(alpha - beta)
    out = []
    # LSL and RSR: p² is the squared norm of atan2's arguments, so when the goal is one arc away (no
    # straight between the turns) p² rounds to ±1e-16 and the straight's direction is noise. The two
    # turns are then one, of β − α (LSL) or α − β (RSR), added as a candidate of its own: without it the
    # arc was dropped (p² < 0) or given an extra full circle, and a word five times as long won
    p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
    if p2 >= 0:
        th = math.atan2(cb - ca, d + sa - sb)
        out.append(("LSL", _mod(-alpha + th), math.sqrt(p2), _mod(beta - th)))
    if p2 <= STRAIGHT_EPS:
        out.append(("LSL", _mod(beta - alpha), 0.0, 0.0))
    p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
    if p2 >= 0:
        th = math.atan2(ca - cb, d - sa + sb)
        out.append(("RSR", _mod(alpha - th), math.sqrt(p2), _mod(-beta + th)))
    if p2 <= STRAIGHT_EPS:
        out.append(("RSR", _mod(alpha - beta), 0.0, 0.0))
    p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        th = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out.append(("LSR", _mod(-alpha + th), p, _mod(-_mod(beta) + th)))
    p2 = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
    if p2 >= 0:
        p = math.sqrt(p2)
        th = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out.append(("RSL", _mod(alpha - th), p, _mod(beta - th)))
    tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
    if abs(tmp) <= 1.0:
        p = _mod(TWO_PI - math.acos(tmp))
        t = _mod(alpha - math.atan2(ca - cb, d - sa + sb) + 0.5 * p)
        out.append(("RLR", t, p, _mod(alpha - beta - t + p)))
    tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
    if abs(tmp) <= 1.0:
        p = _mod(TWO_PI - math.acos(tmp))
        t = _mod(-alpha - math.atan2(ca - cb, d + sa - sb) + 0.5 * p)
        out.append(("LRL", t, p, _mod(_mod(beta) - alpha - t + p)))
    return out


def _integrate(pose, segments):
    """End pose after (length, curvature) segments from pose (x, y, heading)."""
    x, y, th = pose
    for length, kappa in segments:
        half = 0.5 * kappa * length
        chord = length * (math.sin(half) / half if half else 1.0)
        x += chord * math.cos(th + half)
        y += chord * math.sin(th + half)
        th += kappa * length
    return x, y, th


def dubins_segments(start, goal, radius_m: float, tol: float = 1e-6) -> list[tuple[float, float]]:
    """The shortest forward path of turning radius ``radius_m`` from pose ``start`` to ``goal``
    (x m, y m, heading rad), as (length m, signed curvature 1/m) segments with zero lengths dropped."""
    x0, y0, th0 = (float(v) for v in start)
    x1, y1, th1 = (float(v) for v in goal)
    dx, dy = x1 - x0, y1 - y0
    phi = math.atan2(dy, dx) if (dx or dy) else 0.0
    d = math.hypot(dx, dy) / radius_m
    alpha, beta = _mod(th0 - phi), _mod(th1 - phi)
    best = None
    for word, t, p, q in _words(alpha, beta, d):
        segs = []
        for letter, n in zip(word, (t, p, q)):
            kappa = {"L": 1.0 / radius_m, "R": -1.0 / radius_m, "S": 0.0}[letter]
            if n * radius_m > 1e-12:
                segs.append((n * radius_m, kappa))
        ex, ey, eth = _integrate((x0, y0, th0), segs)
        if math.hypot(ex - x1, ey - y1) > tol or abs(math.remainder(eth - th1, TWO_PI)) > tol:
            continue
        total = sum(s for s, _ in segs)
        if best is None or total < best[0]:
            best = (total, segs)
    if best is None:   # pragma: no cover - a Dubins path always exists between two poses
        raise ValueError(f"no Dubins path from {start} to {goal}")
    return best[1]


def segments_length(segments) -> float:
    return float(np.sum([s for s, _ in segments]))
