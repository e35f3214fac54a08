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
