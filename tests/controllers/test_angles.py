"""wrap_angle (controllers.angles): angles land in the half-open (−π, π], shifted by whole turns;
angles many turns out go through arctan2(sin a, cos a), and where that lands exactly on −π the
result must still be +π."""

from decimal import Decimal, localcontext

import numpy as np
import pytest

from controllers.angles import wrap_angle

# found by checking the mutants of the final fold: just above an odd multiple of π, arctan2 rounds to −π
ON_MINUS_PI = [91.106186954104, 92133.48775182787, 3397346.5699258847]


@pytest.mark.parametrize("angle", ON_MINUS_PI)
def test_an_angle_whose_arctan2_is_minus_pi_wraps_to_plus_pi(angle):
    assert np.arctan2(np.sin(angle), np.cos(angle)) == -np.pi   # the case this covers
    assert wrap_angle(angle) == np.pi
    np.testing.assert_array_equal(wrap_angle(np.array(ON_MINUS_PI)), np.pi)


def test_wrap_angle_keeps_angles_in_range_and_shifts_the_others_by_whole_turns():
    rng = np.random.default_rng(0)
    inside = np.concatenate([rng.uniform(-np.pi, np.pi, 1000), [np.pi, np.nextafter(-np.pi, 0.0), 0.0, -0.0]])
    assert np.array_equal(wrap_angle(inside), inside)
    boundary = [-np.pi, 3 * np.pi, -3 * np.pi, np.nextafter(np.pi, 4.0), np.nextafter(-np.pi, -4.0), 2 * np.pi]
    outside = np.concatenate([rng.uniform(-3 * np.pi, -np.pi, 500), rng.uniform(np.pi, 3 * np.pi, 500),
                              rng.uniform(-1e4, 1e4, 100), boundary])
    wrapped = wrap_angle(outside)
    assert np.all((wrapped > -np.pi) & (wrapped <= np.pi))
    reference = np.arctan2(np.sin(outside), np.cos(outside))
    reference[reference <= -np.pi] += 2 * np.pi
    gap = np.abs(wrapped - reference)
    assert np.all(np.minimum(gap, 2 * np.pi - gap) <= 4.5e-16)   # within an ulp of the arctan2 round trip
    # one turn off: a − k·2π correctly rounded (2π to 40 digits)
    with localcontext() as decimal:
        decimal.prec = 50
        two_pi = 2 * Decimal("3.141592653589793238462643383279502884197")
        for a, w in zip(outside[:1000], wrapped[:1000]):
            exact = Decimal(float(a)) - two_pi * int(round((float(a) - float(w)) / (2 * np.pi)))
            assert abs(Decimal(float(w)) - exact) <= Decimal(0.5 * float(np.spacing(abs(w))))
    assert wrap_angle(-np.pi) == np.pi and wrap_angle(-np.pi).shape == ()
    angles = np.array([4.0, 1.0])
    wrap_angle(angles)[:] = 0.0
    assert np.array_equal(angles, [4.0, 1.0])    # a new array, never the caller's


def test_a_short_array_wraps_bitwise_as_the_same_angles_in_a_long_one():
    """Up to 64 angles the common-case test runs on a Python list (min and max there skip a NaN
    that does not come first): the angles come back as numpy's reductions would have them."""
    for short in ([np.nan, 0.5, 4.0], [0.5, np.nan, -4.0], [0.5, np.nan, 1.0], [np.pi, -np.pi, 0.0],
                  [3.0, -3.0, 2.0], [7.0, np.inf, -1.0]):
        short = np.array(short)
        long = np.tile(short, 30)   # 90 angles: numpy's max and min
        with np.errstate(invalid="ignore"):   # sin and cos of inf
            assert np.array_equal(wrap_angle(short), wrap_angle(long)[:3], equal_nan=True)
