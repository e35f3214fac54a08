"""What the formation and path constructors take (controllers.formation, controllers.paths): the
defaults a call leaves out, inputs of other dtypes and shapes than float (m, 2), and refusals
that name what is wrong — each checked against the documented value or formula."""

import numpy as np
import pytest

import controllers as C
from controllers.formation import _EXACT_SPECTRUM_MAX_ROBOTS, FormationError, polygon_offsets
from controllers.paths import PathError, ReferencePath


def test_anchor_weights_without_anchors_pull_each_robot_to_the_origin():
    """F's anchor terms are Σ κ_i ‖x̃_i − a_i‖², a_i = 0 when no anchors are given."""
    kappa = np.array([0.5, 2.0, 1.5])
    f = C.FormationConstraint(3, anchor_weight=kappa)
    x = np.array([[1.0, -2.0], [0.5, 0.25], [-3.0, 4.0]])
    assert f.anchor.shape == (3, 2) and not f.anchor.any()
    assert f.value(x) == pytest.approx(float(kappa @ np.sum(x * x, axis=1)), rel=1e-15)
    np.testing.assert_allclose(f.gradient(x), 2.0 * kappa[:, None] * x, rtol=1e-15)


def test_from_offsets_weighs_each_pair_by_one_unless_told():
    """pair_weight defaults to 1: F is then Σ_(i,j) 2·(‖x̃_i − x̃_j‖² − d_ij²)², checked on two robots
    with the leader term off, at a stretch and against pair_weight=1 given explicitly."""
    offsets = [[0.0, 0.0], [1.0, 0.0]]
    default = C.from_offsets(offsets, leader_weight=0.0)
    explicit = C.from_offsets(offsets, leader_weight=0.0, pair_weight=1.0)
    x = np.array([[0.0, 0.0], [1.5, 0.0]])
    assert default.value(x) == explicit.value(x) == pytest.approx(2.0 * (1.5 ** 2 - 1.0) ** 2, rel=1e-15)


def test_from_offsets_weighs_each_leader_term_by_one_unless_told():
    """leader_weight defaults to 1: one robot has no pairs, so F is its leader term
    (‖x̃‖² − ‖a‖²)² alone, here (4 − 1)² = 9 at twice its offset."""
    one = C.from_offsets([[1.0, 0.0]])
    assert one.value(np.array([[2.0, 0.0]])) == 9.0
    np.testing.assert_array_equal(one.gradient(np.array([[2.0, 0.0]])), [[4.0 * 3.0 * 2.0, 0.0]])


def test_rigid_body_weighs_each_pair_and_leader_term_by_one_unless_told():
    """§IV with τ_ij = τ_i = 1: F = 2 (‖x̃_0 − x̃_1‖² − d²)² + Σ_i (‖x̃_i‖² − d_i²)², every term stretched."""
    f = C.rigid_body([[0, 1]], 1.0, 0.5)
    x = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert f.value(x) == pytest.approx(2.0 * (4.0 - 1.0) ** 2 + (0.0 - 0.25) ** 2 + (4.0 - 0.25) ** 2, rel=1e-15)
    assert f.value(x) == C.rigid_body([[0, 1]], 1.0, 0.5, pair_weight=1.0, leader_weight=1.0).value(x)


def test_a_robot_without_pairs_is_one_of_the_formation_and_keeps_its_leader_term():
    """num_robots counts robots that no edge names (rigid_body), and from_offsets passes it on: the
    last robot, in no edge, is held at its distance from the virtual leader alone."""
    f = C.rigid_body([[0, 1]], 1.0, [0.5, 0.5, 2.0], num_robots=3)
    assert f.num_robots == 3 and f.leader_sq_distance.tolist() == [0.25, 0.25, 4.0]
    offsets = [[0.5, 0.0], [-0.5, 0.0], [0.0, 2.0]]
    g = C.from_offsets(offsets, edges=[[0, 1]])
    assert g.num_robots == 3 and g.value(np.array(offsets)) == 0.0
    x = np.array([[0.5, 0.0], [-0.5, 0.0], [0.0, 3.0]])                 # the third 1 m too far out
    assert g.value(x) == pytest.approx((9.0 - 4.0) ** 2, rel=1e-15)


def test_normalized_leader_terms_without_pairs_take_one_metre_for_the_pair_distance():
    """normalize_weights divides τ_i by 4 max(d_i², ℓ²), ℓ the mean pair distance, 1 m when there are
    no pairs: a robot on the leader and one at 0.5 m get 1/4, one at 2 m 1/16, all finite."""
    f = C.rigid_body(np.zeros((0, 2)), 1.0, [0.0, 0.5, 2.0], leader_weight=[1.0, 2.0, 1.0], normalize_weights=True)
    np.testing.assert_array_equal(f.leader_weight, [1.0 / 4.0, 2.0 / 4.0, 1.0 / 16.0])


def test_integer_lengths_are_floats_before_they_are_squared():
    """Integer inputs become floats first: squared as int64 they would wrap past 3.04e9 (m or m²)
    into negative numbers. 4e9 m between two robots and from one to the leader (normalized too), and a
    robot 4e9 m² from the leader."""
    far = C.rigid_body([[0, 1]], 4_000_000_000, [0, 4_000_000_000])
    assert far.edge_sq_length.tolist() == [1.6e19] and far.leader_sq_distance.tolist() == [0.0, 1.6e19]
    assert C.rigid_body([[0, 1]], 1, [0, 4_000_000_000], normalize_weights=True).leader_weight.tolist() == [
        1.0 / 4.0, 1.0 / 6.4e19]
    f = C.FormationConstraint(1, leader_weight=1, leader_sq_distance=[4_000_000_000])
    assert f.leader_sq_distance.dtype == float
    assert f.rounding_floor == C.FormationConstraint(1, leader_weight=1.0, leader_sq_distance=[4e9]).rounding_floor


def test_from_offsets_takes_edges_of_any_integer_valued_dtype():
    """Edges read from a file come as floats (numpy.loadtxt): they are the same edges as ints."""
    offsets = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    x = np.array([[0.1, 0.0], [1.3, 0.2], [-0.2, 0.9]])
    as_int = C.from_offsets(offsets, edges=[[0, 1], [1, 2]])
    as_float = C.from_offsets(offsets, edges=np.array([[0.0, 1.0], [1.0, 2.0]]))
    assert as_float.edges.dtype.kind == "i"
    assert as_float.value(x) == as_int.value(x)


@pytest.mark.parametrize("call, message", [
    (lambda: C.from_offsets([[0.0, 0.0], [np.nan, 1.0]]), "offsets must be finite"),
    (lambda: C.rigid_body([[0, 1]], [0.0], [1.0, 1.0], normalize_weights=True), "every pair distance > 0"),
    (lambda: C.FormationConstraint(3, anchor_weight=[1.0, 2.0]), "anchor_weight"),
    (lambda: polygon_offsets(1, 1.0), "^a polygon needs at least 2 robots, got 1$"),
    (lambda: polygon_offsets(3, 0.0), "^side must be > 0, got 0.0$"),
], ids=["offsets_not_finite", "zero_pair_distance", "anchor_weight_length", "polygon_of_one", "polygon_zero_side"])
def test_a_refused_formation_says_what_is_wrong(call, message):
    with pytest.raises(FormationError, match=message):
        call()


@pytest.mark.parametrize("kwargs, message", [
    (dict(num_robots=0), "a formation needs at least one robot, got 0"),
    (dict(edges=[[0, 1], [1, 3]]), "edge index out of range 0..2"),
    (dict(edges=[[0, 1], [-1, 2]]), "edge index out of range 0..2"),
    (dict(edges=[[0, 1], [2, 2], [1, 1]]), "edge (2, 2) joins a robot to itself"),
    (dict(edges=[[0, 1]], edge_weight=[np.inf]), "edge_weight must be finite"),
    (dict(edges=[[0, 1]], edge_weight=1.0, edge_sq_length=[-1e-300]), "edge_sq_length must be ≥ 0"),
    (dict(edges=[[0, 1]], edge_weight=1.0, edge_sq_length=[np.nan]), "edge_sq_length must be finite"),
    (dict(leader_weight=[1.0, -0.5, 1.0]), "leader_weight must be ≥ 0"),
    (dict(leader_weight=1.0, leader_sq_distance=[0.0, -1.0, 0.0]), "leader_sq_distance must be ≥ 0"),
    (dict(leader_sq_distance=[0.0, np.inf, 0.0]), "leader_sq_distance must be finite"),
    (dict(anchor_weight=[0.0, 0.0, -2.0]), "anchor_weight must be ≥ 0"),
    (dict(anchor_weight=[0.0, np.nan, 0.0]), "anchor_weight must be finite"),
    (dict(anchor=[[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]), "anchor must be finite"),
    (dict(anchor_weight=0.0, anchor=[[0.0, 0.0], [0.0, 0.0], [0.0, -np.inf]]), "anchor must be finite"),
    (dict(laplacian_bound=-1e-12), "laplacian_bound must be ≥ 0, got -1e-12"),
    (dict(laplacian_bound=np.nan), "laplacian_bound must be ≥ 0, got nan"),
], ids=["no_robot", "index_m", "index_negative", "first_self_loop", "edge_weight_inf", "edge_length_negative",
        "edge_length_nan", "leader_weight_negative", "leader_distance_negative", "leader_distance_inf",
        "anchor_weight_negative", "anchor_weight_nan", "anchor_nan", "anchor_inf_unweighted",
        "laplacian_negative", "laplacian_nan"])
def test_a_formation_constraint_refuses_each_bad_term_by_name(kwargs, message):
    """The whole message, naming the array and what is wrong with it (m = 3 unless given)."""
    kwargs = {"num_robots": 3, **kwargs}
    with pytest.raises(FormationError) as refused:
        C.FormationConstraint(kwargs.pop("num_robots"), **kwargs)
    assert str(refused.value) == message


def test_a_formation_constraint_takes_the_boundary_values():
    """One robot, the last index, zero weights and lengths, a Laplacian bound of 0 (no edges): accepted."""
    assert C.FormationConstraint(1).num_robots == 1
    f = C.FormationConstraint(3, edges=[[0, 2]], edge_weight=0.0, edge_sq_length=0.0, leader_weight=0.0,
                              leader_sq_distance=0.0, anchor_weight=0.0, laplacian_bound=0.0)
    assert f.live_edges.shape == (0, 2) and f.value(np.ones((3, 2))) == 0.0


def test_the_rounding_floor_is_64_eps_times_the_terms_at_the_origin():
    """rounding_floor = 64 ε (Σ w δ² + Σ τ r² + Σ κ ‖a‖²), each kind of term alone and together, and
    a formation too small for 1 m² of scale; 64 ε · 1e-300 without terms."""
    eps = np.finfo(float).eps
    pair = dict(edges=[[0, 1]], edge_weight=[2.0], edge_sq_length=[0.09])
    leader = dict(leader_weight=[0.5, 1.5], leader_sq_distance=[0.04, 0.16])
    anchor = dict(anchor_weight=[1.0, 0.25], anchor=[[0.1, 0.2], [0.3, 0.4]])
    parts = {"pair": 2.0 * 0.09 ** 2, "leader": 0.5 * 0.04 ** 2 + 1.5 * 0.16 ** 2,
             "anchor": 1.0 * (0.01 + 0.04) + 0.25 * (0.09 + 0.16)}
    for name, terms in (("pair", pair), ("leader", leader), ("anchor", anchor)):
        floor = C.FormationConstraint(2, **terms).rounding_floor
        assert floor == pytest.approx(64 * eps * parts[name], rel=1e-15, abs=0), name   # abs=0: floors are ~1e-16
    together = C.FormationConstraint(2, **pair, **leader, **anchor)
    assert sum(parts.values()) < 1.0
    assert together.rounding_floor == pytest.approx(64 * eps * sum(parts.values()), rel=1e-15, abs=0)
    assert C.FormationConstraint(2).rounding_floor == 64 * eps * 1e-300


def _floor_matrix(f):
    """M = L_c + diag(b) of ``_curvature_floor`` in full: c_e = 8 w_e δ_e, b_i = 8 τ_i r_i + 2 κ_i."""
    i, j = f.edges[:, 0], f.edges[:, 1]
    c = 8.0 * f.edge_weight * f.edge_sq_length
    b = 8.0 * f.leader_weight * f.leader_sq_distance + 2.0 * f.anchor_weight
    M = np.diag(b)
    np.add.at(M, (i, i), c)
    np.add.at(M, (j, j), c)
    np.add.at(M, (i, j), -c)
    np.add.at(M, (j, i), -c)
    return M, c, b


def test_the_curvature_floor_is_never_below_the_largest_eigenvalue_and_within_its_margin_when_exact():
    """Up to 400 robots the floor is the exact λ_max(M) plus a margin of 1e-9 × Gershgorin's bound
    for LAPACK's error: at least λ_max as computed here (to rounding: the margin is 1000 times more),
    and no more than that margin above."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(-3, 3, (30, 2))
    for f in (C.from_offsets(pts, edges=C.nearest_neighbour_graph(pts, 3)), C.paper_triangle(),
              C.polygon_chain([1.0, 1.5], [0.7, 0.9], [0.2, 0.0])):
        M, c, b = _floor_matrix(f)
        largest = np.linalg.eigvalsh(M)[-1]
        gershgorin = np.max(2.0 * np.diag(M) - b)
        # 1e-12: λ_max here and the floor's other bounds (m · c + b on the triangle) are rounded apart
        assert largest * (1 - 1e-12) <= f.curvature_floor <= largest + 1e-9 * gershgorin * (1 + 1e-6)


def test_past_the_exact_spectrum_the_curvature_floor_bounds_the_largest_eigenvalue_with_leader_terms():
    """21 × 21 robots (past 400: no eigvalsh in the constructor) with leader terms: the floor is at
    least λ_max(M) and at most Gershgorin's row sum; the lattice bound 9 · c_max + b_max is one of
    those it may take."""
    f = C.grid(21, 21, 1.0, leader_weight=10.0)
    assert f.num_robots > _EXACT_SPECTRUM_MAX_ROBOTS
    M, c, b = _floor_matrix(f)
    largest = np.linalg.eigvalsh(M)[-1]
    gershgorin = np.max(2.0 * np.diag(M) - b)
    assert largest <= f.curvature_floor <= gershgorin
    assert f.curvature_floor <= 9.0 * c.max() + b.max()


def test_the_curvature_floor_is_the_exact_largest_eigenvalue_on_an_even_ring_too_big_to_diagonalise():
    """Above the robot count whose spectrum is computed exactly, the floor is the best of the
    Gershgorin bound max_i (2 Σ_{e∋i} c_e + b_i) and max c · m + max b. On an even ring with equal
    weights the Gershgorin bound is the exact λ_max of L_c + diag(b) (4c + b, the alternating
    vector's eigenvalue), so the floor must equal it: the curvature of F at target lengths,
    c = 8 w δ per edge and b = 8 τ d² per robot."""
    m = _EXACT_SPECTRUM_MAX_ROBOTS + 2
    edges = [[k, (k + 1) % m] for k in range(m)]
    w, delta, tau, d_sq = 0.75, 1.0, 0.5, 0.25
    f = C.FormationConstraint(m, edges=edges, edge_weight=w, edge_sq_length=delta,
                              leader_weight=tau, leader_sq_distance=d_sq)
    assert f.curvature_floor == pytest.approx(4.0 * 8.0 * w * delta + 8.0 * tau * d_sq, rel=1e-15)


@pytest.mark.parametrize("call, message", [
    (lambda: ReferencePath([np.nan, 0.0], 0.0, [(1.0, 0.0)]), "path start must be finite"),
    (lambda: ReferencePath([0.0, 0.0], np.inf, [(1.0, 0.0)]), "path start must be finite"),
    (lambda: C.straight([np.nan, 0.0], [1.0, 0.0]), "line end points must be finite"),
    (lambda: C.straight([0.0, 0.0], [1.0, np.inf]), "line end points must be finite"),
])
def test_a_path_with_a_non_finite_point_is_refused_naming_it(call, message):
    with pytest.raises(PathError, match=message):
        call()


@pytest.mark.parametrize("start", [[[0.0, 0.0]], [[0.0], [0.0]], (0, 0)])
def test_a_line_takes_its_end_points_in_any_shape_of_two_numbers(start):
    path = C.straight(start, np.array([[3.0, 4.0]]))
    assert path.length == 5.0
    np.testing.assert_allclose(path.frame_at(2.5)[0], [1.5, 2.0], rtol=1e-15)


def test_a_tracker_without_boxes_has_an_empty_box_table_of_five_columns():
    """boxes is documented (B, 5): x, y, length_x, length_y, yaw; with none it is (0, 5), as given []."""
    assert C.Tracker().boxes.shape == (0, 5)
    assert C.Tracker(boxes=[]).boxes.shape == (0, 5)


def test_f_of_float32_positions_is_f_of_their_float64_copy_on_every_path():
    """x̃ is taken in double precision: float32 positions (a learning env's observation) give F, ∇F
    and the curvature bound of their exact float64 copy, on the small, edge and dense paths, with
    leader and anchor terms (float32 squares of differences would lose half the digits)."""
    rng = np.random.default_rng(11)
    small = C.polygon_chain([1.0, 1.2], [0.6, 0.8], [0.5, -0.1])
    edge = C.grid(12, 12, 0.7, leader_weight=0.5)                  # 144 robots, ~550 rows: the edge path
    dense = C.from_offsets(rng.uniform(-3, 3, (30, 2)))            # complete graph of 30: dense
    assert small._small is not None and edge._small is None and edge._dense is None and dense._dense is not None
    for f in (small, edge, dense):
        offsets = f.offsets if f.offsets is not None else np.zeros((f.num_robots, 2))
        x32 = (offsets + rng.normal(0.0, 0.3, offsets.shape) + 100.0).astype(np.float32)
        got, want = f.evaluate(x32), f.evaluate(x32.astype(float))
        assert got.value == want.value
        np.testing.assert_array_equal(got.gradient, want.gradient)
        np.testing.assert_array_equal(got.curvature, want.curvature)


def test_positions_of_another_shape_are_refused_saying_both_shapes():
    f = C.paper_triangle()
    for bad in (np.zeros((2, 2)), np.zeros((3, 3)), np.zeros(6)):
        with pytest.raises(ValueError) as refused:
            f.evaluate(bad)
        assert str(refused.value) == f"positions must have shape (3, 2), got {bad.shape}"
