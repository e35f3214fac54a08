"""The closest pair of points (``testbed.build.min_separation``, used by the slot and start checks
and the benchmark's separation): the sweep in x gives exactly the brute-force minimum and its pair,
lower index first, on clustered, spread and collinear points, and infinity for fewer than two."""

import math

import numpy as np
import pytest

from testbed.build import min_separation


def _brute(points):
    best, pair = math.inf, None
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            d = math.dist(points[i], points[j])
            if d < best:
                best, pair = d, (i, j)
    return best, pair


@pytest.mark.parametrize("seed", range(6))
def test_the_sweep_finds_the_brute_force_closest_pair(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    points = rng.uniform(-5, 5, (n, 2)) * [1.0, rng.uniform(0.01, 3.0)]   # from strips to squares
    best, pair = min_separation(points)
    want, want_pair = _brute(points.tolist())
    assert best == pytest.approx(want, rel=1e-15) and pair == want_pair


def test_a_pair_far_apart_in_the_sort_order_but_close_in_the_plane_is_found():
    # along x the neighbours are 1 m apart across y; the closest pair is 3 places apart in x order
    points = np.array([[0.0, 0.0], [0.1, 5.0], [0.2, -5.0], [0.3, 0.05], [0.4, 9.0]])
    best, pair = min_separation(points)
    assert pair == (0, 3) and best == pytest.approx(math.hypot(0.3, 0.05))
    assert min_separation(points[::-1]) == (pytest.approx(best), (1, 4))    # indices are the input's


def test_fewer_than_two_points_have_no_pair():
    assert min_separation(np.zeros((1, 2))) == (math.inf, (0, 0))
    assert min_separation(np.zeros((0, 2))) == (math.inf, (0, 0))
    assert min_separation([[1.0, 1.0], [1.0, 1.0]]) == (0.0, (0, 1))
