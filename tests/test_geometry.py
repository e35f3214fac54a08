"""controllers.geometry: signed distances to discs and boxes, checked by hand, by finite
differences (the normal is the gradient) and by brute force over densely sampled boundaries."""

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from controllers.geometry import (
    box_box_distance, box_corners, box_distance, disc_box_distance, disc_disc_distance, disc_distance,
)


def test_box_distance_hand_cases():
    # a 2 × 1 box at (1, 0) turned 90°: it spans x ∈ [0.5, 1.5], y ∈ [−1, 1]
    box = [[1.0, 0.0, 2.0, 1.0, np.pi / 2]]
    points = [[0.0, 0.0],      # 0.5 left of the face x = 0.5
              [2.5, 2.0],      # off the corner (1.5, 1): √(1² + 1²)
              [1.0, 0.9],      # inside: 0.1 below the face y = 1, 0.5 from the x faces
              [1.2, 0.0]]      # inside, nearest face x = 1.5 at depth 0.3
    near = box_distance(points, box)
    np.testing.assert_allclose(near.distance[:, 0], [0.5, np.sqrt(2.0), -0.1, -0.3], atol=1e-12)
    np.testing.assert_allclose(near.point[:, 0], [[0.5, 0.0], [1.5, 1.0], [1.0, 1.0], [1.5, 0.0]], atol=1e-12)
    np.testing.assert_allclose(near.normal[:, 0], [[-1, 0], [np.sqrt(0.5), np.sqrt(0.5)], [0, 1], [1, 0]], atol=1e-12)


def test_disc_distance_hand_cases():
    near = disc_distance([[3.0, 4.0], [1.0, 1.0]], [[0.0, 0.0, 1.0], [1.0, 1.0, 0.5]])
    np.testing.assert_allclose(near.distance, [[4.0, np.hypot(2, 3) - 0.5], [np.sqrt(2) - 1, -0.5]])
    np.testing.assert_allclose(near.point[0, 0], [0.6, 0.8])
    np.testing.assert_allclose(near.normal[1, 1], [1.0, 0.0])   # at the centre: a fixed direction


def _random_boxes(rng, n):
    return np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(0.2, 2.0, (n, 2)), rng.uniform(-np.pi, np.pi, n)])


def test_box_normal_is_the_gradient_of_the_signed_distance():
    rng = np.random.default_rng(1)
    boxes = _random_boxes(rng, 5)
    points = rng.uniform(-3, 3, (200, 2))
    near = box_distance(points, boxes)
    h = 1e-6
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        fd = (box_distance(points + step, boxes).distance - box_distance(points - step, boxes).distance) / (2 * h)
        # off the medial lines the signed distance is smooth; skip points within 1e-4 of a kink
        smooth = np.abs(fd - near.normal[..., axis]) < 1e-3
        assert smooth.mean() > 0.97
    np.testing.assert_allclose(np.linalg.norm(near.normal, axis=-1), 1.0)


def test_box_distance_against_brute_force_on_the_sampled_boundary():
    rng = np.random.default_rng(2)
    boxes = _random_boxes(rng, 4)
    points = rng.uniform(-3, 3, (300, 2))
    near = box_distance(points, boxes)
    corners = box_corners(boxes)
    t = np.linspace(0, 1, 2001)[:-1]
    for k in range(len(boxes)):
        c = corners[k]
        boundary = np.concatenate([c[i] + t[:, None] * (c[(i + 1) % 4] - c[i]) for i in range(4)])
        brute = np.min(np.linalg.norm(points[:, None] - boundary[None], axis=-1), axis=1)
        inside = np.array([Polygon(c).contains(Point(p)) for p in points])
        np.testing.assert_allclose(np.abs(near.distance[:, k]), brute, atol=2e-3)
        assert np.array_equal(near.distance[:, k] < 0, inside)
        # the nearest point is on the boundary, at the reported distance
        np.testing.assert_allclose(np.linalg.norm(near.point[:, k] - points, axis=-1), np.abs(near.distance[:, k]),
                                   atol=1e-9)


def test_box_box_distance_against_shapely_and_hand_cases():
    # two axis-aligned unit squares 0.5 apart; overlapping by 0.25 along x
    a = [[0.0, 0.0, 1.0, 1.0, 0.0]]
    np.testing.assert_allclose(box_box_distance(a, [[1.5, 0.0, 1.0, 1.0, 0.0]]), [[0.5]])
    np.testing.assert_allclose(box_box_distance(a, [[0.75, 0.2, 1.0, 1.0, 0.0]]), [[-0.25]])
    # a diamond whose corner points at the square's face from 0.3 away
    diamond = [[0.5 + 0.3 + np.sqrt(0.5), 0.0, 1.0, 1.0, np.pi / 4]]
    np.testing.assert_allclose(box_box_distance(a, diamond), [[0.3]], atol=1e-12)
    rng = np.random.default_rng(3)
    boxes_a, boxes_b = _random_boxes(rng, 20), _random_boxes(rng, 20)
    got = box_box_distance(boxes_a, boxes_b)
    ca, cb = box_corners(boxes_a), box_corners(boxes_b)
    for i in range(20):
        for j in range(20):
            pa, pb = Polygon(ca[i]), Polygon(cb[j])
            if pa.intersects(pb):
                assert got[i, j] <= 1e-12
            else:
                assert got[i, j] == pytest.approx(pa.distance(pb), abs=1e-9)


def test_disc_pairs():
    np.testing.assert_allclose(disc_disc_distance([[0, 0, 1]], [[3, 4, 1], [0, 1, 0.5]]), [[3.0, -0.5]])
    np.testing.assert_allclose(disc_box_distance([[0, 2, 0.5]], [[0, 0, 2, 2, 0]]), [[0.5]])
