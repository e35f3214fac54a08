"""Angle helpers shared by the coordinator and the tracker."""

from __future__ import annotations

import numpy as np


def wrap_angle(angle_rad):
    """Wrap angles to (−π, π] (a new array, also for a scalar: a 0-d one).

    Angles already in (−π, π] are returned as they are — most are, and the round trip through
    sin and cos below would only add rounding to them. The others go through
    ``np.arctan2(sin, cos)``, which returns [−π, π]; the one value it maps to −π is moved to +π
    so the interval is half-open as the paper's headings need (a robot facing exactly away from
    its target turns the same way every time).
    """
    wrapped = np.array(angle_rad, dtype=float)
    outside = (wrapped > np.pi) | (wrapped <= -np.pi)
    if outside.any():
        turned = wrapped[outside]
        turned = np.arctan2(np.sin(turned), np.cos(turned))
        wrapped[outside] = np.where(turned <= -np.pi, turned + 2.0 * np.pi, turned)
    return wrapped
