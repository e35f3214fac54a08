"""Property-based tests (Hypothesis) of the paper's maths in controllers/ (issue 18).

Each test states a property that holds for every input the strategy draws — random formations
and graphs, random angles, poses, commands, tracking errors — and checks it against an
independent formula written out here, not against numbers copied from a run. The profile
(tests/conftest.py) decides how many cases: a few dozen in CI, thousands with
HYPOTHESIS_PROFILE=thorough.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import controllers as C
from controllers.angles import wrap_angle
from controllers.coordinator import descend
from testbed.log import derived_columns
from testbed.worlds import unicycle_step

finite = dict(allow_nan=False, allow_infinity=False)
coordinate = st.floats(-3.0, 3.0, **finite)


# -- formations -------------------------------------------------------------------------------


@st.composite
def formations(draw, min_robots=1, max_robots=6):
    """A random F: a random subset of pairs (each possibly listed twice), random weights,
    squared lengths, leader and anchor terms — and a random configuration x̃ to evaluate at."""
    m = draw(st.integers(min_robots, max_robots))
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    chosen = [p for p in pairs if draw(st.booleans())]
    if chosen and draw(st.booleans()):
        chosen.append(chosen[0][::-1])          # the same pair again, reversed: two terms
    E = len(chosen)
    weight = st.floats(0.0, 3.0, **finite)
    length = st.floats(0.0, 4.0, **finite)
    arrays = lambda n, s: np.array(draw(st.lists(s, min_size=n, max_size=n)), dtype=float)
    f = C.FormationConstraint(
        m,
        edges=np.array(chosen, dtype=np.intp).reshape(-1, 2),
        edge_weight=arrays(E, weight), edge_sq_length=arrays(E, length),
        leader_weight=arrays(m, weight), leader_sq_distance=arrays(m, length),
        anchor_weight=arrays(m, weight), anchor=arrays(2 * m, coordinate).reshape(m, 2),
    )
    x = arrays(2 * m, coordinate).reshape(m, 2)
    return f, x


def hand_value(f, x):
    """F written out term by term (the class docstring's sum), one Python loop per kind."""
    total = 0.0
    for (i, j), w, delta in zip(f.edges, f.edge_weight, f.edge_sq_length):
        total += w * (float(np.sum((x[i] - x[j]) ** 2)) - delta) ** 2
    for i in range(f.num_robots):
        total += f.leader_weight[i] * (float(np.sum(x[i] ** 2)) - f.leader_sq_distance[i]) ** 2
        total += f.anchor_weight[i] * float(np.sum((x[i] - f.anchor[i]) ** 2))
    return total


def directional(f, x, v, h):
    """(first, second) central differences of F along v: ∇F·v and vᵀ∇²F v to O(h²)."""
    up, mid, down = f.value(x + h * v), f.value(x), f.value(x - h * v)
    return (up - down) / (2 * h), (up - 2 * mid + down) / (h * h)


@given(formations(), st.integers(0, 2**32 - 1))
def test_f_is_nonnegative_and_its_gradient_matches_finite_differences(case, seed):
    f, x = case
    ev = f.evaluate(x)
    assert ev.value >= 0.0
    assert ev.value == pytest.approx(hand_value(f, x), rel=1e-9, abs=1e-12)
    # ∇F against central differences along each coordinate axis and one random direction
    h = 1e-5
    grad_fd = np.zeros_like(x)
    for i in range(f.num_robots):
        for k in range(2):
            e = np.zeros_like(x)
            e[i, k] = 1.0
            grad_fd[i, k] = directional(f, x, e, h)[0]
    scale = 1.0 + np.abs(ev.gradient).max()
    np.testing.assert_allclose(ev.gradient, grad_fd, rtol=0, atol=1e-5 * scale)
    v = np.random.default_rng(seed).standard_normal(x.shape)
    assert directional(f, x, v, h)[0] == pytest.approx(float(np.sum(ev.gradient * v)), abs=1e-5 * scale * 3)


@given(formations(), st.integers(0, 2**32 - 1))
def test_curvature_bound_holds_along_random_directions(case, seed):
    """|vᵀ∇²F(x̃)v| ≤ Σ_i L_i ‖v_i‖² (FormationEvaluation.curvature), by second differences."""
    f, x = case
    ev = f.evaluate(x)
    rng = np.random.default_rng(seed)
    for v in [rng.standard_normal(x.shape) for _ in range(3)] + [np.eye(f.num_robots * 2)[0].reshape(x.shape)]:
        second = directional(f, x, v, 1e-4)[1]
        bound = float(np.sum(ev.curvature * np.sum(v * v, axis=1)))
        assert abs(second) <= bound * (1 + 1e-6) + 1e-4 * (1.0 + bound)


def test_curvature_floor_is_the_largest_eigenvalue_at_the_target_lengths():
    """For a few robots the floor is λ_max(L_c + diag(b)) (c_e = 8 w_e δ_e, b_i = 8 τ_i r_i + 2 κ_i),
    computed here by a dense matrix from the definition; and it bounds the Hessian at F = 0."""
    rng = np.random.default_rng(7)
    for m in (2, 3, 5, 8):
        offsets = rng.uniform(-2, 2, (m, 2))
        f = C.from_offsets(offsets, pair_weight=rng.uniform(0.1, 2.0), leader_weight=rng.uniform(0.1, 2.0))
        M = np.zeros((m, m))
        for (i, j), w, delta in zip(f.edges, f.edge_weight, f.edge_sq_length):
            c = 8 * w * delta
            M[i, i] += c
            M[j, j] += c
            M[i, j] -= c
            M[j, i] -= c
        M += np.diag(8 * f.leader_weight * f.leader_sq_distance + 2 * f.anchor_weight)
        exact = np.linalg.eigvalsh(M)[-1]
        assert f.curvature_floor == pytest.approx(exact, rel=1e-8)
        # at the offsets every stretch term is 0: the per-robot bound is the floor itself
        np.testing.assert_allclose(f.evaluate(offsets).curvature, f.curvature_floor, rtol=1e-12)


@pytest.mark.parametrize("m, edges", [
    (30, C.complete_graph(30)),                                   # dense m × m evaluation
    (200, np.column_stack([np.arange(199), np.arange(1, 200)])),  # edge-array evaluation
    (9, C.complete_graph(9)),                                     # incidence-matrix evaluation
], ids=["dense", "edges", "small"])
def test_every_evaluation_path_gives_the_hand_written_f_and_gradient(m, edges):
    rng = np.random.default_rng(m)
    f = C.FormationConstraint(
        m, edges=edges, edge_weight=rng.uniform(0, 2, len(edges)), edge_sq_length=rng.uniform(0, 3, len(edges)),
        leader_weight=rng.uniform(0, 2, m), leader_sq_distance=rng.uniform(0, 3, m),
        anchor_weight=rng.uniform(0, 2, m), anchor=rng.uniform(-1, 1, (m, 2)),
    )
    x = rng.uniform(-1.5, 1.5, (m, 2))
    ev = f.evaluate(x)
    assert ev.value == pytest.approx(hand_value(f, x), rel=1e-10)
    grad = np.zeros((m, 2))
    for (i, j), w, delta in zip(f.edges, f.edge_weight, f.edge_sq_length):
        r = x[i] - x[j]
        g = 4 * w * (r @ r - delta) * r
        grad[i] += g
        grad[j] -= g
    grad += 4 * (f.leader_weight * (np.sum(x * x, axis=1) - f.leader_sq_distance))[:, None] * x
    grad += 2 * f.anchor_weight[:, None] * (x - f.anchor)
    np.testing.assert_allclose(ev.gradient, grad, rtol=1e-10, atol=1e-10 * np.abs(grad).max())
    for _ in range(3):
        v = rng.standard_normal((m, 2))
        second = directional(f, x, v, 1e-4)[1]
        assert abs(second) <= float(np.sum(ev.curvature * np.sum(v * v, axis=1))) * (1 + 1e-6)


# -- angles -----------------------------------------------------------------------------------


angles = st.one_of(st.floats(-50.0, 50.0, **finite), st.floats(-1e12, 1e12, **finite),
                   st.sampled_from([math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 2 * math.pi, 0.0,
                                    np.nextafter(math.pi, 4.0), np.nextafter(-math.pi, -4.0)]))


@given(st.lists(angles, min_size=1, max_size=8))
def test_wrap_angle_lands_in_the_half_open_interval_is_idempotent_and_keeps_the_direction(values):
    a = np.array(values)
    w = wrap_angle(a)
    assert w.shape == a.shape
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_array_equal(wrap_angle(w), w)
    # the same direction: a − w is a whole number of turns, to the rounding of a
    turns = (a - w) / (2 * math.pi)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-9 + 4 * np.finfo(float).eps * np.abs(a).max())
    inside = (a > -math.pi) & (a <= math.pi)
    np.testing.assert_array_equal(w[inside], a[inside])
    for value in values:                  # a scalar wraps as its array element does
        assert float(wrap_angle(value)) == w[values.index(value)]


def test_wrap_angle_sends_minus_pi_and_its_turns_to_plus_pi():
    assert wrap_angle(-math.pi) == math.pi
    np.testing.assert_array_equal(wrap_angle([-math.pi, 0.5, -math.pi]), [math.pi, 0.5, math.pi])
    # 3π and −5π as doubles are not whole turns from −π: they wrap next to ±π, the same direction
    for a in (3 * math.pi, -5 * math.pi, 7 * math.pi):
        w = float(wrap_angle(a))
        assert abs(abs(w) - math.pi) < 1e-14 and math.cos(w) == pytest.approx(-1.0) and abs(math.sin(w) - math.sin(a)) < 1e-14


# -- shape error ------------------------------------------------------------------------------


def rotation(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def log_shape_error(f, positions):
    """The log's shape_error column (testbed.log.derived_columns) for one configuration."""
    setup = SimpleNamespace(formation=f, obstacles=np.zeros((0, 3)), boxes=np.zeros((0, 5)), robot_radius=0.0)
    return float(derived_columns(np.asarray(positions)[None], setup)["shape_error"][0])


offsets_strategy = st.integers(2, 6).flatmap(
    lambda m: st.lists(st.tuples(coordinate, coordinate), min_size=m, max_size=m, unique_by=lambda p: (round(p[0], 1), round(p[1], 1))))


@given(offsets_strategy, st.lists(st.tuples(coordinate, coordinate), min_size=6, max_size=6),
       st.floats(-10.0, 10.0, **finite), st.tuples(st.floats(-100.0, 100.0, **finite), st.floats(-100.0, 100.0, **finite)))
def test_shape_error_is_invariant_under_rigid_motion(offsets, positions, theta, shift):
    f = C.from_offsets(np.array(offsets))
    x = np.array(positions[:f.num_robots])    # any configuration, usually far from the shape
    moved = x @ rotation(theta).T + np.array(shift)
    assert f.shape_error(moved) == pytest.approx(f.shape_error(x), abs=1e-9)
    assert log_shape_error(f, moved) == pytest.approx(f.shape_error(x), abs=1e-9)


@given(offsets_strategy, st.floats(0.0, 3.0, **finite), st.floats(-10.0, 10.0, **finite))
def test_shape_error_of_a_scaled_formation_is_the_longest_edge_times_the_scale_change(offsets, scale, theta):
    """Positions s·R·a_i: every edge is s·d_ij long, so the error is |s − 1|·max d_ij — for
    compressed edges (s < 1) as much as for stretched ones."""
    a = np.array(offsets)
    f = C.from_offsets(a)
    longest = max(np.hypot(*(a[i] - a[j])) for i, j in f.edges)
    expected = abs(scale - 1.0) * longest
    x = scale * a @ rotation(theta).T
    assert f.shape_error(x) == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert log_shape_error(f, x) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_shape_error_counts_one_compressed_edge():
    f = C.from_offsets([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    x = np.array([[0.0, 0.0], [0.6, 0.0], [0.0, 1.0]])   # edge 0–1 short by 0.4, 1–2 by √2 − √1.36
    expected = max(0.4, math.sqrt(2) - math.hypot(0.6, 1.0))
    assert f.shape_error(x) == pytest.approx(expected, rel=1e-12)
    assert log_shape_error(f, x) == pytest.approx(expected, rel=1e-12)


# -- the unicycle step ------------------------------------------------------------------------


@given(st.lists(st.tuples(coordinate, coordinate, st.floats(-3.2, 3.2, **finite),
                          st.floats(-2.0, 2.0, **finite), st.floats(-6.0, 6.0, **finite)), min_size=1, max_size=5),
       st.floats(1e-3, 0.5, **finite))
def test_unicycle_step_is_the_limit_of_fine_euler_integration(rows, dt):
    data = np.array(rows)
    pose, v, omega = data[:, :3], data[:, 3], data[:, 4]
    n = 1000
    fine = pose.copy()
    h = dt / n
    for _ in range(n):    # first-order Euler: error ≤ ~ ½ |v ω| dt h
        fine[:, 0] += h * v * np.cos(fine[:, 2])
        fine[:, 1] += h * v * np.sin(fine[:, 2])
        fine[:, 2] += h * omega
    out = unicycle_step(pose, v, omega, dt)
    tol = 1e-9 + np.abs(v * omega).max() * dt * h
    np.testing.assert_allclose(out[:, :2], fine[:, :2], rtol=0, atol=tol)
    np.testing.assert_allclose(np.cos(out[:, 2]), np.cos(fine[:, 2]), atol=1e-9)
    np.testing.assert_allclose(np.sin(out[:, 2]), np.sin(fine[:, 2]), atol=1e-9)
    assert np.all(np.abs(out[:, 2]) <= math.pi)


# -- the tracker ------------------------------------------------------------------------------


vector2 = st.tuples(st.floats(-1e4, 1e4, **finite), st.floats(-1e4, 1e4, **finite))


@given(st.lists(st.tuples(vector2, st.floats(-1e4, 1e4, **finite), vector2, vector2, vector2), min_size=1, max_size=6),
       st.floats(0.05, 5.0), st.floats(0.1, 10.0), st.floats(0.01, 1.0), st.floats(0.01, 3.0), st.floats(0.1, 10.0),
       st.booleans(), st.booleans())
def test_tracker_commands_are_finite_and_within_the_limits_for_any_finite_input(
        rows, gamma, k, epsilon, max_speed, max_turn_rate, obstacles, brake):
    pose = np.array([[p[0], p[1], heading] for p, heading, *_ in rows])
    velocity = np.array([r[2] for r in rows])
    ref = np.array([r[3] for r in rows])
    ref_velocity = np.array([r[4] for r in rows])
    tracker = C.Tracker(gamma=gamma, k=k, epsilon=epsilon, max_speed=max_speed, max_turn_rate=max_turn_rate,
                        obstacle_distance=0.5 if obstacles else 0.0,
                        obstacles=np.vstack([pose[:1, :2] + 0.1, [[3.0, -2.0]]]), obstacle_radius=0.05,
                        robot_radius=0.1, obstacle_brake=brake)
    cmd = tracker.command(pose, velocity, ref, ref_velocity)
    assert np.all(np.isfinite(cmd.v)) and np.all(np.isfinite(cmd.omega))
    assert np.all(np.abs(cmd.v) <= max_speed * (1 + 1e-12))
    assert np.all(np.abs(cmd.omega) <= max_turn_rate * (1 + 1e-12))
    assert np.all(np.abs(cmd.delta_phi) <= math.pi)


@given(st.lists(st.tuples(st.floats(-1e3, 1e3, allow_subnormal=False, **finite),
                          st.floats(-1e3, 1e3, allow_subnormal=False, **finite)), min_size=1, max_size=6),
       st.floats(0.01, 5.0), st.floats(0.01, 5.0))
def test_saturate_scales_each_robot_by_one_factor_into_the_limits(commands, max_speed, max_turn_rate):
    v, omega = np.array(commands).T
    sv, so = C.saturate(v, omega, max_speed, max_turn_rate)
    assert np.all(np.abs(sv) <= max_speed * (1 + 1e-12)) and np.all(np.abs(so) <= max_turn_rate * (1 + 1e-12))
    # one factor in (0, 1] per robot: the same for v and ω (the curvature ω/v is kept) ...
    for a, b, sa, sb in zip(v, omega, sv, so):
        factor = min(1.0, max_speed / abs(a) if a else math.inf, max_turn_rate / abs(b) if b else math.inf)
        assert sa == pytest.approx(a * factor, rel=1e-12, abs=1e-300)
        assert sb == pytest.approx(b * factor, rel=1e-12, abs=1e-300)


# -- the coordinator's rates ------------------------------------------------------------------


def coordinator(m, alpha, c=1.3, c0=0.4, alpha0=0.8):
    f = C.regular_polygon(m, 1.0) if m > 1 else C.absolute_position([[0.0, 0.0]])
    return C.Coordinator(f, C.straight([0.0, 0.0], [10.0, 0.0]), c=c, alpha=alpha, c0=c0, alpha0=alpha0)


rho_values = st.floats(0.0, 5.0, **finite)


@given(st.integers(1, 5).flatmap(lambda m: st.tuples(
           st.lists(rho_values, min_size=m, max_size=m), st.lists(st.floats(0.1, 5.0), min_size=m, max_size=m))),
       st.integers(0, 4), st.floats(0.01, 3.0), st.floats(0.0, 2.0, **finite))
def test_rates_fall_as_the_tracking_errors_grow(case, which, increase, extra):
    """ṡ_i = c e^(−α_i ρ_i) falls as ρ_i grows and does not depend on the other robots' errors;
    ṡ0 = c0 e^(−α0 ρ_a) falls as any ρ_i or the extra error grows (§II: a lagging robot slows
    its virtual vehicle and the leader)."""
    rho, alpha = (np.array(v) for v in case)
    m = len(rho)
    i = which % m
    coord = coordinator(m, alpha)
    s_dot, s0_dot = coord.rates(rho, extra)
    np.testing.assert_allclose(s_dot, 1.3 * np.exp(-alpha * rho), rtol=1e-12)
    assert s0_dot == pytest.approx(0.4 * math.exp(-0.8 * (rho.sum() + extra)), rel=1e-12)
    lagging = rho.copy()
    lagging[i] += increase
    s_dot_lag, s0_dot_lag = coord.rates(lagging, extra)
    assert s_dot_lag[i] < s_dot[i]
    np.testing.assert_array_equal(np.delete(s_dot_lag, i), np.delete(s_dot, i))
    assert s0_dot_lag < s0_dot
    assert coord.rates(rho, extra + increase)[1] < s0_dot
    assert np.all(s_dot <= 1.3) and s0_dot <= 0.4


def test_perfect_tracking_runs_at_the_gains_and_the_leader_stops_at_the_end():
    coord = coordinator(3, [0.5, 1.0, 2.0])
    s_dot, s0_dot = coord.rates(np.zeros(3))
    np.testing.assert_array_equal(s_dot, [1.3] * 3)
    assert s0_dot == 0.4
    coord.s0 = coord.path.length
    assert coord.at_end and coord.rates(np.zeros(3))[1] == 0.0


@given(formations(min_robots=2, max_robots=5), st.lists(st.floats(0.0, 3.0, **finite), min_size=5, max_size=5),
       st.floats(0.001, 2.0))
def test_descend_never_increases_f_and_moves_down_the_gradient(case, s_dot, duration):
    """Checked Euler substeps of x̃̇ = −∇F ṡ: F(after) ≤ F(before) for every ṡ ≥ 0 and duration,
    and a robot whose ṡ_i is 0 does not move."""
    f, x = case
    s = np.array(s_dot[:f.num_robots])
    out, ev, steps = descend(f, x, s, duration)
    assert ev.value <= f.value(x)
    assert ev.value == pytest.approx(f.value(out), rel=1e-12, abs=1e-300)
    np.testing.assert_array_equal(out[s == 0], x[s == 0])
    if f.value(x) > 1e-6 and np.any(np.abs(f.gradient(x)) * s[:, None] > 1e-3):
        assert steps >= 1 and ev.value < f.value(x)


# -- paths ------------------------------------------------------------------------------------


@st.composite
def polylines(draw):
    n = draw(st.integers(2, 5))
    headings = np.cumsum(draw(st.lists(st.floats(-2.0, 2.0, **finite), min_size=n - 1, max_size=n - 1)))
    legs = draw(st.lists(st.floats(1.0, 4.0, **finite), min_size=n - 1, max_size=n - 1))
    points = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack([np.cos(headings), np.sin(headings)]) * np.array(legs)[:, None], axis=0)])
    return points, draw(st.floats(0.05, 0.4))


@given(polylines(), st.floats(0.0, 1.0))
def test_polyline_is_arc_length_parameterized_and_tangent_continuous(case, fraction):
    points, radius = case
    path = C.polyline(points, radius)
    assert path.length <= float(np.sum(np.hypot(*np.diff(points, axis=0).T))) + 1e-9   # rounding corners shortens
    np.testing.assert_allclose(path.position(0.0), points[0], atol=1e-12)
    np.testing.assert_allclose(path.position(path.length), points[-1], atol=1e-9)
    s = fraction * path.length
    h = 1e-6
    lo, hi = max(s - h, 0.0), min(s + h, path.length)
    chord = path.position(np.array(hi)) - path.position(np.array(lo))
    assert np.hypot(*chord) == pytest.approx(hi - lo, rel=1e-6)      # ‖∂p0/∂s‖ = 1
    np.testing.assert_allclose(chord / (hi - lo), path.derivative(s), atol=1e-5)
    # samples a short step apart never jump (position and heading continuous at every joint)
    samples = path.position(np.linspace(0.0, path.length, 2001))
    steps = np.hypot(*np.diff(samples, axis=0).T)
    assert steps.max() <= path.length / 2000 * (1 + 1e-6)
    heading = path.heading(np.linspace(0.0, path.length, 2001))
    assert np.abs(np.diff(heading)).max() <= path.length / 2000 / radius * (1 + 1e-6) + 1e-12
