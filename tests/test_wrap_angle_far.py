"""wrap_angle (controllers.angles) on angles many turns out, which go through arctan2(sin a, cos a):
where that lands exactly on −π the result must still be +π, inside the half-open (−π, π]."""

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
