"""Fast paths give the general path's results, and the tighter curvature bound is still a bound."""

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest

import controllers as C
from controllers.angles import wrap_angle
from controllers.formation import grid_edges, grid_offsets, polygon_offsets
from testbed.worlds import unicycle_step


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


def test_scalar_path_queries_equal_the_array_queries_bitwise():
    paths = [C.straight([0, 0], [3, 4]), C.arc([1, 1], 2.0, 0.3, -2.0), C.circle([0, 0], 1.5),
             C.polyline([[0, 0], [4, 0], [4, 4], [0, 6], [1, 9]], 0.8)]
    for path in paths:
        s_values = np.concatenate([np.linspace(-1.0, path.length + 1.0, 301), path._s])
        for name in ("position", "heading", "derivative", "curvature"):
            query = getattr(path, name)
            batch = query(s_values)
            for s, expected in zip(s_values, batch):
                got = query(float(s))
                assert np.shape(got) == np.shape(expected)
                assert np.array_equal(got, expected)
        assert np.array_equal(path.position(2), path.position(np.asarray(2.0)))
        # the coordinator's one-lookup frame is the four array queries at once
        for s, point, tangent, heading, curvature in zip(
                s_values, path.position(s_values), path.derivative(s_values), path.heading(s_values),
                path.curvature(s_values)):
            got = path.frame_at(float(s))
            assert np.array_equal(got[0], point) and np.array_equal(got[1], tangent)
            assert got[2] == heading and got[3] == curvature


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


def test_tracker_treats_each_robot_alone():
    """Robots inside the ε-ball, obstacles, saturation or a NaN elsewhere in the batch change nothing
    for a robot: the batch command equals the one-robot commands bitwise."""
    rng = np.random.default_rng(4)
    m = 12
    pose = np.column_stack([rng.uniform(-1, 1, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
    ref = pose[:, :2] + rng.normal(0.0, 0.2, (m, 2))
    ref[:4] = pose[:4, :2] + rng.normal(0.0, 0.01, (4, 2))   # inside the ε-ball
    ref[4] = pose[4, :2]                                        # exactly on the reference
    ref[11] = np.nan                                            # a broken measurement
    velocity, ref_velocity = rng.normal(0, 0.2, (m, 2)), rng.normal(0, 0.2, (m, 2))
    for kwargs in ({}, dict(max_speed=0.2, max_turn_rate=1.5),
                   dict(obstacle_distance=0.5, obstacles=[[0.0, 0.0], [0.5, 0.5]], obstacle_radius=0.1)):
        tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05, **kwargs)
        batch = tracker.command(pose, velocity, ref, ref_velocity)
        for i in range(m):
            one = tracker.command(pose[i:i + 1], velocity[i:i + 1], ref[i:i + 1], ref_velocity[i:i + 1])
            for field in ("v", "omega", "rho", "delta_phi", "heading_ref", "avoidance"):
                assert np.array_equal(getattr(one, field)[0], getattr(batch, field)[i], equal_nan=True)


def test_tracker_without_limits_is_the_unsaturated_law():
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05)
    pose = np.array([[0.0, 0.0, 0.3], [1.0, 1.0, -2.5]])
    ref = np.array([[1.0, 0.5], [0.0, 3.0]])
    cmd = tracker.command(pose, np.zeros((2, 2)), ref, np.zeros((2, 2)))
    assert np.array_equal(cmd.v, 2.0 * cmd.rho * np.cos(cmd.delta_phi))
    assert np.all(np.abs(cmd.delta_phi) <= np.pi)


def test_unicycle_step_without_turning_is_a_straight_line_and_takes_scalars():
    pose = np.array([[1.0, 2.0, 0.7]])
    straight = unicycle_step(pose, np.array([0.5]), np.array([0.0]), 0.2)
    assert np.array_equal(straight[0, :2], [1.0 + 0.1 * math.cos(0.7), 2.0 + 0.1 * math.sin(0.7)])
    assert np.array_equal(unicycle_step(pose, 0.5, 0.0, 0.2), straight)
    tiny = unicycle_step(pose, np.array([0.5]), np.array([1e-12]), 0.2)
    assert np.allclose(tiny[0, :2], straight[0, :2], rtol=0, atol=1e-13)   # turned by ω dt / 2 = 1e-13 rad


def test_tracking_errors_are_the_distances_to_the_references():
    formation = C.regular_polygon(5, 1.0)
    for frame in ("translating", "path"):
        coord = C.Coordinator(formation, C.arc([0, 0], 2.0, 0.0, 1.0), frame=frame, s0=0.7)
        positions = coord.positions() + np.random.default_rng(6).normal(0.0, 0.3, (5, 2))
        offset = positions - coord.positions()
        assert np.allclose(coord.tracking_errors(positions), np.hypot(offset[:, 0], offset[:, 1]), rtol=1e-15, atol=0)
