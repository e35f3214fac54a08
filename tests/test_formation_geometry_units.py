"""Unit properties of controllers/geometry.py and the formation builders and realizability check
in controllers/formation.py (issue 18): distances against an independent computation, exact
offsets and terms written out by hand for small cases, and each tolerance of
``check_realizable`` tested on both sides of its threshold, where the threshold is derived
here in closed form."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import controllers as C
from controllers.formation import FormationError, check_realizable, grid_edges, grid_offsets, line_offsets
from controllers.geometry import box_box_distance, disc_disc_distance, disc_distance

finite = dict(allow_nan=False, allow_infinity=False)
discs = st.tuples(st.floats(-5, 5, **finite), st.floats(-5, 5, **finite), st.floats(0, 3, **finite))


# -- geometry: discs -------------------------------------------------------------------------------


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


# -- geometry: boxes -------------------------------------------------------------------------------


@pytest.mark.parametrize("na, nb", [(0, 3), (2, 0), (0, 0)])
def test_box_box_distance_with_no_boxes_on_one_side_is_an_empty_matrix(na, nb):
    boxes = np.array([[0.0, 0.0, 1.0, 1.0, 0.0], [3.0, 0.0, 1.0, 2.0, 0.3], [0.0, 4.0, 2.0, 1.0, -1.0]])
    got = box_box_distance(boxes[:na].reshape(-1, 5), boxes[:nb].reshape(-1, 5))
    assert isinstance(got, np.ndarray)
    assert got.shape == (na, nb)


# -- formation builders ----------------------------------------------------------------------------


def written_out_f(offsets, edges, pair_weight, leader_weight, x):
    """§IV's F by hand: Σ over edges 2 τ_ij (‖x_i − x_j‖² − d_ij²)² + Σ_i τ_i (‖x_i‖² − d_i²)²,
    d read off the offsets (the double sum Σ_i Σ_{j≠i} visits each edge twice)."""
    total = 0.0
    for k, (i, j) in enumerate(edges):
        tau = pair_weight[k] if np.ndim(pair_weight) else pair_weight
        d2 = float(np.sum((offsets[i] - offsets[j]) ** 2))
        total += 2 * tau * (float(np.sum((x[i] - x[j]) ** 2)) - d2) ** 2
    for i in range(len(offsets)):
        tau = leader_weight[i] if np.ndim(leader_weight) else leader_weight
        total += tau * (float(np.sum(x[i] ** 2)) - float(np.sum(offsets[i] ** 2))) ** 2
    return total


def test_line_offsets_by_hand_across_and_along_the_path():
    np.testing.assert_array_equal(line_offsets(3, 0.5), [[0, -0.5], [0, 0], [0, 0.5]])
    np.testing.assert_array_equal(line_offsets(4, 2.0, axis="along"), [[-3, 0], [-1, 0], [1, 0], [3, 0]])
    np.testing.assert_array_equal(C.line(4, 2.0, axis="along").offsets, [[-3, 0], [-1, 0], [1, 0], [3, 0]])
    np.testing.assert_array_equal(C.line(3, 0.5).offsets, [[0, -0.5], [0, 0], [0, 0.5]])


@pytest.mark.parametrize("weights", [{}, dict(pair_weight=0.3), dict(leader_weight=0.7),
                                     dict(pair_weight=0.3, leader_weight=0.7)],
                         ids=["defaults", "pair weight", "leader weight", "both"])
@pytest.mark.parametrize("axis", ["lateral", "along"])
def test_line_is_the_rigid_body_f_of_its_offsets_on_the_complete_graph(weights, axis):
    """Default weights are τ_ij = τ_i = 1; a given weight reaches its terms and no others."""
    f = C.line(4, 0.8, axis=axis, **weights)
    offsets = line_offsets(4, 0.8, axis=axis)
    np.testing.assert_array_equal(f.offsets, offsets)
    x = np.random.default_rng(4).normal(size=(4, 2))
    expected = written_out_f(offsets, C.complete_graph(4), weights.get("pair_weight", 1.0),
                             weights.get("leader_weight", 1.0), x)
    assert f.value(x) == pytest.approx(expected, rel=1e-12)


def test_grid_offsets_by_hand_row_major_first_row_ahead():
    np.testing.assert_array_equal(grid_offsets(2, 3, 2.0),
                                  [[1, -2], [1, 0], [1, 2], [-1, -2], [-1, 0], [-1, 2]])


@pytest.mark.parametrize("spacing", [0.0, -1.0, float("nan")])
def test_grid_offsets_refuses_a_spacing_that_is_not_positive_and_says_so(spacing):
    with pytest.raises(FormationError, match=r"spacing must be > 0, got"):
        grid_offsets(2, 2, spacing)


@pytest.mark.parametrize("weights", [{}, dict(pair_weight=0.5), dict(leader_weight=0.25),
                                     dict(pair_weight=0.5, leader_weight=0.25)],
                         ids=["defaults", "pair weight", "leader weight", "both"])
def test_grid_is_the_rigid_body_f_of_its_offsets_on_the_triangulated_graph(weights):
    """Default weights are τ = 1 and not normalized; given weights reach their own terms."""
    f = C.grid(2, 3, 1.5, **weights)
    offsets = grid_offsets(2, 3, 1.5)
    edges = grid_edges(2, 3)
    np.testing.assert_array_equal(f.edges, edges)
    x = np.random.default_rng(5).normal(size=(6, 2))
    expected = written_out_f(offsets, edges, weights.get("pair_weight", 1.0), weights.get("leader_weight", 1.0), x)
    assert f.value(x) == pytest.approx(expected, rel=1e-12)


def test_grid_normalized_weights_divide_each_term_by_four_times_its_squared_length():
    f = C.grid(2, 3, 1.5, normalize_weights=True, pair_weight=0.5, leader_weight=0.25)
    offsets, edges = grid_offsets(2, 3, 1.5), grid_edges(2, 3)
    d2 = np.sum((offsets[edges[:, 0]] - offsets[edges[:, 1]]) ** 2, axis=1)
    np.testing.assert_allclose(f.edge_weight, 2 * 0.5 / (4 * d2), rtol=1e-12)
    # the leader weight divides by 4 max(d_i², ℓ²), ℓ the mean pair length (a robot near the leader
    # does not get an unbounded weight)
    ell = np.mean(np.sqrt(d2))
    np.testing.assert_allclose(f.leader_weight, 0.25 / (4 * np.maximum(np.sum(offsets ** 2, axis=1), ell ** 2)),
                               rtol=1e-12)


def test_a_large_normalized_grids_curvature_floor_is_the_lattice_bound_nine_times_four():
    """21 × 21 robots: past the exact-spectrum size (400), so the floor is the least of Gershgorin
    (interior rows 2 · 6 · 4 = 48), m · c_max and λ_max(L) · c_max = 9 · 4 — normalized, every edge
    has c_e = 8 w_e δ_e = 8 · (2 / 4δ_e) · δ_e = 4, and no leader terms (τ_i = 0). (That 9 bounds the
    triangular lattice's Laplacian: 6 − 2 (cos θ1 + cos θ2 + cos(θ1 + θ2)) ≤ 9.)"""
    f = C.grid(21, 21, 1.0, normalize_weights=True, leader_weight=0.0)
    np.testing.assert_allclose(8 * f.edge_weight * f.edge_sq_length, 4.0, rtol=1e-12)
    assert f.curvature_floor == pytest.approx(36.0, rel=1e-12)


def test_polygon_chain_refuses_unequal_link_and_leader_lists_and_says_so():
    with pytest.raises(FormationError, match=r"link_length and leader_distance need one entry per robot 2\.\.m"):
        C.polygon_chain([1.0, 1.0], [1.0], [0.0, 0.0])


# -- evaluation paths ------------------------------------------------------------------------------


def test_the_edge_path_does_not_care_which_way_an_edge_is_listed():
    """200 robots on a chain (past the incidence-matrix size, sparse: the edge-array path), edges
    listed (i+1, i): the last robot is never the second index. F, ∇F and the curvature bound are
    the hand-written ones, and the same as with the edges listed (i, i+1)."""
    m = 200
    rng = np.random.default_rng(11)
    forward = np.column_stack([np.arange(m - 1), np.arange(1, m)])
    params = dict(edge_weight=rng.uniform(0.5, 2, m - 1), edge_sq_length=rng.uniform(0.5, 3, m - 1),
                  leader_weight=rng.uniform(0.5, 2, m), leader_sq_distance=rng.uniform(0, 3, m))
    f = C.FormationConstraint(m, edges=forward[:, ::-1], **params)
    g = C.FormationConstraint(m, edges=forward, **params)
    assert f._small is None and f._dense is None          # the path under test
    x = rng.uniform(-1.5, 1.5, (m, 2))
    ev, eg = f.evaluate(x), g.evaluate(x)
    value, grad, stretch = 0.0, np.zeros((m, 2)), np.zeros(m)
    for (i, j), w, delta in zip(forward, params["edge_weight"], params["edge_sq_length"]):
        r = x[i] - x[j]
        res = r @ r - delta
        value += w * res ** 2
        grad[i] += 4 * w * res * r
        grad[j] -= 4 * w * res * r
        stretch[[i, j]] += 2 * max(4 * w * res, 0.0)
    res_l = np.sum(x * x, axis=1) - params["leader_sq_distance"]
    value += float(params["leader_weight"] @ res_l ** 2)
    grad += 4 * (params["leader_weight"] * res_l)[:, None] * x
    stretch += np.maximum(4 * params["leader_weight"] * res_l, 0.0)
    assert ev.value == pytest.approx(value, rel=1e-12)
    np.testing.assert_allclose(ev.gradient, grad, rtol=1e-10, atol=1e-12 * np.abs(grad).max())
    np.testing.assert_allclose(ev.curvature, 3 * stretch + f.curvature_floor, rtol=1e-12)
    assert ev.value == pytest.approx(eg.value, rel=1e-12)
    np.testing.assert_allclose(ev.gradient, eg.gradient, rtol=1e-12, atol=1e-12 * np.abs(grad).max())
    np.testing.assert_allclose(ev.curvature, eg.curvature, rtol=1e-12)


def test_the_dense_path_is_accurate_far_from_the_formation_frames_origin():
    """Pair terms depend on differences only; the dense path centres the positions first, so its
    rounding is relative to the formation's radius², not to the distance from the origin: 10⁵ m away,
    F and ∇F still match the differences written out to 1e-9."""
    f = C.from_offsets(C.formation.polygon_offsets(24, 1.0), leader_weight=0.0)   # complete graph, m = 24
    assert f._dense is not None                           # the path under test
    rng = np.random.default_rng(2)
    x = f.offsets + rng.normal(scale=0.05, size=(24, 2)) + 1e5
    i, j = f.edges.T
    r = x[i] - x[j]
    res = np.sum(r * r, axis=1) - f.edge_sq_length
    grad = np.zeros((24, 2))
    np.add.at(grad, i, (4 * f.edge_weight * res)[:, None] * r)
    np.add.at(grad, j, -(4 * f.edge_weight * res)[:, None] * r)
    ev = f.evaluate(x)
    assert ev.value == pytest.approx(float(f.edge_weight @ res ** 2), rel=1e-9)
    np.testing.assert_allclose(ev.gradient, grad, rtol=1e-9, atol=1e-9 * np.abs(grad).max())


# -- realizability ---------------------------------------------------------------------------------


def test_a_pair_given_twice_may_differ_by_tol_and_no_more():
    coords = check_realizable(2, [[0, 1], [1, 0]], [1.0, 1.25], tol=0.25)
    d = np.linalg.norm(coords[0] - coords[1])
    assert abs(d - 1.0) <= 0.25 + 1e-12 and abs(d - 1.25) <= 0.25 + 1e-12
    with pytest.raises(FormationError, match=r"pair \(1, 0\) is given two different distances"):
        check_realizable(2, [[0, 1], [1, 0]], [1.0, 1.2500001], tol=0.25)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -0.1])
def test_leader_distances_must_be_finite_and_not_negative(bad):
    with pytest.raises(FormationError, match="leader distances must be finite and ≥ 0"):
        check_realizable(2, [[0, 1]], [1.0], [bad, 1.0])


def test_a_robot_may_sit_on_the_virtual_leader():
    """Leader distance 0 is allowed (the centre robot of a formation): realized at the leader."""
    coords = check_realizable(2, [[0, 1]], [1.5], [0.0, 1.5])
    np.testing.assert_allclose(coords[0], [0.0, 0.0], atol=1e-9)
    assert np.linalg.norm(coords[1]) == pytest.approx(1.5, abs=1e-9)


def test_edges_as_a_float_array_are_read_as_indices():
    """An (i, j, d) table read as one float array: its first two columns are robot indices, as
    rigid_body reads them."""
    table = np.array([[0.0, 1.0, 1.0], [1.0, 2.0, 1.0], [0.0, 2.0, 1.0]])
    coords = check_realizable(3, table[:, :2], table[:, 2])
    i, j = table[:, :2].astype(int).T
    np.testing.assert_allclose(np.linalg.norm(coords[i] - coords[j], axis=1), 1.0, atol=1e-9)


@pytest.mark.parametrize("a, b, tol, limit", [
    (1.0, 1.0, 0.5, 4.0),      # side ≥ 1: L ≤ a + b + tol · L, at most (a + b) / (1 − tol) = 4
    (0.25, 0.25, 0.5, 1.0),    # side ≤ 1: L ≤ a + b + tol · 1 = 1 (tol is absolute below 1 m)
], ids=["relative above 1 m", "absolute below 1 m"])
def test_a_side_may_exceed_the_other_two_by_tol_times_max_1_and_itself(a, b, tol, limit):
    """Robots 0, 1, 2 form the only triangle (robot 3 has no pairs: no MDS, the result is None).
    Accepted exactly at the limit, refused just past it, naming the long pair and the third robot."""
    edges = [[0, 1], [1, 2], [0, 2]]
    assert check_realizable(4, edges, [a, b, limit], tol=tol) is None
    with pytest.raises(FormationError, match=r"robot 0–robot 2 .* path through robot 1 .*triangle inequality"):
        check_realizable(4, edges, [a, b, limit * (1 + 1e-9)], tol=tol)


def unit_quadrilateral(side, q):
    """Four robots on a 4-cycle of the given side with both diagonals √q · side. Its MDS Gram
    matrix B = −½ J D² J is circulant: the Fourier modes give eigenvalues side² · (q/2, q/2, 1 − q/2)
    and 0 (the ones vector). q = 2 is the square; q > 2 is not Euclidean in any dimension (a
    negative eigenvalue), q < 2 needs a third dimension (rank 3)."""
    edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2], [1, 3]]
    return edges, [side] * 4 + [side * math.sqrt(q)] * 2


# With n = 4 and tol = 0.01, B's eigenvalue 1 − q/2 (times side²) is allowed up to
# ± tol · n · max(1, D_max²): side = 1 or 3, so side²(q/2 − 1) ≤ 0.04 side² q ⇔ q ≤ 1/0.46 = 2.174 and
# side²(1 − q/2) ≤ 0.04 side² q ⇔ q ≥ 1/0.54 = 1.852 (scale-free above 1 m); side = 0.5 (D_max < 1):
# 0.25 (q/2 − 1) ≤ 0.04 ⇔ q ≤ 2.32, 0.25 (1 − q/2) ≤ 0.04 ⇔ q ≥ 1.68 (absolute below 1 m).
@pytest.mark.parametrize("side, q, realizable", [
    (1.0, 2.0, True), (1.0, 2.15, True), (1.0, 2.20, False), (1.0, 3.0, False),
    (1.0, 1.90, True), (1.0, 1.845, False), (1.0, 1.80, False),
    (3.0, 2.15, True), (3.0, 2.20, False), (3.0, 1.90, True), (3.0, 1.80, False),
    (0.5, 2.28, True), (0.5, 2.36, False), (0.5, 1.72, True), (0.5, 1.64, False),
])
def test_the_planar_check_allows_the_gram_eigenvalues_tol_times_n_times_max_1_and_d_max_squared(side, q, realizable):
    edges, d = unit_quadrilateral(side, q)
    if realizable:
        coords = check_realizable(4, edges, d, tol=0.01)
        assert coords.shape == (4, 2)
    else:
        with pytest.raises(FormationError, match="not realizable in the plane"):
            check_realizable(4, edges, d, tol=0.01)


@pytest.mark.parametrize("side", [0.5, 2.0])
def test_the_refusal_names_the_pair_the_best_planar_fit_misses_most_and_by_how_much(side):
    """q = 3: the two leading eigenvectors span the cos/sin modes, so the best planar fit is a square
    of diagonal √3 · side (exact) and side √(3/2) · side: it misses every side pair by (√1.5 − 1) · side."""
    edges, d = unit_quadrilateral(side, 3.0)
    with pytest.raises(FormationError) as info:
        check_realizable(4, edges, d)
    found = re.search(r"misses robot (\d)–robot (\d) by (\S+) m", str(info.value))
    assert found, str(info.value)
    p, q = int(found[1]), int(found[2])
    assert (p - q) % 4 in (1, 3)                          # a side, not a diagonal nor a robot with itself
    assert found[3] == f"{(math.sqrt(1.5) - 1) * side:.3g}"


# -- more builders ---------------------------------------------------------------------------------


@pytest.mark.parametrize("spacing", [0.0, -0.5, float("nan")])
def test_line_offsets_refuses_a_spacing_that_is_not_positive_and_says_so(spacing):
    with pytest.raises(FormationError, match=r"spacing must be > 0, got"):
        line_offsets(3, spacing)


@pytest.mark.parametrize("weights", [{}, dict(pair_weight=0.3), dict(leader_weight=0.7)],
                         ids=["defaults", "pair weight", "leader weight"])
def test_regular_polygon_is_the_rigid_body_f_of_its_vertices_on_the_complete_graph(weights):
    f = C.regular_polygon(5, 1.3, **weights)
    offsets = C.formation.polygon_offsets(5, 1.3)
    x = np.random.default_rng(6).normal(size=(5, 2))
    expected = written_out_f(offsets, C.complete_graph(5), weights.get("pair_weight", 1.0),
                             weights.get("leader_weight", 1.0), x)
    assert f.value(x) == pytest.approx(expected, rel=1e-12)


def brute_force_neighbours(pts, k):
    d2 = ((pts[:, None] - pts[None]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    nearest = np.argsort(d2, axis=1)[:, :k]
    return {tuple(sorted((i, int(j)))) for i in range(len(pts)) for j in nearest[i]}


@pytest.mark.parametrize("k", [2, None], ids=["k=2", "default k=6"])
def test_nearest_neighbour_graph_joins_each_point_to_exactly_its_k_nearest(k):
    pts = np.random.default_rng(8).uniform(0, 10, size=(60, 2))     # no ties among distances
    edges = C.nearest_neighbour_graph(pts) if k is None else C.nearest_neighbour_graph(pts, k=k)
    assert edges.shape[1] == 2
    assert {tuple(e) for e in edges.tolist()} == brute_force_neighbours(pts, 6 if k is None else k)


def test_nearest_neighbour_graph_with_k_1_joins_each_of_a_thousand_robots_to_its_nearest():
    """k = 1 is the smallest graph the function builds; 1000 points (a swarm), checked by argmin."""
    pts = np.random.default_rng(12).uniform(0, 100, size=(1000, 2))
    edges = C.nearest_neighbour_graph(pts, k=1)
    d2 = ((pts[:, None] - pts[None]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    nearest = np.argmin(d2, axis=1)
    assert {tuple(e) for e in edges.tolist()} == {tuple(sorted((i, int(j)))) for i, j in enumerate(nearest)}


def test_nearest_neighbour_graph_of_integer_points_is_that_of_the_same_points_as_floats():
    pts = np.random.default_rng(9).integers(0, 1000, size=(40, 2))
    np.testing.assert_array_equal(C.nearest_neighbour_graph(pts, k=3),
                                  C.nearest_neighbour_graph(pts.astype(float), k=3))


@pytest.mark.parametrize("points, k", [([[0.0, 0.0]], 6), ([[0.0, 0.0], [1.0, 0.0]], 0), (np.zeros((0, 2)), 3)],
                         ids=["one point", "k=0", "no points"])
def test_nearest_neighbour_graph_without_neighbours_is_an_empty_edge_list(points, k):
    edges = C.nearest_neighbour_graph(points, k=k)
    assert edges.shape == (0, 2)
    assert edges.dtype == np.intp


# -- boxes: yaw and the inside --------------------------------------------------------------------


def test_box_yaw_turns_the_box_counter_clockwise_about_plus_z():
    """A 4 × 1 box at (1, 2) turned +30°: its own x axis points along (cos 30°, sin 30°). Corners by
    hand, and distances against shapely's box turned by affinity.rotate (counter-clockwise)."""
    from shapely import affinity
    from shapely.geometry import Point, box as shapely_box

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
