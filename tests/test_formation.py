"""Formation constraint functions: values, gradients against finite differences, builders."""

import numpy as np
import pytest

import controllers as C
from controllers.formation import grid_edges, grid_offsets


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
