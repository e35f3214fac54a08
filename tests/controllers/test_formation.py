"""Formation constraint functions: values, gradients against finite differences, builders."""

import math
import re

import numpy as np
import pytest

import controllers as C
from controllers.formation import (
    FormationError,
    check_realizable,
    grid_edges,
    grid_offsets,
    line_offsets,
    polygon_offsets,
)


def central_difference(f, x, h=1e-6):
    grad = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[idx] = h
        grad[idx] = (f(x + e) - f(x - e)) / (2 * h)
    return grad


def formations():
    rng = np.random.default_rng(7)
    yield "paper triangle", C.paper_triangle()
    yield "square", C.regular_polygon(4, 1.0)
    yield "pentagon, weights", C.regular_polygon(5, 1.3, pair_weight=0.7, leader_weight=0.2)
    yield "line of 4", C.line(4, 0.8)
    yield "grid 3x3 neighbour graph", C.grid(3, 3, 1.0)
    # a random sparse pair graph with random weights, distances and leader distances
    m = 6
    edges = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (0, 3), (1, 4)])
    yield "random graph", C.rigid_body(
        edges, rng.uniform(0.5, 2.0, len(edges)), rng.uniform(0.3, 1.5, m),
        pair_weight=rng.uniform(0.0, 2.0, len(edges)), leader_weight=rng.uniform(0.0, 2.0, m), num_robots=m,
    )
    yield "absolute position", C.absolute_position(rng.normal(size=(5, 2)))
    yield "polygon chain", C.polygon_chain([1.0, 1.2, 0.9], [0.6, 0.8, 0.7], [0.5, -0.1])


@pytest.mark.parametrize("name,formation", list(formations()), ids=[n for n, _ in formations()])
def test_gradient_matches_central_differences(name, formation):
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    for _ in range(100):
        x = rng.uniform(-1.5, 1.5, size=(formation.num_robots, 2))
        analytic = formation.gradient(x)
        numeric = central_difference(formation.value, x)
        scale = max(np.linalg.norm(analytic), 1e-3)
        assert np.linalg.norm(analytic - numeric) / scale <= 1e-6


@pytest.mark.parametrize("name,formation", list(formations()), ids=[n for n, _ in formations()])
def test_curvature_bounds_the_hessian(name, formation):
    """The per-robot curvature bound must exceed every Hessian eigenvalue (used to size steps)."""
    rng = np.random.default_rng(1)
    m = formation.num_robots
    for _ in range(10):
        x = rng.uniform(-1.5, 1.5, size=(m, 2))
        flat = lambda z: formation.gradient(z.reshape(m, 2)).ravel()
        H = np.zeros((2 * m, 2 * m))
        for k in range(2 * m):
            e = np.zeros(2 * m)
            e[k] = 1e-6
            H[:, k] = (flat(x.ravel() + e) - flat(x.ravel() - e)) / 2e-6
        lam = np.max(np.abs(np.linalg.eigvalsh(0.5 * (H + H.T))))
        assert lam <= formation.evaluate(x).curvature.max() * (1 + 1e-6)


def test_paper_triangle_is_example_iv1_term_by_term():
    f = C.paper_triangle()
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(size=(3, 2))
        n2 = lambda v: float(v @ v)
        expected = ((n2(x[0] - x[1]) - 1) ** 2 + (n2(x[1] - x[2]) - 1) ** 2 + (n2(x[2] - x[0]) - 1) ** 2
                    + sum((n2(x[i]) - 1 / 3) ** 2 for i in range(3)))
        assert f.value(x) == pytest.approx(expected, rel=1e-12)


def test_rigid_body_double_sum_counts_each_pair_twice():
    """§IV's Σ_i Σ_{j≠i} visits (i, j) and (j, i): F = 2 τ_ij (...)² per unordered edge."""
    x = np.array([[0.0, 0.0], [2.0, 0.0]])
    f = C.rigid_body([[0, 1]], 1.0, 0.0, pair_weight=0.25, leader_weight=0.0)
    assert f.value(x) == pytest.approx(2 * 0.25 * (4 - 1) ** 2)


def test_polygon_chain_matches_section_ii_formula():
    links, radii, a1 = np.array([1.0, 1.2, 0.9]), np.array([0.6, 0.8, 0.7]), np.array([0.5, -0.1])
    f = C.polygon_chain(links, radii, a1)
    x = np.random.default_rng(3).normal(size=(4, 2))
    expected = sum((np.sum((x[i - 1] - x[i]) ** 2) - links[i - 1] ** 2) ** 2 + (np.sum(x[i] ** 2) - radii[i - 1] ** 2) ** 2
                   for i in range(1, 4)) + np.sum((x[0] - a1) ** 2)
    assert f.value(x) == pytest.approx(expected, rel=1e-12)


def test_builders_have_zero_formation_error_on_their_offsets():
    for f in [C.paper_triangle(), C.regular_polygon(6, 0.7), C.line(5, 0.6), C.grid(4, 5, 0.9),
              C.from_offsets([[0, 0.5], [0.3, -0.2], [-0.4, 0.1], [1.0, 1.0]])]:
        assert f.value(f.offsets) <= 1e-20
        assert np.abs(f.gradient(f.offsets)).max() <= 1e-10
        assert f.shape_error(f.offsets) <= 1e-12


def test_regular_polygon_has_the_requested_side_and_example_iv1_leader_distance():
    f = C.regular_polygon(3, 1.0)
    a = f.offsets
    sides = [np.linalg.norm(a[i] - a[(i + 1) % 3]) for i in range(3)]
    assert np.allclose(sides, 1.0)
    assert np.allclose(np.sum(a * a, axis=1), 1 / 3)   # d_i² = 1/3 as in Example IV.1
    assert np.allclose(a.mean(axis=0), 0.0)


def test_grid_neighbour_graph_has_about_six_neighbours():
    edges = grid_edges(20, 20)
    degree = np.bincount(edges.ravel(), minlength=400)
    interior = degree.reshape(20, 20)[1:-1, 1:-1]
    assert np.all(interior == 6)
    d = np.linalg.norm(grid_offsets(20, 20, 1.0)[edges[:, 0]] - grid_offsets(20, 20, 1.0)[edges[:, 1]], axis=1)
    assert np.allclose(np.sort(np.unique(np.round(d, 9))), [1.0, np.sqrt(2)])


def test_nearest_neighbour_graph_matches_brute_force():
    pts = np.random.default_rng(5).uniform(0, 10, size=(300, 2))
    edges = C.nearest_neighbour_graph(pts, k=4)
    d2 = ((pts[:, None] - pts[None]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    nearest = np.argsort(d2, axis=1)[:, :4]
    expected = {tuple(sorted((i, int(j)))) for i in range(300) for j in nearest[i]}
    assert {tuple(e) for e in edges.tolist()} == expected


def test_normalized_weights_make_each_term_a_squared_distance_error():
    f = C.from_offsets(C.formation.polygon_offsets(4, 3.0), normalize_weights=True)
    x = f.offsets.copy()
    x[0] *= 1.01   # robot 0 moves out radially by 1 %
    # every affected term is ≈ (distance error)²; F stays O(error²) whatever the formation's size
    g = C.from_offsets(C.formation.polygon_offsets(4, 30.0), normalize_weights=True)
    y = g.offsets.copy()
    y[0] *= 1.01
    assert g.value(y) / f.value(x) == pytest.approx(100.0, rel=0.05)


def test_realizable_distances_are_accepted_and_realized():
    edges = C.complete_graph(3)
    coords = C.check_realizable(3, edges, [1.0, 1.0, 1.0], [3 ** -0.5] * 3)
    assert coords is not None
    assert np.allclose(np.linalg.norm(coords[edges[:, 0]] - coords[edges[:, 1]], axis=1), 1.0)
    assert np.allclose(np.linalg.norm(coords, axis=1), 3 ** -0.5)


def test_triangle_inequality_violation_names_the_pair():
    with pytest.raises(C.FormationError, match=r"robot 0–robot 2 .*triangle inequality"):
        C.check_realizable(3, [[0, 1], [1, 2], [0, 2]], [1.0, 1.0, 2.5])


def test_leader_distances_take_part_in_the_triangle_check():
    with pytest.raises(C.FormationError, match="virtual leader"):
        C.check_realizable(2, [[0, 1]], [3.0], [1.0, 1.0])


def test_distances_needing_a_third_dimension_are_refused():
    """Four points pairwise 1 apart form a tetrahedron: Euclidean, but not planar (MDS rank 3)."""
    with pytest.raises(C.FormationError, match="not realizable in the plane"):
        C.check_realizable(4, C.complete_graph(4), 1.0)


@pytest.mark.parametrize("kwargs,match", [
    (dict(edges=[[0, 0]]), "itself"),
    (dict(edges=[[0, 5]]), "out of range"),
    (dict(edges=[[0, 1]], edge_weight=[-1.0]), "edge_weight must be ≥ 0"),
    (dict(leader_weight=[np.nan, 1.0, 1.0]), "finite"),
], ids=["self_loop", "out_of_range", "negative_weight", "non_finite"])   # plain ids: mutmut passes them to pytest
def test_bad_formations_are_refused(kwargs, match):
    with pytest.raises(C.FormationError, match=match):
        C.FormationConstraint(3, **kwargs)


# -- the fast evaluation paths give the general path's results; the curvature bound is a bound ------
# Fast paths give the general path's results, and the tighter curvature bound is still a bound.


def hessian(formation, x, h=1e-6):
    """Central-difference Hessian of F at x, symmetrized, (2m, 2m)."""
    m = formation.num_robots
    flat = lambda z: formation.gradient(z.reshape(m, 2)).ravel()
    H = np.zeros((2 * m, 2 * m))
    for k in range(2 * m):
        e = np.zeros(2 * m)
        e[k] = h
        H[:, k] = (flat(x.ravel() + e) - flat(x.ravel() - e)) / (2 * h)
    return 0.5 * (H + H.T)


def bound_formations():
    rng = np.random.default_rng(3)
    yield "complete 30, dense path", C.from_offsets(rng.uniform(-2, 2, (30, 2)))
    yield "complete 30 normalized", C.from_offsets(polygon_offsets(30, 0.5), normalize_weights=True)
    yield "grid 6x7 normalized", C.grid(6, 7, 1.0, normalize_weights=True)
    pts = rng.uniform(0, 4, (40, 2))
    yield "nearest neighbours 40", C.from_offsets(pts, edges=C.nearest_neighbour_graph(pts, 4))
    yield "polygon chain", C.polygon_chain([1.0, 1.2, 0.9], [0.6, 0.8, 0.7], [0.5, -0.1])
    m = 6
    edges = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (0, 3), (1, 4), (1, 4)])   # (1, 4) twice
    yield "random weights, repeated edge", C.rigid_body(
        edges, rng.uniform(0.5, 2.0, len(edges)), rng.uniform(0.3, 1.5, m),
        pair_weight=rng.uniform(0.0, 2.0, len(edges)), leader_weight=rng.uniform(0.0, 2.0, m), num_robots=m,
    )


@pytest.mark.parametrize("name,formation", list(bound_formations()), ids=[n for n, _ in bound_formations()])
def test_curvature_bounds_the_hessian_quadratic_form_robot_by_robot(name, formation):
    """|vᵀ∇²F v| ≤ Σ_i L_i ‖v_i‖²: diag(L)^−½ ∇²F diag(L)^−½ has no eigenvalue beyond ±1, near the
    formation (where the bound is tight) and far from it; so diag(ṡ)∇²F is bounded by max ṡ_i L_i."""
    rng = np.random.default_rng(8)
    m = formation.num_robots
    base = formation.offsets if formation.offsets is not None else rng.normal(size=(m, 2))
    for sigma in (0.0, 0.01, 0.1, 1.0):
        x = base + rng.normal(0.0, sigma, base.shape)
        H = hessian(formation, x)
        L = np.repeat(formation.evaluate(x).curvature, 2)
        scaled = H / np.sqrt(np.outer(L, L))
        assert np.max(np.abs(np.linalg.eigvalsh(scaled))) <= 1 + 1e-6
        s_dot = np.repeat(rng.uniform(0.1, 1.0, m), 2)
        assert np.max(np.abs(np.linalg.eigvals(s_dot[:, None] * H))) <= np.max(s_dot * L) * (1 + 1e-6)


def test_curvature_is_nearly_the_largest_eigenvalue_at_the_formation():
    """At the formation only the constant μ remains; for the complete graph it is within 1 % of
    |λ|max, where the Gershgorin row sum is twice that."""
    formation = C.from_offsets(grid_offsets(5, 6, 1.0), normalize_weights=True)
    x = formation.offsets
    lam = np.max(np.abs(np.linalg.eigvalsh(hessian(formation, x))))
    curvature = formation.evaluate(x).curvature
    assert np.allclose(curvature, formation.curvature_floor, rtol=1e-12)
    assert lam <= curvature.max() <= 1.01 * lam


def test_grid_laplacian_bound_holds():
    """The triangulated grid is a piece of the triangular lattice: its Laplacian spectrum ends below 9."""
    for rows, cols in [(1, 7), (2, 2), (5, 9), (20, 20)]:
        e = grid_edges(rows, cols)
        m = rows * cols
        L = np.zeros((m, m))
        np.add.at(L, (e[:, 0], e[:, 0]), 1.0)
        np.add.at(L, (e[:, 1], e[:, 1]), 1.0)
        np.add.at(L, (e[:, 0], e[:, 1]), -1.0)
        np.add.at(L, (e[:, 1], e[:, 0]), -1.0)
        assert np.linalg.eigvalsh(L)[-1] <= 9.0


def test_a_normalized_grid_near_its_shape_takes_one_substep_per_control_step():
    """30 × 30 robots (too many for the exact spectrum: the lattice bound is used), 30 Hz, ṡ = c = 1."""
    formation = C.grid(30, 30, 1.0, normalize_weights=True)
    start = formation.offsets + np.random.default_rng(1).normal(0.0, 0.005, formation.offsets.shape)
    coord = C.Coordinator(formation, C.straight([0, 0], [100, 0]), initial_offsets=start)
    for _ in range(5):
        coord.advance(np.zeros(900), 1 / 30)
        assert coord.substeps_last == 1


@pytest.mark.parametrize("m", [24, 31, 60])
def test_dense_pair_path_equals_the_edge_path(m):
    rng = np.random.default_rng(m)
    formation = C.from_offsets(rng.uniform(-3, 3, (m, 2)), pair_weight=rng.uniform(0.1, 2.0, m * (m - 1) // 2))
    assert formation._dense is not None
    for sigma in (0.01, 0.3, 3.0):
        x = formation.offsets + rng.normal(0.0, sigma, (m, 2)) + [5.0, -2.0]   # off-centre on purpose
        g_dense, s_dense = np.zeros((m, 2)), np.zeros(m)
        g_edge, s_edge = np.zeros((m, 2)), np.zeros(m)
        f_dense = formation._dense_pairs(x, g_dense, s_dense)
        f_edge = formation._edge_pairs(x, g_edge, s_edge)
        assert f_dense == pytest.approx(f_edge, rel=1e-12)
        assert np.max(np.abs(g_dense - g_edge)) <= 1e-12 * np.max(np.abs(g_edge))
        assert np.max(np.abs(s_dense - s_edge)) <= 1e-12 * max(np.max(s_edge), 1e-300)


def small_formations():
    rng = np.random.default_rng(5)
    yield "triangle", C.regular_polygon(3, 1.0)
    yield "grid 4x5", C.grid(4, 5, 1.0, normalize_weights=True)
    yield "polygon chain (anchor)", C.polygon_chain([1.0, 1.2, 0.9], [0.6, 0.8, 0.7], [0.5, -0.1])
    m = 6
    edges = np.array([(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (0, 3), (1, 4), (1, 4)])   # (1, 4) twice
    yield "random weights, repeated edge, some leaders off", C.rigid_body(
        edges, rng.uniform(0.5, 2.0, len(edges)), rng.uniform(0.3, 1.5, m),
        pair_weight=rng.uniform(0.0, 2.0, len(edges)), leader_weight=[0.0, 1.0, 0.0, 2.0, 0.5, 0.0], num_robots=m,
    )


@pytest.mark.parametrize("name,formation", list(small_formations()), ids=[n for n, _ in small_formations()])
def test_small_incidence_path_equals_the_edge_path(name, formation):
    """F, ∇F and the curvature bound of a small formation's incidence-matrix evaluation are the
    edge path's, up to the order of the sums."""
    assert formation._small is not None
    rng = np.random.default_rng(11)
    m = formation.num_robots
    base = formation.offsets if formation.offsets is not None else rng.normal(size=(m, 2))
    for sigma in (0.01, 0.3, 3.0):
        x = base + rng.normal(0.0, sigma, (m, 2)) + [5.0, -2.0]
        small = formation.evaluate(x)
        terms, formation._small = formation._small, None
        try:
            edge = formation.evaluate(x)
        finally:
            formation._small = terms
        assert small.value == pytest.approx(edge.value, rel=1e-12)
        assert np.max(np.abs(small.gradient - edge.gradient)) <= 1e-12 * np.max(np.abs(edge.gradient))
        assert np.max(np.abs(small.curvature - edge.curvature)) <= 1e-12 * np.max(edge.curvature)


def test_f_never_increases_on_the_dense_path_under_perfect_tracking():
    formation = C.from_offsets(polygon_offsets(30, 0.5), normalize_weights=True)
    assert formation._dense is not None
    start = np.random.default_rng(2).uniform(-1.5, 1.5, (30, 2))
    coord = C.Coordinator(formation, C.straight([0, 0], [50, 0]), initial_offsets=start)
    F = [coord.formation_value]
    for _ in range(200):
        coord.advance(np.zeros(30), 1 / 30)
        F.append(coord.formation_value)
    assert np.all(np.diff(F) <= 0.0)
    assert F[-1] <= 1e-3 * F[0]


# -- builders written out by hand, evaluation paths, each tolerance of check_realizable on both sides ---
# Unit properties of controllers/geometry.py and the formation builders and realizability check
# in controllers/formation.py (issue 18): distances against an independent computation, exact
# offsets and terms written out by hand for small cases, and each tolerance of
# ``check_realizable`` tested on both sides of its threshold, where the threshold is derived
# here in closed form.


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
