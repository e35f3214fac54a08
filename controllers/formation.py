"""Formation constraint functions F (Definition II.1) and builders for common shapes.

Every formation here is a sum of three kinds of term over the formation-frame positions
x̃_i (relative to the virtual leader x0):

* pair terms      w_e (‖x̃_i − x̃_j‖² − δ_e)²   over the edges e = (i, j) of a pair graph,
* leader terms    τ_i (‖x̃_i‖² − r_i)²          (distance of robot i to the virtual leader),
* anchor terms    κ_i ‖x̃_i − a_i‖²             (absolute position in the formation frame).

The three forms of the paper are special cases, built by the constructors below:

* ``rigid_body`` — §IV:  F = Σ_i Σ_{j≠i} τ_ij (‖x̃_i − x̃_j‖² − d_ij²)² + Σ_i τ_i (‖x̃_i‖² − d_i²)².
  The double sum visits each unordered pair twice, so an edge carries w_e = 2 τ_ij. Example IV.1
  (each pair once, weight 1) is therefore τ_ij = 1/2, τ_i = 1: see ``paper_triangle``.
* ``polygon_chain`` — §II: F = Σ_{i=2}^m [(‖x_{i−1} − x_i‖² − d_i)² + (‖x_i‖² − r_i)²] + ‖x_1 − a_1‖²
  (d_i, r_i are squared lengths in the paper; the constructor takes lengths and squares them).
* ``absolute_position`` — §II: F = Σ_i ‖x̃_i − a_i‖² (fixes the orientation too).

Everything is vectorized over robots and edges, in one of three ways that give the same sums
(see ``FormationConstraint.evaluate``): a small formation's terms are the rows of one incidence
matrix, so a few matrix products gather and scatter them; a large one runs one pass of numpy
over arrays of edges, with ``np.bincount`` scattering the edge contributions back onto robots;
a graph joining at least a quarter of all pairs (the complete graph) of a few dozen robots or
more is evaluated on dense m × m arrays, where a matrix product does both.

One module of about 700 lines on purpose: the three evaluation paths, the curvature bound the
descent's step size rests on and the constructors all read the same term arrays (edges,
weights, squared distances) and keep the same invariants; the shape builders at the end
(offsets, graphs, realizability) are the constructors' inputs.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


class FormationError(ValueError):
    """A formation that cannot be built: bad sizes, negative weights, unrealizable distances."""


@dataclass(frozen=True)
class FormationEvaluation:
    """F, ∇F and a bound on the curvature of F at one configuration.

    value: F(x̃).
    gradient: (m, 2), row i is ∂F/∂x̃_i.
    curvature: (m,) per-robot curvature bound L_i: |vᵀ ∇²F(x̃) v| ≤ Σ_i L_i ‖v_i‖² for every
        v ∈ R^(m×2). So max_i L_i bounds every |eigenvalue| of the Hessian, and max_i ṡ_i L_i
        those of diag(ṡ) ∇²F (what sizes the coordinator's Euler substeps).
    """

    value: float
    gradient: np.ndarray
    curvature: np.ndarray


class FormationConstraint:
    """F(x̃) = Σ_e w_e (‖x̃_i − x̃_j‖² − δ_e)² + Σ_i τ_i (‖x̃_i‖² − r_i)² + Σ_i κ_i ‖x̃_i − a_i‖².

    Build it with ``rigid_body``, ``absolute_position`` or ``polygon_chain`` (or the shape
    builders ``regular_polygon``, ``line``, ``grid``, ``from_offsets``), which state the paper's
    parameters; this class holds the expanded terms.

    Args:
        num_robots: m.
        edges: (E, 2) int robot indices, i ≠ j.
        edge_weight: (E,) w_e ≥ 0.
        edge_sq_length: (E,) δ_e, squared target distance of each edge, m².
        leader_weight: (m,) τ_i ≥ 0.
        leader_sq_distance: (m,) r_i, squared target distance to the virtual leader, m².
        anchor_weight: (m,) κ_i ≥ 0.
        anchor: (m, 2) a_i, m.
        offsets: (m, 2) one configuration with F = 0, if known (used to place robots at the
            start and to draw the formation); None if the formation was given by distances only.
        laplacian_bound: an upper bound on the largest eigenvalue of the graph Laplacian of
            ``edges`` (unweighted), if known — e.g. 9 for any piece of the triangulated grid.
            It only tightens the curvature bound (see ``evaluate``); None works one out.
    """

    def __init__(
        self,
        num_robots: int,
        *,
        edges=None,
        edge_weight=None,
        edge_sq_length=None,
        leader_weight=None,
        leader_sq_distance=None,
        anchor_weight=None,
        anchor=None,
        offsets=None,
        laplacian_bound: float | None = None,
    ):
        m = int(num_robots)
        if m < 1:
            raise FormationError(f"a formation needs at least one robot, got {m}")
        self.num_robots = m
        self.edges = np.zeros((0, 2), dtype=np.intp) if edges is None else np.asarray(edges, dtype=np.intp).reshape(-1, 2)
        num_edges = len(self.edges)
        self.edge_weight = _vector(edge_weight, num_edges, "edge_weight")
        self.edge_sq_length = _vector(edge_sq_length, num_edges, "edge_sq_length")
        self.leader_weight = _vector(leader_weight, m, "leader_weight")
        self.leader_sq_distance = _vector(leader_sq_distance, m, "leader_sq_distance")
        self.anchor_weight = _vector(anchor_weight, m, "anchor_weight")
        self.anchor = np.zeros((m, 2)) if anchor is None else np.asarray(anchor, dtype=float).reshape(m, 2)
        self.offsets = None if offsets is None else np.asarray(offsets, dtype=float).reshape(m, 2)

        if num_edges and (self.edges.min() < 0 or self.edges.max() >= m):
            raise FormationError(f"edge index out of range 0..{m - 1}")
        if np.any(self.edges[:, 0] == self.edges[:, 1]):
            i = int(self.edges[self.edges[:, 0] == self.edges[:, 1]][0, 0])
            raise FormationError(f"edge ({i}, {i}) joins a robot to itself")
        for name in ("edge_weight", "leader_weight", "anchor_weight", "edge_sq_length", "leader_sq_distance"):
            values = getattr(self, name)
            if not np.all(np.isfinite(values)):
                raise FormationError(f"{name} must be finite")
            if np.any(values < 0):
                raise FormationError(f"{name} must be ≥ 0")
        if not np.all(np.isfinite(self.anchor)):
            raise FormationError("anchor must be finite")

        if laplacian_bound is not None and not laplacian_bound >= 0:
            raise FormationError(f"laplacian_bound must be ≥ 0, got {laplacian_bound}")

        # Drop zero-weight terms once, so the per-step evaluation only touches live terms.
        live = self.edge_weight > 0
        self._edges = self.edges[live]
        self._w = self.edge_weight[live]
        self._delta = self.edge_sq_length[live]
        self._i = self._edges[:, 0]
        self._j = self._edges[:, 1]
        self._w4 = 4.0 * self._w
        self._tau4 = 4.0 * self.leader_weight
        self._kappa2 = 2.0 * self.anchor_weight
        self._has_leader = bool(np.any(self.leader_weight > 0))
        self._has_anchor = bool(np.any(self.anchor_weight > 0))
        self._dense = _dense_pair_terms(m, self._i, self._j, self._w4, self._delta)
        self._small = None if self._dense is not None else _small_terms(
            m, self._i, self._j, self._w4, self._delta, self._tau4, self.leader_sq_distance)
        # The curvature of F at target lengths, the constant part of every curvature bound.
        self.curvature_floor = _curvature_floor(
            m, self._i, self._j, 8.0 * self._w * self._delta,
            8.0 * self.leader_weight * self.leader_sq_distance + self._kappa2, laplacian_bound,
        )
        scale = float(self._w @ (self._delta * self._delta)
                      + self.leader_weight @ (self.leader_sq_distance ** 2)
                      + self.anchor_weight @ np.sum(self.anchor * self.anchor, axis=1))
        self._rounding_floor = 64.0 * np.finfo(float).eps * max(scale, 1e-300)

    # -- evaluation -----------------------------------------------------------------------

    def value(self, x: np.ndarray) -> float:
        """F(x̃) for x̃ of shape (m, 2)."""
        return self.evaluate(x).value

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """∇F(x̃), shape (m, 2)."""
        return self.evaluate(x).gradient

    def evaluate(self, x: np.ndarray) -> FormationEvaluation:
        """F, ∇F and a per-robot curvature bound, sharing the intermediate sums.

        Gradient terms: ∂/∂x̃_i of w (‖r‖² − δ)² with r = x̃_i − x̃_j is 4 w (‖r‖² − δ) r (and the
        negative for x̃_j); of τ (‖x̃‖² − r)² it is 4 τ (‖x̃‖² − r) x̃; of κ‖x̃ − a‖² it is 2κ(x̃ − a).

        Curvature: the Hessian is Σ_e B_eᵀ A_e B_e + blockdiag(B_i), where B_e v = v_i − v_j,
        A_e = w [4 (‖r‖² − δ) I + 8 r rᵀ] and B_i = τ_i [4 (‖x̃_i‖² − r_i) I + 8 x̃_i x̃_iᵀ] + 2κ_i I.
        Their norms split into a constant, the value at the target length, and a stretch term:
        ‖A_e‖ = 8 w δ + 3 (4 w (‖r‖² − δ))⁺ exactly, and ‖B_i‖ ≤ b_i + 3 (4 τ_i (‖x̃_i‖² − r_i))⁺
        with b_i = 8 τ_i r_i + 2κ_i (the eigenvalues of A_e are 4w(‖r‖² − δ) and 4w(3‖r‖² − δ)).
        So, using ‖v_i − v_j‖² ≤ 2‖v_i‖² + 2‖v_j‖² on the stretch terms only,

            |vᵀ ∇²F v| ≤ μ ‖v‖² + Σ_i ‖v_i‖² · 3 [2 Σ_{e∋i} (4 w_e (‖r_e‖² − δ_e))⁺ + (4 τ_i (‖x̃_i‖² − r_i))⁺],

        where μ = ``curvature_floor`` bounds the largest eigenvalue of L_c + diag(b), L_c the graph
        Laplacian with edge weights c_e = 8 w_e δ_e. The bracket is the returned L_i − μ. Only
        stretched terms add to μ; near its shape a formation's bound is then from about half
        (complete graph) to three quarters (sparse graphs) of the Gershgorin row sum, which
        counts every edge twice, once on and once off the diagonal.

        Args:
            x: (m, 2) formation-frame positions x̃.
        """
        m = self.num_robots
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (m, 2):
            raise ValueError(f"positions must have shape ({m}, 2), got {x.shape}")
        if self._small is not None:
            value, gradient, stretch = self._small_terms(x)
            if self._has_anchor:
                value += self._anchor_terms(x, gradient)
            stretch += self.curvature_floor
            return FormationEvaluation(value, gradient, stretch)
        value = 0.0
        if self._has_leader:
            px, py = x[:, 0], x[:, 1]
            res_l = px * px + py * py - self.leader_sq_distance
            coef_l = self._tau4 * res_l                       # 4 τ_i (‖x̃_i‖² − r_i)
            value += 0.25 * _dot(coef_l, res_l)
            gradient = x * coef_l[:, None]
            stretch = np.maximum(coef_l, 0.0)
        else:
            gradient = np.zeros((m, 2))
            stretch = np.zeros(m)
        if self._has_anchor:
            value += self._anchor_terms(x, gradient)
        if len(self._i):
            pair = self._dense_pairs if self._dense is not None else self._edge_pairs
            value += pair(x, gradient, stretch)
        stretch *= 3.0
        stretch += self.curvature_floor
        return FormationEvaluation(value, gradient, stretch)

    def _anchor_terms(self, x, gradient) -> float:
        """Anchor terms: adds their gradient in place, returns their part of F."""
        d = x - self.anchor
        gradient += self._kappa2[:, None] * d
        return _dot(self.anchor_weight, d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])

    def _small_terms(self, x):
        """Pair and leader terms of a small formation as rows of one incidence matrix.

        A leader term is a pair term with the leader at x̃ = 0: a row with +1 for robot i
        alone. Then r = B x̃ holds every x̃_i − x̃_j and x̃_i, ∇F = Bᵀ (c ⊙ r) and the stretch
        sum is one more product — a handful of numpy calls in all, where the edge path's
        gathers and scatters take dozens (what a small formation's time goes on). A robot at
        an infinite position makes every row NaN here (0 · inf), where the edge path keeps
        the others finite; F is not finite either way.
        Returns (F, ∇F, 3 × the stretch bracket of ``evaluate``).
        """
        incidence, incidence_t, stretch_t, w4, delta = self._small
        r = incidence @ x
        rx, ry = r[:, 0], r[:, 1]
        res = rx * rx + ry * ry - delta
        coef = w4 * res
        value = 0.25 * float(coef @ res)   # few terms: BLAS does not split this across threads
        gradient = incidence_t @ (coef[:, None] * r)
        stretch = stretch_t @ np.maximum(coef, 0.0)
        return value, gradient, stretch

    def _edge_pairs(self, x, gradient, stretch) -> float:
        """Pair terms over the edge list; adds ∇F and 2 Σ_{e∋i} (4 w_e res_e)⁺ in place, returns F."""
        m, i, j = self.num_robots, self._i, self._j
        px, py = x[:, 0].copy(), x[:, 1].copy()   # contiguous: gathers are several times faster
        rx = px[i] - px[j]
        ry = py[i] - py[j]
        res = rx * rx + ry * ry - self._delta
        coef = self._w4 * res                             # 4 w_e (‖r_e‖² − δ_e)
        value = 0.25 * _dot(coef, res)
        fx, fy = coef * rx, coef * ry
        gradient[:, 0] += np.bincount(i, fx, m) - np.bincount(j, fx, m)
        gradient[:, 1] += np.bincount(i, fy, m) - np.bincount(j, fy, m)
        pos = np.maximum(coef, 0.0)
        stretch += 2.0 * (np.bincount(i, pos, m) + np.bincount(j, pos, m))
        return value

    def _dense_pairs(self, x, gradient, stretch) -> float:
        """Pair terms on m × m arrays (each pair twice); same sums as ``_edge_pairs``.

        ‖x̃_i − x̃_j‖² = ‖y_i‖² + ‖y_j‖² − 2 y_i·y_j with y = x̃ − centroid, all pairs in one matrix
        product, and Σ_j C_ij (x̃_i − x̃_j) = (Σ_j C_ij) y_i − (C y)_i in another: no gathers or
        scatters. Rounding is then relative to the formation's radius² rather than to each δ_e
        (about 1e-14 relative for a 10 × 10 grid), still far below the rounding floor of F.
        """
        w4, delta = self._dense
        m = self.num_robots
        y = x - np.einsum("ij->j", x) / m
        lhs = np.empty((m, 4))                            # rows [y_i, ‖y_i‖², 1]
        lhs[:, :2] = y
        lhs[:, 2] = y[:, 0] * y[:, 0] + y[:, 1] * y[:, 1]
        lhs[:, 3] = 1.0
        rhs = np.empty((4, m))                            # columns [−2 y_j, 1, ‖y_j‖²]
        rhs[:2] = -2.0 * y.T
        rhs[2] = 1.0
        rhs[3] = lhs[:, 2]
        res = lhs @ rhs          # the only BLAS calls: worth it even threaded, see ``_dot``
        res -= delta
        coef = w4 * res                                   # C_ij = 4 w_ij (‖r_ij‖² − δ_ij)
        value = 0.125 * float(np.einsum("ij,ij->", coef, res))   # each pair appears twice
        sums = coef @ lhs                                 # [C y, C ‖y‖², Σ_j C_ij]
        gradient += sums[:, 3:4] * y - sums[:, :2]
        np.maximum(coef, 0.0, out=res)
        stretch += 2.0 * np.einsum("ij->i", res)
        return value

    @property
    def rounding_floor(self) -> float:
        """Size of F's floating-point rounding at F ≈ 0: values below it are noise.

        64 ε · (Σ_e w_e δ_e² + Σ_i τ_i r_i² + Σ_i κ_i ‖a_i‖²), F's terms at x̃ = 0 (64 ε · 1e-300
        for a formation without terms)."""
        return self._rounding_floor

    # -- geometry -------------------------------------------------------------------------

    def shape_error(self, positions: np.ndarray) -> float:
        """max over formation edges of | ‖x_i − x_j‖ − d_ij | for actual positions, m.

        Zero-weight edges are ignored; a formation without edges has shape error 0.
        """
        if not len(self._i):
            return 0.0
        rel = np.asarray(positions, dtype=float)[self._i] - np.asarray(positions, dtype=float)[self._j]
        return float(np.max(np.abs(np.hypot(rel[:, 0], rel[:, 1]) - np.sqrt(self._delta))))

    @property
    def live_edges(self) -> np.ndarray:
        """(E', 2) the edges with positive weight (what F actually constrains)."""
        return self._edges


def _vector(values, size: int, name: str) -> np.ndarray:
    if values is None:
        return np.zeros(size)
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    if arr.shape != (size,):
        raise FormationError(f"{name} must have {size} entries, got shape {arr.shape}")
    return arr.copy()


# Dense pair evaluation pays off once a quarter of all ordered pairs are edges and m is past
# a couple of dozen (below, its fixed cost dominates); its m × m temporaries cap it at a few
# thousand robots.
_DENSE_MIN_FILL = 0.25
_DENSE_MIN_ROBOTS = 24
_DENSE_MAX_ROBOTS = 2048
# Largest m whose curvature floor is computed from the exact spectrum (an O(m³) eigvalsh).
_EXACT_SPECTRUM_MAX_ROBOTS = 400


def _dot(a, b) -> float:
    """Σ_k a_k b_k in numpy's own loop, not BLAS: OpenBLAS splits a long ddot across threads,
    and on a busy machine the caller then waits milliseconds for a helper thread to be
    scheduled — for a sum that takes microseconds (measured: median 5 µs, worst 8 ms for
    30 000 terms; einsum: 14 µs, worst 0.1 ms)."""
    return float(np.einsum("i,i->", a, b))


def _dense_pair_terms(m: int, i, j, w4, delta):
    """(4w, δ) as symmetric m × m arrays if the pair graph is dense and simple, else None."""
    if not len(i) or not _DENSE_MIN_ROBOTS <= m <= _DENSE_MAX_ROBOTS or 2 * len(i) < _DENSE_MIN_FILL * m * m:
        return None
    key = np.minimum(i, j) * m + np.maximum(i, j)
    if len(np.unique(key)) != len(key):   # a pair listed twice: two terms, one matrix entry
        return None
    w4_dense = np.zeros((m, m))
    delta_dense = np.zeros((m, m))
    w4_dense[i, j] = w4_dense[j, i] = w4
    delta_dense[i, j] = delta_dense[j, i] = delta
    return w4_dense, delta_dense


# The incidence-matrix evaluation of small formations (``FormationConstraint._small_terms``)
# does O(terms × m) work in a few numpy calls; the edge path does O(terms) in dozens. Measured
# per evaluation: 10 µs against 20 µs at m = 3, equal at about 36 000 entries (a 10 × 10 grid).
_SMALL_MAX_ENTRIES = 16384


def _small_terms(m: int, i, j, w4, delta, tau4, leader_sq_distance):
    """(B, Bᵀ, 3 Sᵀ, 4w, δ) over the rows [pair terms; leader terms] if they are few, else None.

    B has +1 at i and −1 at j in a pair row, +1 at i in robot i's leader row; S, the stretch
    weights of ``evaluate``'s curvature bound, has 2 at i and at j in a pair row and 1 at i
    in a leader row.
    """
    leaders = np.flatnonzero(tau4 > 0)
    rows = len(i) + len(leaders)
    if not rows or rows * m > _SMALL_MAX_ENTRIES:
        return None
    pair_rows = np.arange(len(i))
    leader_rows = len(i) + np.arange(len(leaders))
    incidence = np.zeros((rows, m))
    stretch = np.zeros((rows, m))
    np.add.at(incidence, (pair_rows, i), 1.0)
    np.add.at(incidence, (pair_rows, j), -1.0)
    incidence[leader_rows, leaders] = 1.0
    np.add.at(stretch, (pair_rows, i), 2.0)
    np.add.at(stretch, (pair_rows, j), 2.0)
    stretch[leader_rows, leaders] = 1.0
    return (incidence, np.ascontiguousarray(incidence.T), np.ascontiguousarray(3.0 * stretch.T),
            np.concatenate([w4, tau4[leaders]]), np.concatenate([delta, leader_sq_distance[leaders]]))


def _curvature_floor(m: int, i, j, c, b, laplacian_bound) -> float:
    """An upper bound on the largest eigenvalue of M = L_c + diag(b), L_c = Σ_e c_e (e_i − e_j)(e_i − e_j)ᵀ.

    The smallest of: the Gershgorin bound max_i (2 Σ_{e∋i} c_e + b_i); max c · λ_max(L) + max b
    for any known bound on the unweighted Laplacian's λ_max (``laplacian_bound``; m for a simple
    graph, since L ⪯ m I − 11ᵀ); and, for small m, the exact eigenvalue plus a margin far above
    LAPACK's error (≤ O(m ε ‖M‖)). c, b ≥ 0, so M is positive semidefinite.
    """
    if not m:
        return 0.0
    row = np.bincount(i, c, m) + np.bincount(j, c, m)
    gershgorin = float(np.max(2.0 * row + b))
    bounds = [gershgorin]
    c_max = float(np.max(c)) if len(c) else 0.0
    b_max = float(np.max(b))
    if laplacian_bound is not None:
        bounds.append(c_max * float(laplacian_bound) + b_max)
    key = np.minimum(i, j) * m + np.maximum(i, j)
    if len(np.unique(key)) == len(key):
        bounds.append(c_max * m + b_max)
    if m <= _EXACT_SPECTRUM_MAX_ROBOTS:
        M = np.diag(row + b)
        np.add.at(M, (i, j), -c)
        np.add.at(M, (j, i), -c)
        bounds.append(float(np.linalg.eigvalsh(M)[-1]) + 1e-9 * gershgorin)
    return min(bounds)


# -- the paper's three forms ------------------------------------------------------------------


def rigid_body(
    edges,
    pair_distance,
    leader_distance,
    *,
    pair_weight=1.0,
    leader_weight=1.0,
    num_robots: int | None = None,
    offsets=None,
    normalize_weights: bool = False,
    laplacian_bound: float | None = None,
) -> FormationConstraint:
    """The rigid-body formation of §IV over a pair graph.

    F = Σ_i Σ_{j≠i} τ_ij (‖x̃_i − x̃_j‖² − d_ij²)² + Σ_i τ_i (‖x̃_i‖² − d_i²)², where the double
    sum runs over the given unordered edges in both directions (τ_ij = τ_ji) and τ_ij = 0 for
    pairs not in the graph.

    Args:
        edges: (E, 2) unordered robot pairs (i, j).
        pair_distance: (E,) or scalar d_ij, m.
        leader_distance: (m,) or scalar d_i, m.
        pair_weight: (E,) or scalar τ_ij ≥ 0.
        leader_weight: (m,) or scalar τ_i ≥ 0.
        num_robots: m (default: 1 + the largest index in ``edges``).
        offsets: (m, 2) a configuration realizing the distances, if known.
        normalize_weights: divide τ_ij by 4 d_ij² and τ_i by 4 max(d_i², ℓ²) (ℓ the mean pair
            distance, 1 m without pairs: a robot at or near the leader is not weighted up). Near the formation (‖r‖² − d²)² ≈ 4 d² e² for a
            distance error e, so each term then reads as e² in m² whatever the formation's
            size — and the flow's stiffness no longer grows with d², which keeps large
            formations integrable with few substeps.
        laplacian_bound: a known bound on the pair graph's Laplacian spectrum, see
            ``FormationConstraint``.
    """
    edges = np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    m = int(num_robots) if num_robots is not None else (int(edges.max()) + 1 if len(edges) else len(np.atleast_1d(leader_distance)))
    d = np.broadcast_to(np.asarray(pair_distance, dtype=float), (len(edges),))
    tau = np.broadcast_to(np.asarray(pair_weight, dtype=float), (len(edges),))
    d_leader = np.broadcast_to(np.asarray(leader_distance, dtype=float), (m,))
    if normalize_weights:
        if np.any(d <= 0):
            raise FormationError("normalize_weights needs every pair distance > 0")
        mean_pair = float(np.mean(d)) if len(d) else 1.0
        tau = tau / (4.0 * d * d)
        leader_weight = np.broadcast_to(np.asarray(leader_weight, dtype=float), (m,)) / (
            4.0 * np.maximum(d_leader * d_leader, mean_pair * mean_pair))
    return FormationConstraint(
        m,
        edges=edges,
        edge_weight=2.0 * tau,
        edge_sq_length=d * d,
        leader_weight=leader_weight,
        leader_sq_distance=d_leader * d_leader,
        offsets=offsets,
        laplacian_bound=laplacian_bound,
    )


def absolute_position(anchor) -> FormationConstraint:
    """F = Σ_i ‖x̃_i − a_i‖² (§II): every robot pinned to its offset a_i in the formation frame."""
    anchor = np.asarray(anchor, dtype=float).reshape(-1, 2)
    return FormationConstraint(len(anchor), anchor_weight=1.0, anchor=anchor, offsets=anchor)


def polygon_chain(link_length, leader_distance, anchor_1) -> FormationConstraint:
    """F = Σ_{i=2}^m [(‖x̃_{i−1} − x̃_i‖² − d_i)² + (‖x̃_i‖² − r_i)²] + ‖x̃_1 − a_1‖² (§II).

    Args:
        link_length: (m − 1,) √d_i for i = 2..m, m.
        leader_distance: (m − 1,) √r_i for i = 2..m, m.
        anchor_1: (2,) a_1, the fixed formation-frame position of robot 1.
    """
    links = np.atleast_1d(np.asarray(link_length, dtype=float))
    radii = np.atleast_1d(np.asarray(leader_distance, dtype=float))
    if links.shape != radii.shape:
        raise FormationError("link_length and leader_distance need one entry per robot 2..m")
    m = len(links) + 1
    edges = np.column_stack([np.arange(m - 1), np.arange(1, m)])
    leader_w = np.ones(m)
    leader_w[0] = 0.0
    anchor_w = np.zeros(m)
    anchor_w[0] = 1.0
    anchor = np.zeros((m, 2))
    anchor[0] = np.asarray(anchor_1, dtype=float)
    return FormationConstraint(
        m,
        edges=edges,
        edge_weight=1.0,
        edge_sq_length=links * links,
        leader_weight=leader_w,
        leader_sq_distance=np.concatenate([[0.0], radii * radii]),
        anchor_weight=anchor_w,
        anchor=anchor,
    )


# -- shape builders ---------------------------------------------------------------------------


def complete_graph(m: int) -> np.ndarray:
    """(m(m−1)/2, 2) every unordered pair."""
    i, j = np.triu_indices(int(m), k=1)
    return np.column_stack([i, j]).astype(np.intp)


def nearest_neighbour_graph(points, k: int = 6) -> np.ndarray:
    """Unordered edges joining each point to its k nearest neighbours (union, deduplicated).

    Computed in row blocks so memory stays O(block · m) for m in the tens of thousands.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    m = len(pts)
    k = min(int(k), m - 1)
    if k <= 0:
        return np.zeros((0, 2), dtype=np.intp)
    block = max(1, 4_000_000 // max(m, 1))
    pairs = []
    for start in range(0, m, block):
        chunk = pts[start:start + block]
        d2 = ((chunk[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
        d2[np.arange(len(chunk)), np.arange(start, start + len(chunk))] = np.inf
        nearest = np.argpartition(d2, k - 1, axis=1)[:, :k]
        rows = np.repeat(np.arange(start, start + len(chunk)), k)
        pairs.append(np.column_stack([rows, nearest.ravel()]))
    pairs = np.sort(np.concatenate(pairs), axis=1)
    return np.unique(pairs, axis=0).astype(np.intp)


def from_offsets(
    offsets,
    *,
    edges=None,
    pair_weight=1.0,
    leader_weight=1.0,
    normalize_weights: bool = False,
    laplacian_bound: float | None = None,
) -> FormationConstraint:
    """Rigid-body formation whose d_ij and d_i are read off explicit offsets a_i.

    The virtual leader sits at the origin of the offsets' frame (put it at the centroid for a
    formation that is centred on the path). ``edges`` defaults to the complete graph.
    """
    a = np.asarray(offsets, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(a)):
        raise FormationError("offsets must be finite")
    m = len(a)
    edges = complete_graph(m) if edges is None else np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    rel = a[edges[:, 0]] - a[edges[:, 1]]
    d = np.hypot(rel[:, 0], rel[:, 1])
    if np.any(d <= 0):
        i, j = edges[np.argmax(d <= 0)]
        raise FormationError(f"robots {i} and {j} have the same offset")
    return rigid_body(
        edges, d, np.hypot(a[:, 0], a[:, 1]),
        pair_weight=pair_weight, leader_weight=leader_weight, num_robots=m, offsets=a,
        normalize_weights=normalize_weights, laplacian_bound=laplacian_bound,
    )


def polygon_offsets(m: int, side: float) -> np.ndarray:
    """Vertices of a regular m-gon of side ``side`` (m), centred on the origin, vertex 0 ahead (+x)."""
    m = int(m)
    if m < 2:
        raise FormationError(f"a polygon needs at least 2 robots, got {m}")
    if not side > 0:
        raise FormationError(f"side must be > 0, got {side}")
    radius = side / (2.0 * np.sin(np.pi / m))
    angle = 2.0 * np.pi * np.arange(m) / m
    return radius * np.column_stack([np.cos(angle), np.sin(angle)])


def line_offsets(m: int, spacing: float, *, axis: str = "lateral") -> np.ndarray:
    """m robots on a line through the origin, ``spacing`` m apart, across (lateral) or along the path."""
    if not spacing > 0:
        raise FormationError(f"spacing must be > 0, got {spacing}")
    s = (np.arange(int(m)) - 0.5 * (int(m) - 1)) * spacing
    zero = np.zeros_like(s)
    return np.column_stack([zero, s]) if axis == "lateral" else np.column_stack([s, zero])


def grid_offsets(rows: int, cols: int, spacing: float) -> np.ndarray:
    """rows × cols robots on a square grid, ``spacing`` m apart, centred on the origin; row-major."""
    if not spacing > 0:
        raise FormationError(f"spacing must be > 0, got {spacing}")
    r, c = np.meshgrid(np.arange(int(rows)), np.arange(int(cols)), indexing="ij")
    x = (r.ravel() - 0.5 * (rows - 1)) * spacing
    y = (c.ravel() - 0.5 * (cols - 1)) * spacing
    return np.column_stack([-x, y])


def grid_edges(rows: int, cols: int) -> np.ndarray:
    """Triangulated grid: horizontal, vertical and one diagonal per cell (≈ 6 neighbours, rigid)."""
    idx = np.arange(int(rows) * int(cols)).reshape(int(rows), int(cols))
    right = np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()])
    down = np.column_stack([idx[:-1, :].ravel(), idx[1:, :].ravel()])
    diag = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()])
    return np.concatenate([right, down, diag]).astype(np.intp)


def regular_polygon(m: int, side: float, *, pair_weight=1.0, leader_weight=1.0) -> FormationConstraint:
    """Regular m-gon of side L on the complete graph, the virtual leader at its centre."""
    return from_offsets(polygon_offsets(m, side), pair_weight=pair_weight, leader_weight=leader_weight)


def line(m: int, spacing: float, *, axis: str = "lateral", pair_weight=1.0, leader_weight=1.0) -> FormationConstraint:
    """Robots in a line centred on the virtual leader (complete graph: collinear but rigid)."""
    return from_offsets(line_offsets(m, spacing, axis=axis), pair_weight=pair_weight, leader_weight=leader_weight)


def grid(rows: int, cols: int, spacing: float, *, pair_weight=1.0, leader_weight=1.0,
         normalize_weights: bool = False) -> FormationConstraint:
    """rows × cols grid on the triangulated neighbour graph (about 6 neighbours per robot).

    The graph is a piece of the triangular lattice, whose Laplacian spectrum is [0, 9]
    (6 − 2 (cos θ1 + cos θ2 + cos(θ1 + θ2)) ≤ 9), and vᵀ L v of a subgraph never exceeds the
    lattice's: that bound tightens the curvature bound for grids too large for an exact one.
    """
    return from_offsets(
        grid_offsets(rows, cols, spacing), edges=grid_edges(rows, cols),
        pair_weight=pair_weight, leader_weight=leader_weight, normalize_weights=normalize_weights,
        laplacian_bound=9.0,
    )


def paper_triangle() -> FormationConstraint:
    """Example IV.1 exactly: unit equilateral triangle, d_i² = 1/3, every term with weight 1."""
    return from_offsets(polygon_offsets(3, 1.0), pair_weight=0.5, leader_weight=1.0)


# -- realizability ----------------------------------------------------------------------------


def check_realizable(num_robots: int, edges, pair_distance, leader_distance=None, *, tol: float = 1e-6) -> np.ndarray:
    """Check that distances describe a planar configuration, and return one (m, 2) realization.

    The virtual leader is treated as point 0 of an (m + 1)-point set when ``leader_distance``
    is given. Every triangle of known distances must satisfy the triangle inequality (the
    offending pair is named); when every pair is known, the classical-MDS Gram matrix must also
    be positive semidefinite of rank ≤ 2 (distances that are Euclidean but need a third
    dimension are refused). Missing pairs are not tested beyond their triangles.

    Raises:
        FormationError naming the offending pair.
    """
    m = int(num_robots)
    edges = np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    d = np.broadcast_to(np.asarray(pair_distance, dtype=float), (len(edges),))
    names = [f"robot {i}" for i in range(m)]
    n = m
    D = np.full((m + 1, m + 1), np.nan)
    np.fill_diagonal(D, 0.0)
    for (i, j), dij in zip(edges, d):
        if not np.isfinite(dij) or dij <= 0:
            raise FormationError(f"distance of pair ({i}, {j}) must be a finite number > 0, got {dij}")
        if np.isfinite(D[i, j]) and abs(D[i, j] - dij) > tol:
            raise FormationError(f"pair ({i}, {j}) is given two different distances")
        D[i, j] = D[j, i] = dij
    if leader_distance is not None:
        dl = np.broadcast_to(np.asarray(leader_distance, dtype=float), (m,))
        if np.any(~np.isfinite(dl)) or np.any(dl < 0):
            raise FormationError("leader distances must be finite and ≥ 0")
        D[m, :m] = D[:m, m] = dl
        names.append("the virtual leader")
        n = m + 1
    D = D[:n, :n]

    known = np.isfinite(D)
    for a, b, c in itertools.combinations(range(n), 3):
        if known[a, b] and known[b, c] and known[a, c]:
            sides = {(a, b): D[a, b], (b, c): D[b, c], (a, c): D[a, c]}
            for (p, q), length in sides.items():
                others = sum(v for k, v in sides.items() if k != (p, q))
                if length > others + tol * max(1.0, length):
                    r = ({a, b, c} - {p, q}).pop()
                    raise FormationError(
                        f"distance of {names[p]}–{names[q]} ({length:g} m) is longer than the path "
                        f"through {names[r]} ({others:g} m): triangle inequality fails"
                    )
    if not known.all():
        return None
    # Classical MDS: B = −½ J D² J must be PSD with rank ≤ 2 for a planar realization.
    J = np.eye(n) - np.ones((n, n)) / n
    B = -0.5 * J @ (D * D) @ J
    eigval, eigvec = np.linalg.eigh(B)
    scale = max(1.0, float(np.max(D)) ** 2)
    order = np.argsort(eigval)[::-1]
    eigval, eigvec = eigval[order], eigvec[:, order]
    if eigval[-1] < -tol * scale * n or (n > 3 and eigval[2] > tol * scale * n):
        coords = eigvec[:, :2] * np.sqrt(np.maximum(eigval[:2], 0.0))
        err = np.abs(np.linalg.norm(coords[:, None] - coords[None], axis=2) - D)
        p, q = np.unravel_index(np.argmax(err), err.shape)
        raise FormationError(
            f"distances are not realizable in the plane: the best planar fit misses "
            f"{names[p]}–{names[q]} by {err[p, q]:.3g} m"
        )
    coords = eigvec[:, :2] * np.sqrt(np.maximum(eigval[:2], 0.0))
    if leader_distance is not None:
        coords = coords[:m] - coords[m]
    return coords
