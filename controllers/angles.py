"""Angle helpers shared by the coordinator and the tracker."""

from __future__ import annotations

import numpy as np


def wrap_angle(angle_rad):
    """Wrap angles to (−π, π].

    ``np.arctan2(sin, cos)`` returns [−π, π]; the one value it maps to −π is moved to +π so the
    interval is half-open as the paper's headings need (a robot facing exactly away from its
    target turns the same way every time).
    """
    wrapped = np.arctan2(np.sin(angle_rad), np.cos(angle_rad))
    return np.where(wrapped <= -np.pi, wrapped + 2.0 * np.pi, wrapped)
