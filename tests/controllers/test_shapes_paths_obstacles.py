"""Properties of the formation builders, realizability, paths and the obstacle terms (issue 18).

Written against the mutants that survived the suite: each test states what a builder, path or
avoidance term must be — lengths, distances, hand-written sums of the paper — for random or
hand-picked inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import controllers as C
from controllers.formation import (
    FormationError,
    grid_edges,
    grid_offsets,
    line_offsets,
    nearest_neighbour_graph,
    polygon_offsets,
)

finite = dict(allow_nan=False, allow_infinity=False)


def cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def pair_distances(points):
    return np.linalg.norm(points[:, None] - points[None], axis=2)


# -- shape builders ---------------------------------------------------------------------------


@given(st.integers(2, 12), st.floats(0.1, 5.0, **finite))
def test_polygon_offsets_are_a_regular_polygon_of_the_side_centred_vertex_0_ahead(m, side):
    p = polygon_offsets(m, side)
    assert p.shape == (m, 2)
    np.testing.assert_allclose(np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1), side, rtol=1e-12)
    np.testing.assert_allclose(p.mean(axis=0), 0.0, atol=1e-12 * side)
    radius = np.linalg.norm(p, axis=1)
    np.testing.assert_allclose(radius, radius[0], rtol=1e-12)
    assert p[0, 1] == pytest.approx(0.0, abs=1e-15) and p[0, 0] > 0
    assert cross(p[0], p[1]) > 0       # counter-clockwise


@given(st.integers(1, 9), st.floats(0.1, 5.0, **finite), st.sampled_from(["lateral", "along"]))
def test_line_offsets_are_evenly_spaced_centred_and_on_their_axis(m, spacing, axis):
    p = line_offsets(m, spacing, axis=axis)
    across, along = (0, 1) if axis == "lateral" else (1, 0)
    np.testing.assert_array_equal(p[:, across], 0.0)
    np.testing.assert_allclose(np.diff(p[:, along]), spacing, rtol=1e-12)
    assert p[:, along].mean() == pytest.approx(0.0, abs=1e-12 * spacing * m)


@given(st.integers(1, 6), st.integers(1, 6), st.floats(0.1, 3.0, **finite))
def test_grid_offsets_and_edges_are_the_triangulated_lattice(rows, cols, spacing):
    p = grid_offsets(rows, cols, spacing)
    assert p.shape == (rows * cols, 2)
    np.testing.assert_allclose(p.mean(axis=0), 0.0, atol=1e-12)
    grid = p.reshape(rows, cols, 2)
    np.testing.assert_allclose(np.diff(grid[:, :, 1], axis=1), spacing, rtol=1e-12)   # along a row: +y
    np.testing.assert_allclose(np.diff(grid[:, :, 0], axis=0), -spacing, rtol=1e-12)  # row after row: −x
    edges = grid_edges(rows, cols)
    assert len(edges) == rows * (cols - 1) + (rows - 1) * cols + (rows - 1) * (cols - 1)
    lengths = np.linalg.norm(p[edges[:, 0]] - p[edges[:, 1]], axis=1)
    assert np.all(np.isclose(lengths, spacing) | np.isclose(lengths, spacing * math.sqrt(2)))
    assert len({tuple(e) for e in map(sorted, edges.tolist())}) == len(edges)
    f = C.grid(rows, cols, spacing)
    assert f.num_robots == rows * cols and f.value(p) == pytest.approx(0.0, abs=1e-18)


@pytest.mark.parametrize("bad", [
    lambda: polygon_offsets(1, 1.0), lambda: polygon_offsets(3, 0.0), lambda: line_offsets(3, -1.0),
    lambda: grid_offsets(2, 2, 0.0), lambda: C.from_offsets([[0, 0], [0, 0]]), lambda: C.from_offsets([[0, np.nan], [1, 0]]),
    lambda: C.FormationConstraint(0), lambda: C.FormationConstraint(2, edges=[[0, 2]], edge_weight=1, edge_sq_length=1),
    lambda: C.FormationConstraint(2, edges=[[1, 1]], edge_weight=1, edge_sq_length=1),
    lambda: C.FormationConstraint(2, edges=[[0, 1]], edge_weight=-1, edge_sq_length=1),
    lambda: C.FormationConstraint(2, leader_weight=[1, np.inf]),
    lambda: C.FormationConstraint(2, anchor_weight=1, anchor=[[0, 0], [np.nan, 0]]),
    lambda: C.FormationConstraint(2, edges=[[0, 1]], edge_weight=[1, 2], edge_sq_length=1),
    lambda: C.FormationConstraint(2, laplacian_bound=-1.0),
    lambda: C.rigid_body([[0, 1]], 0.0, 1.0, normalize_weights=True),
    lambda: C.polygon_chain([1.0, 1.0], [1.0], [0, 0]),
], ids=["polygon_one_robot", "polygon_zero_side", "line_negative_spacing", "grid_zero_spacing", "same_offset",
        "nan_offset", "no_robots", "edge_out_of_range", "self_edge", "negative_weight", "infinite_weight",
        "nan_anchor", "weight_count", "negative_laplacian_bound", "normalize_zero_distance", "chain_lengths"])
def test_a_formation_that_cannot_be_built_is_refused(bad):
    with pytest.raises(FormationError):
        bad()


@given(st.integers(2, 6).flatmap(lambda m: st.tuples(
    st.lists(st.floats(0.2, 2.0, **finite), min_size=m - 1, max_size=m - 1),
    st.lists(st.floats(0.0, 2.0, **finite), min_size=m - 1, max_size=m - 1),
    st.lists(st.floats(-2.0, 2.0, **finite), min_size=2 * m + 2, max_size=2 * m + 2))))
def test_polygon_chain_is_the_papers_section_ii_sum(case):
    """F = Σ_{i=2}^m [(‖x_{i−1} − x_i‖² − d_i)² + (‖x_i‖² − r_i)²] + ‖x_1 − a_1‖², d_i, r_i squared lengths."""
    links, radii, coords = case
    m = len(links) + 1
    a1, x = np.array(coords[:2]), np.array(coords[2:]).reshape(m, 2)
    f = C.polygon_chain(links, radii, a1)
    expected = float(np.sum((x[0] - a1) ** 2))
    for i in range(1, m):
        expected += (np.sum((x[i - 1] - x[i]) ** 2) - links[i - 1] ** 2) ** 2 + (np.sum(x[i] ** 2) - radii[i - 1] ** 2) ** 2
    assert f.value(x) == pytest.approx(expected, rel=1e-10, abs=1e-12)


def test_absolute_position_and_the_paper_triangle_are_their_section_ii_and_iv_sums():
    rng = np.random.default_rng(3)
    anchor = rng.uniform(-1, 1, (4, 2))
    x = rng.uniform(-1, 1, (4, 2))
    f = C.absolute_position(anchor)
    assert f.value(x) == pytest.approx(float(np.sum((x - anchor) ** 2)), rel=1e-12)
    np.testing.assert_array_equal(f.offsets, anchor)
    # Example IV.1: F = Σ_{i<j} (‖x_i − x_j‖² − 1)² + Σ_i (‖x_i‖² − 1/3)²
    t = C.paper_triangle()
    y = x[:3]
    expected = sum((np.sum((y[i] - y[j]) ** 2) - 1.0) ** 2 for i, j in [(0, 1), (0, 2), (1, 2)])
    expected += sum((np.sum(y[i] ** 2) - 1.0 / 3.0) ** 2 for i in range(3))
    assert t.value(y) == pytest.approx(expected, rel=1e-12)


def test_shape_builders_put_f_to_zero_at_their_offsets_with_the_offsets_distances():
    for f, m in [(C.regular_polygon(5, 1.3), 5), (C.line(4, 0.7), 4), (C.line(3, 0.5, axis="along"), 3),
                 (C.grid(3, 4, 0.9), 12), (C.from_offsets([[1, 0], [0, 2], [-1, -1]], edges=[[0, 1], [1, 2]]), 3)]:
        assert f.num_robots == m and f.value(f.offsets) == pytest.approx(0.0, abs=1e-20)
        d = pair_distances(f.offsets)
        np.testing.assert_allclose(f.edge_sq_length, d[f.edges[:, 0], f.edges[:, 1]] ** 2, rtol=1e-12)
        np.testing.assert_allclose(f.leader_sq_distance, np.sum(f.offsets ** 2, axis=1), rtol=1e-12)
    line = C.line(4, 0.7)
    np.testing.assert_array_equal(line.offsets[:, 0], 0.0)
    assert len(C.regular_polygon(5, 1.0).edges) == 10


def test_rigid_body_weights_are_doubled_per_edge_and_normalized_by_the_squared_distances():
    """§IV's double sum counts each edge twice: w_e = 2 τ_ij; normalize_weights divides τ_ij by 4 d_ij²
    and τ_i by 4 max(d_i², ℓ²) (ℓ the mean pair distance)."""
    f = C.rigid_body([[0, 1], [1, 2]], [1.0, 2.0], [0.5, 0.0, 3.0], pair_weight=[0.3, 0.6], leader_weight=2.0)
    np.testing.assert_allclose(f.edge_weight, [0.6, 1.2])
    np.testing.assert_allclose(f.edge_sq_length, [1.0, 4.0])
    np.testing.assert_allclose(f.leader_sq_distance, [0.25, 0.0, 9.0])
    np.testing.assert_allclose(f.leader_weight, 2.0)
    n = C.rigid_body([[0, 1], [1, 2]], [1.0, 2.0], [0.5, 0.0, 3.0], pair_weight=[0.3, 0.6], leader_weight=2.0,
                     normalize_weights=True)
    np.testing.assert_allclose(n.edge_weight, [2 * 0.3 / 4.0, 2 * 0.6 / 16.0])
    np.testing.assert_allclose(n.leader_weight, [2.0 / (4 * 1.5 ** 2), 2.0 / (4 * 1.5 ** 2), 2.0 / (4 * 9.0)])
    assert C.rigid_body([[0, 1]], 1.0, [1.0, 1.0]).num_robots == 2
    assert C.rigid_body(np.zeros((0, 2)), 1.0, [1.0, 1.0, 1.0]).num_robots == 3


def test_zero_weight_edges_are_not_live_and_do_not_count_in_the_shape_error():
    f = C.FormationConstraint(3, edges=[[0, 1], [1, 2]], edge_weight=[1.0, 0.0], edge_sq_length=[1.0, 100.0])
    np.testing.assert_array_equal(f.live_edges, [[0, 1]])
    x = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    assert f.shape_error(x) == 0.0 and f.value(x) == 0.0
    assert C.FormationConstraint(2).shape_error(x[:2]) == 0.0


# -- nearest neighbours -----------------------------------------------------------------------


def brute_force_knn(points, k):
    d = pair_distances(points)
    np.fill_diagonal(d, np.inf)
    pairs = {tuple(sorted((i, int(j)))) for i in range(len(points)) for j in np.argsort(d[i])[:k]}
    return sorted(pairs)


@given(st.integers(1, 30), st.integers(0, 8), st.integers(0, 2**32 - 1))
def test_nearest_neighbour_graph_is_the_union_of_each_points_k_nearest(m, k, seed):
    points = np.random.default_rng(seed).uniform(-5, 5, (m, 2))
    edges = nearest_neighbour_graph(points, k)
    expected = brute_force_knn(points, min(k, m - 1)) if min(k, m - 1) > 0 else []
    assert [tuple(e) for e in edges.tolist()] == expected
    assert edges.dtype == np.intp


def test_nearest_neighbour_graph_in_several_row_blocks_is_the_same_graph():
    points = np.random.default_rng(1).uniform(0, 60, (2100, 2))   # 4e6 // 2100 = 1904 rows per block
    edges = nearest_neighbour_graph(points, 2)
    assert [tuple(e) for e in edges.tolist()] == brute_force_knn(points, 2)


# -- realizability ----------------------------------------------------------------------------


@given(st.integers(2, 6), st.integers(0, 2**32 - 1), st.booleans())
def test_check_realizable_returns_points_with_the_given_distances(m, seed, with_leader):
    points = np.random.default_rng(seed).uniform(-3, 3, (m, 2))
    edges = C.complete_graph(m)
    d = pair_distances(points)[edges[:, 0], edges[:, 1]]
    leader = np.linalg.norm(points, axis=1) if with_leader else None
    coords = C.check_realizable(m, edges, d, leader)
    assert coords.shape == (m, 2)
    np.testing.assert_allclose(pair_distances(coords)[edges[:, 0], edges[:, 1]], d, atol=1e-6)
    if with_leader:
        np.testing.assert_allclose(np.linalg.norm(coords, axis=1), leader, atol=1e-6)


def test_check_realizable_names_what_fails():
    unit = C.complete_graph(3)
    with pytest.raises(FormationError, match="robot 0–robot 1.*triangle inequality"):
        C.check_realizable(3, unit, [3.0, 1.0, 1.0])
    with pytest.raises(FormationError, match="triangle inequality"):
        C.check_realizable(3, unit, [1.0, 1.0, 1.0], [0.1, 0.1, 5.0])          # via the leader
    tetra = C.complete_graph(4)                                                   # needs 3-D
    with pytest.raises(FormationError, match="not realizable in the plane"):
        C.check_realizable(4, tetra, 1.0)
    with pytest.raises(FormationError, match="two different distances"):
        C.check_realizable(2, [[0, 1], [1, 0]], [1.0, 2.0])
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(FormationError, match=r"pair \(0, 1\)"):
            C.check_realizable(2, [[0, 1]], [bad])
    with pytest.raises(FormationError, match="leader distances"):
        C.check_realizable(2, [[0, 1]], [1.0], [1.0, -0.5])
    # a degenerate (collinear) triangle is fine; a missing pair is not tested beyond its triangles
    assert C.check_realizable(3, unit, [1.0, 2.0, 1.0]) is not None
    assert C.check_realizable(3, [[0, 1], [1, 2]], [1.0, 5.0]) is None
    np.testing.assert_allclose(pair_distances(C.check_realizable(2, [[0, 1], [1, 0]], [2.0, 2.0]))[0, 1], 2.0)


# -- paths ------------------------------------------------------------------------------------


@given(st.tuples(st.floats(-5, 5, **finite), st.floats(-5, 5, **finite)), st.floats(0.1, 4.0, **finite),
       st.floats(-4.0, 4.0, **finite), st.floats(0.1, 6.0, **finite), st.booleans(), st.floats(0.0, 1.0, **finite))
def test_an_arc_stays_on_its_circle_turning_the_way_its_sweep_says(center, radius, start, sweep, left, u):
    sweep = sweep if left else -sweep
    path = C.arc(center, radius, start, sweep)
    assert path.length == pytest.approx(abs(sweep) * radius, rel=1e-12)
    s = np.linspace(0.0, path.length, 50)
    np.testing.assert_allclose(np.linalg.norm(path.position(s) - np.array(center), axis=1), radius, rtol=1e-9)
    np.testing.assert_allclose(path.position(0.0), np.array(center) + radius * np.array([math.cos(start), math.sin(start)]),
                               atol=1e-12)
    assert float(path.curvature(u * path.length)) == pytest.approx(math.copysign(1.0 / radius, sweep))
    # the tangent is perpendicular to the radius, rotated the way of the turn
    p, t = path.position(u * path.length), path.derivative(u * path.length)
    radial = (p - np.array(center)) / radius
    assert float(np.dot(radial, t)) == pytest.approx(0.0, abs=1e-9)
    assert math.copysign(1.0, cross(radial, t)) == math.copysign(1.0, sweep)


def test_a_circle_closes_and_runs_clockwise_on_request():
    for clockwise in (False, True):
        c = C.circle([1.0, 2.0], 1.5, clockwise=clockwise)
        assert c.length == pytest.approx(2 * math.pi * 1.5)
        np.testing.assert_allclose(c.position(c.length), c.position(0.0), atol=1e-9)
        np.testing.assert_allclose(c.position(0.0), [1.0, 0.5], atol=1e-12)             # the bottom point
        np.testing.assert_allclose(c.derivative(0.0), [-1.0, 0.0] if clockwise else [1.0, 0.0], atol=1e-12)
        assert float(c.curvature(1.0)) == pytest.approx(-1 / 1.5 if clockwise else 1 / 1.5)


def test_a_right_angle_corner_is_cut_by_the_arc_of_its_radius():
    """Legs of 3 m meeting at 90°: the arc of radius r cuts r off each leg and adds πr/2."""
    r = 0.8
    path = C.polyline([[0, 0], [3, 0], [3, 3]], r)
    assert path.length == pytest.approx(6.0 - 2 * r + 0.5 * math.pi * r, rel=1e-12)
    assert float(path.curvature(3.0 - r + 0.1)) == pytest.approx(1 / r)       # a left turn
    assert float(path.curvature(1.0)) == 0.0
    np.testing.assert_allclose(path.position(3.0 - r), [3.0 - r, 0.0], atol=1e-12)
    mid = path.position(3.0 - r + 0.25 * math.pi * r)                        # half-way round the arc
    np.testing.assert_allclose(np.linalg.norm(mid - np.array([3.0 - r, r])), r, rtol=1e-12)
    assert float(path.heading(path.length)) == pytest.approx(0.5 * math.pi)
    right = C.polyline([[0, 0], [3, 0], [3, -3]], r)
    assert float(right.curvature(3.0 - r + 0.1)) == pytest.approx(-1 / r)
    # collinear waypoints need no arc; the path is the straight line
    straight = C.polyline([[0, 0], [1, 1], [3, 3]], 0.5)
    assert straight.length == pytest.approx(3 * math.sqrt(2))
    assert float(straight.curvature(1.0)) == 0.0
    assert C.polyline([[0, 0], [2, 0]], 0.0).length == 2.0   # two points need no corner radius


@pytest.mark.parametrize("points, radius, match", [
    ([[0, 0]], 0.5, "at least 2"), ([[0, 0], [0, 0], [1, 0]], 0.5, "points 0 and 1"),
    ([[0, 0], [1, 0], [0, 0]], 0.5, "turns back"), ([[0, 0], [1, 0], [1, 1]], 2.0, "too large"),
    ([[0, 0], [1, 0], [1, 1]], 0.0, "corner_radius must be > 0"), ([0, 1, 2], 0.5, "pairs"),
    ([[0, 0], [1, np.nan]], 0.5, "finite"),
])
def test_a_polyline_that_cannot_be_built_says_why(points, radius, match):
    with pytest.raises(C.PathError, match=match):
        C.polyline(points, radius)


def test_path_queries_clamp_to_the_ends_and_agree_between_scalars_and_arrays():
    path = C.polyline([[0, 0], [4, 0], [4, 3], [8, 3]], 1.5)
    np.testing.assert_array_equal(path.position(-2.0), path.position(0.0))
    np.testing.assert_array_equal(path.position(np.array([-2.0, 1e9])), [path.position(0.0), path.position(path.length)])
    s = np.linspace(0.0, path.length, 37)
    for name in ("position", "derivative", "heading", "curvature"):
        vector = getattr(path, name)(s)
        scalar = np.array([getattr(path, name)(float(x)) for x in s])
        np.testing.assert_allclose(vector, scalar, rtol=0, atol=1e-12, err_msg=name)
    samples = path.sample(0.1)
    np.testing.assert_array_equal(samples[0], path.position(0.0))
    np.testing.assert_allclose(samples[-1], path.position(path.length), atol=1e-12)
    assert len(samples) == math.ceil(path.length / 0.1) + 1
    assert np.linalg.norm(np.diff(samples, axis=0), axis=1).max() <= 0.1
    assert len(C.straight([0, 0], [0.01, 0]).sample(1.0)) == 2
    with pytest.raises(C.PathError):
        C.straight([1, 1], [1, 1])
    with pytest.raises(C.PathError):
        C.arc([0, 0], 0.0, 0.0, 1.0)
    with pytest.raises(C.PathError):
        C.arc([0, 0], 1.0, 0.0, 0.0)
    with pytest.raises(C.PathError):
        C.ReferencePath([0, 0], 0.0, [(1.0, 0.0), (0.0, 1.0)])


# -- the coordinator's frames -----------------------------------------------------------------


@pytest.mark.parametrize("frame", ["translating", "path"])
def test_to_formation_frame_inverts_the_reference_positions(frame):
    coord = C.Coordinator(C.regular_polygon(4, 1.0), C.polyline([[0, 0], [3, 0], [3, 3]], 1.0), frame=frame, s0=3.2)
    np.testing.assert_allclose(coord.to_formation_frame(coord.positions()), coord.offsets, atol=1e-12)
    rho = coord.tracking_errors(coord.positions() + [[0.3, 0.4], [0, 0], [0, -1], [0, 0]])
    np.testing.assert_allclose(rho, [0.5, 0.0, 1.0, 0.0], atol=1e-12)
    heading = float(coord.path.heading(coord.s0))
    expected = coord.offsets if frame == "translating" else coord.offsets @ np.array(
        [[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]]).T
    np.testing.assert_allclose(coord.positions() - coord.leader(), expected, atol=1e-12)


def test_coordinator_refuses_bad_gains_and_clamps_s0():
    f, path = C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0])
    for kwargs in ({"c": 0.0}, {"c0": -1.0}, {"alpha0": np.nan}, {"alpha": [1.0, 0.0, 1.0]}, {"frame": "body"}):
        with pytest.raises(ValueError):
            C.Coordinator(f, path, **kwargs)
    with pytest.raises(ValueError):
        C.Coordinator(C.FormationConstraint(2), path)      # no offsets known
    assert C.Coordinator(f, path, s0=99.0).s0 == 5.0 and C.Coordinator(f, path, s0=-1.0).s0 == 0.0
    coord = C.Coordinator(f, path)
    with pytest.raises(ValueError):
        coord.advance(np.zeros(3), 0.0)


# -- obstacles --------------------------------------------------------------------------------


def test_avoidance_is_the_weighted_turn_away_of_eq_1_within_d_oa():
    """w_OA = 1/d² (d rim to surface, floored at min_obstacle_distance) times wrap(π + bearing − φ)."""
    tracker = C.Tracker(obstacle_distance=1.0, obstacles=[[2.0, 0.0]], obstacle_radius=0.3, robot_radius=0.2,
                        min_obstacle_distance=0.05)
    pose = np.array([[1.0, 0.0, 0.5], [1.4, 0.0, -2.0], [-5.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    d = np.array([0.5, 0.1, 6.5, 0.0])
    expected = np.array([1 / 0.25 * (math.pi - 0.5), 1 / 0.01 * C.wrap_angle(math.pi + 2.0), 0.0, 1 / 0.05 ** 2 * math.pi])
    np.testing.assert_allclose(tracker.avoidance(pose), expected, rtol=1e-12)
    np.testing.assert_allclose(tracker.clearance(pose[:, :2])[:, 0], d, atol=1e-12)
    off = C.Tracker(obstacles=[[2.0, 0.0]], obstacle_distance=0.0)
    np.testing.assert_array_equal(off.avoidance(pose), 0.0)


def test_the_brake_slows_approach_in_proportion_to_the_room_left_and_never_slows_moving_away():
    tracker = C.Tracker(gamma=1.0, k=1.0, obstacle_distance=1.0, obstacles=[[2.0, 0.0]], obstacle_radius=0.0,
                        robot_radius=0.0, min_obstacle_distance=0.1)
    # a robot 0.6 m from the obstacle facing it, its reference straight ahead beyond: v = γρ, scaled
    pose = np.array([[1.4, 0.0, 0.0]])
    cmd = tracker.command(pose, np.zeros((1, 2)), [[3.4, 0.0]], np.zeros((1, 2)))
    assert cmd.v[0] == pytest.approx(2.0 * (0.6 - 0.1) / (1.0 - 0.1), rel=1e-12)
    # the same robot backing away (reference behind it): not slowed
    away = tracker.command(pose, np.zeros((1, 2)), [[-0.6, 0.0]], np.zeros((1, 2)))
    assert away.v[0] == pytest.approx(-2.0, rel=1e-12)
    # facing away and driving forward, away from the obstacle: not slowed
    turned = tracker.command(np.array([[1.4, 0.0, math.pi]]), np.zeros((1, 2)), [[-0.6, 0.0]], np.zeros((1, 2)))
    assert turned.v[0] == pytest.approx(2.0, rel=1e-12)
    paper = C.Tracker(gamma=1.0, k=1.0, obstacle_distance=1.0, obstacles=[[2.0, 0.0]], obstacle_brake=False)
    assert paper.command(pose, np.zeros((1, 2)), [[3.4, 0.0]], np.zeros((1, 2))).v[0] == pytest.approx(2.0)
    # beyond d_OA nothing changes
    far = tracker.command(np.array([[-1.0, 0.0, 0.0]]), np.zeros((1, 2)), [[1.0, 0.0]], np.zeros((1, 2)))
    assert far.v[0] == pytest.approx(2.0) and far.avoidance[0] == 0.0


@pytest.mark.parametrize("kwargs", [{"gamma": 0.0}, {"k": -1.0}, {"epsilon": 0.0}, {"max_speed": 0.0},
                                    {"max_turn_rate": -2.0}, {"min_obstacle_distance": 0.0},
                                    {"obstacle_distance": -0.1}, {"robot_radius": -0.1}])
def test_tracker_refuses_bad_gains(kwargs):
    with pytest.raises(ValueError):
        C.Tracker(**kwargs)


# -- the tracker's feedforward and its inputs -------------------------------------------------


def heading_ref_after(tracker, pose, velocity, ref, ref_velocity, h):
    """φ̂_d after time h with the robot moving at ``velocity`` (heading fixed) and the reference at ``ref_velocity``."""
    moved = pose.copy()
    moved[:, :2] += h * velocity
    return tracker.command(moved, velocity, ref + h * ref_velocity, ref_velocity).heading_ref


@given(st.floats(0.05, 1.5), st.floats(0.05, 0.99), st.floats(-3.1, 3.1), st.floats(-3.1, 3.1),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1)), st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_the_feedforward_is_the_time_derivative_of_the_smoothed_heading(radius, fraction, bearing, heading, vel, ref_vel):
    """ω − kΔφ = dφ̂_d/dt (outside the ε-ball φ̇_d; inside, the derivative of the smoothstep blend),
    by central differences along the motion, for a reference moving at a constant velocity."""
    eps = 0.4                                        # not 1: ε² and 1/ε² must differ
    tracker = C.Tracker(k=2.0, epsilon=eps)
    rho = fraction * radius / 1.5 * eps * 1.4       # inside and outside the ball
    pose = np.array([[0.3, -0.2, heading]])
    ref = pose[:, :2] + rho * np.array([[math.cos(bearing), math.sin(bearing)]])
    velocity, ref_velocity = np.array([vel]), np.array([ref_vel])
    theta_r = math.atan2(ref_vel[1], ref_vel[0])
    # θ_r of a still reference is the robot's heading, whose rate is not fed forward; at a gap
    # φ_d − θ_r of ±π the blend jumps branch (the short way round flips)
    assume(np.hypot(*ref_velocity[0]) > 0.05 and abs(rho - eps) > 1e-3
           and abs(float(C.wrap_angle(bearing - theta_r))) < math.pi - 0.05)
    cmd = tracker.command(pose, velocity, ref, ref_velocity)
    h = 1e-6
    rate = C.wrap_angle(heading_ref_after(tracker, pose, velocity, ref, ref_velocity, h)
                        - heading_ref_after(tracker, pose, velocity, ref, ref_velocity, -h)) / (2 * h)
    feedforward = cmd.omega - tracker.k * cmd.delta_phi
    assert feedforward[0] == pytest.approx(rate[0], rel=1e-4, abs=1e-4)


def test_near_its_reference_the_robot_steers_by_the_reference_velocity_or_its_own_heading():
    tracker = C.Tracker(epsilon=0.5)
    pose = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    ref = np.array([[1e-9, 0.0], [1e-9, 0.0]])
    cmd = tracker.command(pose, np.zeros((2, 2)), ref, np.array([[0.7, 0.0], [0.0, 0.0]]))
    np.testing.assert_allclose(cmd.heading_ref, [0.0, 1.0], atol=1e-9)   # θ_r: the reference's course, else φ


def test_integer_inputs_give_the_float_results():
    """Poses and velocities given as integers (a YAML start pose, a hand-typed test) are the same numbers."""
    tracker = C.Tracker(max_speed=0.4, max_turn_rate=1.0, obstacle_distance=2.0, obstacles=[[3, 1]])
    pose, vel, ref, ref_vel = [[0, 0, 1], [2, 2, -3]], [[1, 0], [0, 0]], [[1, 1], [2, 3]], [[0, 1], [1, 1]]
    a = tracker.command(pose, vel, ref, ref_vel)
    b = tracker.command(*(np.array(x, dtype=float) for x in (pose, vel, ref, ref_vel)))
    for name in ("v", "omega", "rho", "delta_phi", "heading_ref", "avoidance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(tracker.avoidance(pose), tracker.avoidance(np.array(pose, dtype=float)))
    np.testing.assert_array_equal(C.saturate([3, -1], [1, 5], 0.5, 2.0), C.saturate([3.0, -1.0], [1.0, 5.0], 0.5, 2.0))
    coord = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0]))
    np.testing.assert_array_equal(coord.tracking_errors([[1, 0], [0, 1], [-1, -1]]),
                                  coord.tracking_errors(np.array([[1, 0], [0, 1], [-1, -1]], dtype=float)))
    np.testing.assert_array_equal(coord.rates([1, 0, 2])[0], coord.rates([1.0, 0.0, 2.0])[0])
    np.testing.assert_array_equal(C.wrap_angle([7, -4, 1]), C.wrap_angle([7.0, -4.0, 1.0]))


def test_the_tracker_with_no_robots_and_one_scalar_error_for_all():
    tracker = C.Tracker(max_speed=1.0)
    cmd = tracker.command(np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)))
    assert cmd.v.shape == (0,) and cmd.omega.shape == (0,)
    coord = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0]), alpha0=0.5)
    s_dot, s0_dot = coord.rates(0.4)                       # one ρ for every robot
    s_dot_3, s0_dot_3 = coord.rates([0.4, 0.4, 0.4])
    np.testing.assert_array_equal(s_dot, s_dot_3)
    assert s0_dot == s0_dot_3 == pytest.approx(0.2 * math.exp(-0.5 * 1.2))


@pytest.mark.parametrize("max_speed, max_turn_rate", [(0.1, np.inf), (np.inf, 0.1), (0.1, 0.1)])
def test_one_finite_limit_is_enough_to_saturate(max_speed, max_turn_rate):
    tracker = C.Tracker(max_speed=max_speed, max_turn_rate=max_turn_rate)
    cmd = tracker.command([[0.0, 0.0, 0.0]], [[0.0, 0.0]], [[3.0, 2.0]], [[0.0, 0.0]])
    assert abs(cmd.v[0]) <= max_speed and abs(cmd.omega[0]) <= max_turn_rate
    free = C.Tracker().command([[0.0, 0.0, 0.0]], [[0.0, 0.0]], [[3.0, 2.0]], [[0.0, 0.0]])
    assert cmd.omega[0] / cmd.v[0] == pytest.approx(free.omega[0] / free.v[0])      # the curvature kept


def test_the_avoidance_term_is_added_to_the_turn_rate():
    pose, args = np.array([[1.5, 0.3, 0.2]]), (np.zeros((1, 2)), [[4.0, 0.0]], [[0.1, 0.0]])
    near = C.Tracker(obstacle_distance=1.0, obstacles=[[2.0, 0.0]], obstacle_radius=0.1, obstacle_brake=False)
    plain = C.Tracker()
    cmd = near.command(pose, *args)
    assert cmd.avoidance[0] != 0.0
    np.testing.assert_allclose(cmd.avoidance, near.avoidance(pose), rtol=1e-12)
    np.testing.assert_allclose(cmd.omega, plain.command(pose, *args).omega + cmd.avoidance, rtol=1e-12)
    np.testing.assert_allclose(cmd.v, plain.command(pose, *args).v, rtol=1e-12)


def eq1_steer(pose, obstacles, radius, robot_radius, d_oa, d_floor):
    """Eq. (1)'s term written out robot by robot, obstacle by obstacle."""
    out = []
    for x, y, phi in pose:
        total = 0.0
        for (ox, oy), r in zip(obstacles, radius):
            d = math.hypot(ox - x, oy - y) - robot_radius - r
            if d < d_oa:
                total += float(C.wrap_angle(math.pi + math.atan2(oy - y, ox - x) - phi)) / max(d, d_floor) ** 2
        out.append(total)
    return np.array(out)


@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-3.1, 3.1)), min_size=1, max_size=4),
       st.floats(0.2, 2.0))
def test_obstacle_avoidance_is_eq_1_term_by_term(poses, d_oa):
    pose = np.array(poses)
    obstacles, radius = np.array([[0.5, 0.7], [-1.0, -0.4]]), np.array([0.2, 0.1])
    steer, factor = C.obstacle_avoidance(pose, np.zeros(len(pose)), obstacles, radius, robot_radius=0.15,
                                         obstacle_distance=d_oa, min_obstacle_distance=0.05)
    np.testing.assert_allclose(steer, eq1_steer(pose, obstacles, radius, 0.15, d_oa, 0.05), rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(factor, 1.0)           # v = 0 approaches nothing
    np.testing.assert_allclose(C.clearance(pose[:, :2], np.column_stack([obstacles, radius]), 0.15),
                               np.linalg.norm(obstacles[None] - pose[:, None, :2], axis=2) - 0.15 - radius, rtol=1e-12)


def test_obstacle_avoidance_ends_at_d_oa_and_its_defaults_floor_d_and_brake():
    pose = np.array([[1.0, 0.0, 0.3]])
    at_limit = C.obstacle_avoidance(pose, np.ones(1), [[2.0, 0.0]], [0.0], robot_radius=0.0, obstacle_distance=1.0)
    assert at_limit[0][0] == 0.0 and at_limit[1][0] == 1.0              # d = d_OA: outside (w = 0 for d ≥ d_OA)
    touching = C.obstacle_avoidance(pose, np.ones(1), [[1.01, 0.0]], [0.0], robot_radius=0.0, obstacle_distance=1.0)
    assert touching[0][0] == pytest.approx((math.pi - 0.3) / 0.02 ** 2)   # d floored at the default 0.02 m
    assert touching[1][0] == 0.0                                         # braked to a stop by default


def test_the_brake_uses_the_bearing_relative_to_the_heading_and_stops_inside_d_min():
    # obstacle at bearing +60° from a robot heading +30°: forward motion approaches (cos 30° > 0)
    obstacles = [[math.cos(math.pi / 3), math.sin(math.pi / 3)]]
    kwargs = dict(robot_radius=0.0, obstacle_distance=2.0, min_obstacle_distance=0.1)
    ahead = C.obstacle_avoidance(np.array([[0.0, 0.0, math.pi / 6]]), np.ones(1), obstacles, [0.5], **kwargs)[1]
    assert ahead[0] == pytest.approx((0.5 - 0.1) / (2.0 - 0.1))
    # heading −60°: the obstacle is 120° off the heading, forward motion moves away
    beside = C.obstacle_avoidance(np.array([[0.0, 0.0, -math.pi / 3]]), np.ones(1), obstacles, [0.5], **kwargs)[1]
    assert beside[0] == 1.0
    # closer than d_min: v is stopped, never reversed
    inside = C.obstacle_avoidance(np.array([[0.0, 0.0, math.pi / 3]]), np.ones(1), obstacles, [0.95], **kwargs)[1]
    assert inside[0] == 0.0
    # a small d_OA: d_min is half of it, not min_obstacle_distance
    small = C.obstacle_avoidance(np.array([[0.0, 0.0, math.pi / 3]]), np.ones(1), obstacles, [0.92], robot_radius=0.0,
                                 obstacle_distance=0.1, min_obstacle_distance=0.08)[1]
    assert small[0] == pytest.approx((0.08 - 0.05) / (0.1 - 0.05))


def test_saturate_broadcasts_returns_floats_and_warns_of_nothing():
    import warnings

    v, omega = C.saturate(0.1, [0.2, -0.3, 0.0], 1.0, 1.0)          # one v for every robot
    assert v.shape == omega.shape == (3,)
    np.testing.assert_array_equal(v, 0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sv, so = C.saturate([0, 3], [0, 0], 1.0, 1.0)                # zero speeds and turn rates
    np.testing.assert_array_equal(sv, [0.0, 1.0])
    assert sv.dtype == so.dtype == np.float64
    fast = C.saturate([0, 1], [1, 0], 5.0, 5.0)                      # within the limits: returned as floats
    assert fast[0].dtype == fast[1].dtype == np.float64
    tracker = C.Tracker(obstacles=[[1, 1]], obstacle_distance=1.0)
    np.testing.assert_array_equal(tracker.clearance([[0, 0, 2]]), tracker.clearance([[0.0, 0.0]]))   # poses too


# -- defaults, messages and the coordinator's reuse of a step's rates --------------------------


def test_controller_defaults_are_the_documented_ones():
    tracker = C.Tracker()
    assert (tracker.gamma, tracker.k, tracker.epsilon, tracker.obstacle_distance) == (2.0, 3.0, 0.05, 0.0)
    assert tracker.obstacles.shape == (0, 2) and tracker.clearance([[0.0, 0.0]]).shape == (1, 0)
    assert np.all(C.Tracker(obstacle_distance=1.0).avoidance([[0.0, 0.0, 0.0]]) == 0.0)   # no obstacle at all
    coord = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0]))
    np.testing.assert_array_equal(coord.alpha, 1.0)
    assert coord.substeps_last == 0


@pytest.mark.parametrize("kwargs, name", [({"gamma": 0.0}, "gamma"), ({"k": -1.0}, "k"), ({"epsilon": 0.0}, "epsilon"),
                                          ({"max_speed": 0.0}, "max_speed"), ({"robot_radius": -0.1}, "obstacle_distance")])
def test_a_bad_tracker_gain_is_refused_naming_it_first(kwargs, name):
    """The loader maps a ValueError whose text starts with a parameter name to that field (the seam)."""
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        C.Tracker(**kwargs)


@pytest.mark.parametrize("kwargs, name", [({"c": 0.0}, "c"), ({"c0": -1.0}, "c0"), ({"alpha": [1.0, 0.0, 1.0]}, "alpha"),
                                          ({"frame": "body"}, "frame")])
def test_a_bad_coordinator_gain_is_refused_naming_it_first(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0]), **kwargs)
    with pytest.raises(ValueError, match="initial_offsets"):
        C.Coordinator(C.FormationConstraint(3), C.straight([0, 0], [5, 0]))
    with pytest.raises(ValueError, match="^dt"):
        C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0])).advance(np.zeros(3), -1.0)


@pytest.mark.parametrize("change", ["rho", "equal_copy", "extra_error", "s0"])
def test_advance_with_a_stale_reference_computes_the_rates_afresh(change):
    """A reference from other ρ, extra error or s0 must not lend its rates; one from equal values may."""
    def make():
        coord = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0, 0], [5, 0]), initial_offsets=np.eye(3)[:, :2] * 0.9)
        coord.s0 = 1.0
        return coord

    rho_ref, rho = np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, 1.0])
    with_ref, fresh = make(), make()
    extra = 0.0
    if change == "rho":
        ref = with_ref.reference(rho_ref)
    elif change == "equal_copy":
        ref = with_ref.reference(rho.copy())
    elif change == "extra_error":
        ref = with_ref.reference(rho, extra_error=0.7)
    else:
        ref = with_ref.reference(rho)
        with_ref.s0 = fresh.s0 = 1.5
    with_ref.advance(rho, 0.1, extra, reference=ref)
    fresh.advance(rho, 0.1, extra)
    assert with_ref.s0 == fresh.s0
    np.testing.assert_array_equal(with_ref.offsets, fresh.offsets)


def test_the_reference_reports_the_state_and_errors_it_came_from():
    coord = C.Coordinator(C.regular_polygon(3, 1.0), C.polyline([[0, 0], [3, 0], [3, 3]], 1.0), frame="path", s0=2.5)
    rho = np.array([0.1, 0.0, 0.4])
    ref = coord.reference(rho, extra_error=0.25)
    np.testing.assert_array_equal(ref.position, coord.positions())
    np.testing.assert_array_equal(ref.leader, coord.leader())
    np.testing.assert_array_equal(ref.rho, rho)
    assert ref.s0 == coord.s0 == 2.5 and ref.extra_error == 0.25
    assert ref.formation_value == coord.formation_value



def test_descend_takes_the_documented_euler_substeps_on_a_quadratic():
    """F = Σ ‖x̃_i − a_i‖² has curvature 2 everywhere: each substep is x̃ − a ← (1 − 2ṡh)(x̃ − a) with
    h = min(remaining, 1.5 / (ṡ L)), L the curvature bound; no substep is rejected."""
    from controllers.coordinator import descend

    a = np.array([[1.0, 2.0], [-1.0, 0.5]])
    f = C.absolute_position(a)
    x0 = np.array([[3.0, -1.0], [0.0, 0.0]])
    for s_dot, duration in ((0.1, 0.5), (4.0, 1.0), (50.0, 0.3)):
        x, ev, steps = descend(f, x0, np.full(2, s_dot), duration)
        stiffness = s_dot * f.curvature_floor
        remaining, expected, count = duration, x0 - a, 0
        while remaining > 0:
            h = remaining if stiffness * remaining <= 1.5 else 1.5 / stiffness
            expected = (1 - 2 * s_dot * h) * expected
            remaining -= h
            count += 1
        assert steps == count
        np.testing.assert_allclose(x, a + expected, rtol=1e-9, atol=1e-12)
        assert ev.value == pytest.approx(f.value(x), rel=1e-12)


def test_descend_halves_a_substep_that_would_raise_f_and_still_converges():
    """Two robots pressed together (F concave there, its curvature growing along the step): the
    bound from the start of a substep is too optimistic, the substep is halved, F still falls to 0."""
    from controllers.coordinator import descend

    f = C.from_offsets([[-0.30925112, -1.88672132], [-1.50286689, 0.68249766]])
    x0 = np.array([[0.08831371, 0.06923107], [-0.06979347, 0.29832596]])
    calls = []

    class Counting:
        rounding_floor = f.rounding_floor

        def evaluate(self, x):
            calls.append(1)
            return f.evaluate(x)

    x, ev, steps = descend(Counting(), x0, np.full(2, 100.0), 1.0)
    assert len(calls) - 1 - steps >= 1            # at least one trial substep was rejected
    assert ev.value <= 1e-9 * f.value(x0) and f.shape_error(x) < 1e-6

