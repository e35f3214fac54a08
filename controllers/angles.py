"""Angle helpers shared by the coordinator and the tracker."""

from __future__ import annotations

import numpy as np

_TWO_PI = 2.0 * np.pi                 # 2π rounded to a double (exactly twice np.pi)
_TWO_PI_LO = 2.4492935982947064e-16   # the rest of 2π: 2π − _TWO_PI
_SHORT = 64   # up to this many angles, Python's min and max of a list cost less than numpy's reductions


def wrap_angle(angle_rad):
    """Wrap angles to (−π, π] (a new array, also for a scalar: a 0-d one).

    Angles already in (−π, π] come back as they are. One turn off (what sums and differences
    of wrapped angles give) an angle is shifted by k·2π in two parts (Cody–Waite): a − k·2π_hi
    is exact (Sterbenz; k = ±1, ±2 keep k·2π_hi exact) and the rest of 2π is taken off with one
    rounding, so the result is a − k·2π correctly rounded — as close as ``arctan2(sin a,
    cos a)``, at a fraction of the cost; k is corrected once where a tie or that rounding put
    the result an ulp past ±π. Angles further out go through that arctan2. The one value that
    lands on −π is moved to +π so the interval is half-open as the paper's headings need (a
    robot facing exactly away from its target turns the same way every time).
    """
    wrapped = np.array(angle_rad, dtype=float)
    if wrapped.size > _SHORT or wrapped.ndim != 1:
        if wrapped.size and np.pi > wrapped.max() and wrapped.min() > -np.pi:   # the common case, cheaply
            return wrapped
    elif wrapped.size:
        # min and max of a list skip a NaN unless it comes first (then they return it and the
        # test fails): either way the angles kept are the ones the exact test below would keep
        values = wrapped.tolist()
        if np.pi > max(values) and min(values) > -np.pi:
            return wrapped
    outside = (wrapped > np.pi) | (wrapped <= -np.pi)
    if not outside.any():
        return wrapped
    angle = wrapped.copy()
    turns = np.round(angle / _TWO_PI)     # 0 for angles in range, so a − 0 − 0 = a exactly
    many = np.abs(turns) > 1.0            # and ±inf, nan
    with np.errstate(invalid="ignore"):   # inf − inf: redone below
        for _ in range(2):
            np.subtract(angle, turns * _TWO_PI, out=wrapped)
            wrapped -= turns * _TWO_PI_LO
            turns += wrapped > np.pi
            turns -= wrapped <= -np.pi
    if many.any():
        far = angle[many]
        wrapped[many] = np.arctan2(np.sin(far), np.cos(far))
    wrapped[wrapped <= -np.pi] += _TWO_PI
    np.minimum(wrapped, np.pi, out=wrapped)   # an ulp past +π (from about −π + 2π) is +π
    return wrapped
