"""controllers.geometry: signed distances to discs and boxes, checked by hand, by finite
differences (the normal is the gradient) and by brute force over densely sampled boundaries."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

import controllers as C
from controllers.geometry import (
    box_box_distance,
    box_corners,
    box_distance,
    disc_box_distance,
    disc_disc_distance,
    disc_distance,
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


# -- distances against an independent computation, hand cases, box yaw and the inside ---------------


finite = dict(allow_nan=False, allow_infinity=False)


discs = st.tuples(st.floats(-5, 5, **finite), st.floats(-5, 5, **finite), st.floats(0, 3, **finite))


@given(st.lists(discs, min_size=1, max_size=4), st.lists(discs, min_size=1, max_size=4))
def test_disc_disc_distance_is_each_centre_distance_minus_both_radii(a, b):
    """Every pair of every list, against math.dist written out pair by pair."""
    got = disc_disc_distance(a, b)
    assert got.shape == (len(a), len(b))
    for i, (xa, ya, ra) in enumerate(a):
        for j, (xb, yb, rb) in enumerate(b):
            assert got[i, j] == pytest.approx(math.dist((xa, ya), (xb, yb)) - ra - rb, abs=1e-12)


def test_disc_disc_distance_signs_touching_is_exactly_zero():
    a = [[0, 0, 1], [10, 0, 2]]                          # integers, as a scenario file may give them
    b = [[3, 4, 4], [3, 4, 3.5], [0, 0, 0.5]]
    # (0,0,1)–(3,4,4): 5 − 1 − 4 = 0, touching; –(3,4,3.5): 0.5 apart; –(0,0,0.5): same centre, −1.5
    # (10,0,2)–(3,4,·): √65 − 2 − r; –(0,0,0.5): 10 − 2.5
    expected = [[0.0, 0.5, -1.5], [math.sqrt(65) - 6, math.sqrt(65) - 5.5, 7.5]]
    got = disc_disc_distance(a, b)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert got[0, 0] == 0.0
    assert got.dtype == float


@given(st.floats(-3, 3, **finite), st.floats(-3, 3, **finite), st.floats(0.01, 2, **finite),
       st.floats(0.0, 2 * math.pi, **finite), st.floats(1e-3, 4, **finite))
def test_disc_distance_point_and_normal_at_any_distance_from_the_centre(cx, cy, r, angle, rho):
    """A point at ρ from the centre in direction u: distance ρ − r, normal u, nearest point c + r u —
    for ρ below, at and above 1 m and below and above r."""
    u = np.array([math.cos(angle), math.sin(angle)])
    p = np.array([cx, cy]) + rho * u
    near = disc_distance(p, [cx, cy, r])
    assert near.distance.shape == (1, 1)
    assert near.distance[0, 0] == pytest.approx(rho - r, abs=1e-12)
    np.testing.assert_allclose(near.normal[0, 0], u, atol=1e-9 / rho)
    np.testing.assert_allclose(near.point[0, 0], np.array([cx, cy]) + r * u, atol=1e-9 * (1 + r / rho))


def test_disc_distance_close_to_the_centre_hand_case():
    """0.5 m from the centre of a 2 m disc, towards (0.6, 0.8): the normal is that unit vector."""
    near = disc_distance([[1.3, 1.4]], [[1.0, 1.0, 2.0]])
    assert near.distance[0, 0] == pytest.approx(-1.5, abs=1e-12)
    np.testing.assert_allclose(near.normal[0, 0], [0.6, 0.8], atol=1e-12)
    np.testing.assert_allclose(near.point[0, 0], [2.2, 2.6], atol=1e-12)


def test_a_point_at_a_disc_centre_gets_normal_plus_x_without_dividing_by_zero():
    """The centre is the one point with no direction: the documented +x normal, computed without a 0/0
    (so callers running with numpy's floating-point errors raised do not fail there)."""
    with np.errstate(all="raise"):
        near = disc_distance([[2.0, -1.0], [2.0, 0.0]], [[2.0, -1.0, 0.75]])
    np.testing.assert_array_equal(near.distance[:, 0], [-0.75, 0.25])
    np.testing.assert_array_equal(near.normal[0, 0], [1.0, 0.0])
    np.testing.assert_array_equal(near.point[0, 0], [2.75, -1.0])
    np.testing.assert_allclose(near.normal[1, 0], [0.0, 1.0])


@pytest.mark.parametrize("na, nb", [(0, 3), (2, 0), (0, 0)])
def test_box_box_distance_with_no_boxes_on_one_side_is_an_empty_matrix(na, nb):
    boxes = np.array([[0.0, 0.0, 1.0, 1.0, 0.0], [3.0, 0.0, 1.0, 2.0, 0.3], [0.0, 4.0, 2.0, 1.0, -1.0]])
    got = box_box_distance(boxes[:na].reshape(-1, 5), boxes[:nb].reshape(-1, 5))
    assert isinstance(got, np.ndarray)
    assert got.shape == (na, nb)


def test_box_yaw_turns_the_box_counter_clockwise_about_plus_z():
    """A 4 × 1 box at (1, 2) turned +30°: its own x axis points along (cos 30°, sin 30°). Corners by
    hand, and distances against shapely's box turned by affinity.rotate (counter-clockwise)."""
    from shapely import affinity
    from shapely.geometry import Point
    from shapely.geometry import box as shapely_box

    yaw = math.radians(30.0)
    boxes = [[1.0, 2.0, 4.0, 1.0, yaw]]
    ux, uy = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    centre = np.array([1.0, 2.0])
    expected = [centre + 2 * ux + 0.5 * uy, centre - 2 * ux + 0.5 * uy, centre - 2 * ux - 0.5 * uy,
                centre + 2 * ux - 0.5 * uy]
    np.testing.assert_allclose(C.geometry.box_corners(boxes)[0], expected, atol=1e-12)
    poly = affinity.rotate(shapely_box(-1.0, 1.5, 3.0, 2.5), 30.0, origin=(1.0, 2.0))
    points = np.random.default_rng(10).uniform(-3, 5, size=(200, 2))
    near = C.geometry.box_distance(points, boxes)
    for p, d in zip(points, near.distance[:, 0]):
        inside = poly.contains(Point(p))
        assert (d < 0) == inside
        assert abs(d) == pytest.approx(poly.exterior.distance(Point(p)), abs=1e-9)


def test_inside_a_box_the_nearest_face_and_its_outward_normal():
    """A 2 × 1 box at the origin (h = (1, 0.5)); points inside nearer to each of the four faces."""
    box = [[0.0, 0.0, 2.0, 1.0, 0.0]]
    points = [[0.8, -0.1], [-0.8, 0.1], [0.2, 0.4], [-0.3, -0.35]]
    near = C.geometry.box_distance(points, box)
    np.testing.assert_allclose(near.distance[:, 0], [-0.2, -0.2, -0.1, -0.15], atol=1e-12)
    np.testing.assert_allclose(near.point[:, 0], [[1.0, -0.1], [-1.0, 0.1], [0.2, 0.5], [-0.3, -0.5]], atol=1e-12)
    np.testing.assert_allclose(near.normal[:, 0], [[1, 0], [-1, 0], [0, 1], [0, -1]], atol=1e-12)


def test_inside_a_box_ties_go_to_the_plus_x_face_without_dividing_by_zero():
    """At the centre of a square box every face is nearest, on its diagonal two are: the documented tie
    rule picks the x faces, and on the box's axis (q_x = 0) the +x one — a fixed choice, so runs
    are reproducible. Inside points take no 0/0 on the way (numpy errors raised)."""
    box = [[3.0, -1.0, 2.0, 2.0, 0.0]]
    with np.errstate(all="raise"):
        near = C.geometry.box_distance([[3.0, -1.0], [3.5, -0.5], [2.5, -1.5], [3.0, -0.2]], box)
    np.testing.assert_allclose(near.distance[:, 0], [-1.0, -0.5, -0.5, -0.2], atol=1e-12)
    np.testing.assert_allclose(near.point[:, 0], [[4.0, -1.0], [4.0, -0.5], [2.0, -1.5], [3.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(near.normal[:, 0], [[1, 0], [1, 0], [-1, 0], [0, 1]], atol=1e-12)
