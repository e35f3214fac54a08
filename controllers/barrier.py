"""Safety barrier certificates: a minimally invasive filter on any tracker's (v, ω) commands.

After Wang, Ames & Egerstedt, "Safety barrier certificates for collisions-free multirobot
systems", IEEE T-RO 33(3), 2017: every safety condition is a barrier h(x) ≥ 0, and the filter
picks the command closest to the nominal one such that ḣ ≥ −γ h for every barrier, one
quadratic program (QP) per control step over all robots.

**Unicycles through a look-ahead point.** The unicycle's centre x has ẋ = v (cos φ, sin φ): ω
does not appear, so a barrier on centre positions can only slow a robot down, never steer
it (relative degree 2 in ω). The point p = x + l (cos φ, sin φ) a distance l = ``look_ahead``
ahead of the centre has

    ṗ = J(φ) u,   J(φ) = [[cos φ, −l sin φ], [sin φ, l cos φ]],   u = (v, ω),

invertible for l > 0 (the near-identity diffeomorphism the paper and the Robotarium use), so
every barrier below is linear in both v and ω and the QP can steer round a neighbour instead
of stopping. The price: ‖x_i − x_j‖ ≥ ‖p_i − p_j‖ − 2l, so the look-ahead points are kept
2l further apart than the centres must be (l per robot off obstacles). The objective
‖ṗ − ṗ_nominal‖² = Σ Δv² + l² Δω² is the QP's metric (``correction`` is its square root, m/s).

**Barriers** (all in metres; ``gap`` = distance − required distance):

* pairs: h_ij = ‖p_i − p_j‖ − D,  D = 2 r + margin + 2 l + 2 ε, only for pairs whose look-ahead
  points are within ``sensing_radius`` (found by a cell grid kept as a Verlet list, so the work is
  O(m) + pairs, and the grid search runs only every few steps);
* obstacles and the arena: h_ik = s_k(p_i) − (r + margin + l + ε), s_k the distance from p_i
  to obstacle k's surface, through ``clearance`` functions that return (distance, outward unit
  normal at the nearest point) — a disc's is here, any convex shape's fits (issue 15's boxes);
* velocity limits |v| ≤ v_max, |ω| ≤ ω_max as bounds.

The condition used is n·ṗ ≥ −γ h (n the barrier's unit gradient: closing speed at most γ times
the gap), with γ ≤ 1/dt. **Why that holds over a whole control step, not just at its start**
(zero-order hold, exact unicycle motion): each distance is convex in p, so h(p + dt ṗ) ≥
h + dt n·ṗ ≥ (1 − γ dt) h ≥ 0; the true look-ahead point moves on an arc, at most
ε = ½ s_max ω_max dt² off the straight line (its speed s ≤ s_max = √(v_max² + l² ω_max²)
turns at rate ω), and ε per robot is already in D. A pair outside the sensing radius cannot
close to D within one step, because the radius must be at least D + 2 s_max dt. So from a
configuration with every h ≥ 0, the filtered commands keep every centre pair at least
2r + margin apart and every centre margin off every obstacle after the step, on the
kinematic plant; on PyBullet the robots follow their commands only approximately and
``margin`` is what absorbs the difference.

**Sparsity, cost.** Robots whose rows are all slack at the nominal commands keep them: the QP
is separable over the connected components of the graph of pair rows, and a component
whose rows all hold at the nominal command has the nominal command as its optimum. When
every row is slack the filter returns its input arrays themselves (bitwise the nominal) without
building a QP; otherwise one QP over the components that hold a violated row, warm-started
from the previous step's solution and multipliers (matched by robot and by barrier). The
step's headings, look-ahead points and Verlet pairs are computed once (``_geometry``) and
shared by the quick all-slack check and the rows; after a step that solved a QP the quick check
is skipped (the rows decide, with the same answer).

**Every pair is guarded**, formation pairs included: a formation whose slots are closer than the
barrier distance cannot be held by this filter (it would push the pair apart for good), so such
formations are for the validation to refuse, not for the filter to exempt.

**A start inside the barrier distance recovers.** A row whose h < 0 (a pair or an obstacle
already closer than its barrier distance: a bad start, a physics contact) asks n·ṗ ≥ −γh > 0,
that is separation at γ|h|. Standing still does not meet it and the limits may not allow it
(a robot hemmed in on every side), so these rows, and only these, are *soft*: each gets a slack
s ≥ 0, n·ṗ + s ≥ −γh, priced at ``RECOVERY_WEIGHT`` s² in the objective. Where the asked rate is
within the limits the slack is ~0 (at most the row's multiplier over the weight, about 1e-4 m/s)
and the pair separates at γ|h|; where it is not, the pair separates as fast as the limits and the
hard rows allow. Rows with h ≥ 0 stay hard, and standing still meets every one of them, so the QP
always has a solution.

**Infeasible** therefore means only that no solver returned a usable answer: an answer is
checked against the rows themselves (residuals within ``_ACCEPT``); a rejected one is solved
again by a second solver (OSQP ↔ Clarabel; DAQP → OSQP); a second rejected but finite answer is
*repaired* — scaled towards standing still, u ← t u with the largest t ∈ [0, 1] meeting every
hard row (the rows are linear and u = 0 meets them), which keeps every barrier with h ≥ 0. Only
when no solver gave a finite answer do the robots of that QP brake to v = ω = 0 (the one command
that lowers no barrier) and the result says ``infeasible``.

**Obstacles**: discs, oriented boxes (walls, doorways, crates: ``controllers.geometry``'s
(x, y, length_x, length_y, yaw) rows, the scenario's and the planner's box obstacles) through the
signed distance to the box (convex: the one-step argument holds), the arena, and **failed
robots**: ``set_failed(mask)`` (``controllers.protocols.SafetyFilter``) marks robots that will not
move again; a pair row with one failed end becomes a row of the other robot alone against a
fixed point (the failed robot's command is not in the QP), rows between two failed robots and a
failed robot's own obstacle rows are dropped.

**Deadlock rule** (the known deadlock of barrier filters: two robots head-on, or a robot
driven straight at an obstacle, each held still by the other's barrier). A robot is *held* on
a step when the filter changed its command and left it less than ``DEADLOCK_PROGRESS`` of its
nominal look-ahead velocity's progress (ṗ·ṗ_nom < 0.1 ‖ṗ_nom‖², with ‖ṗ_nom‖ ≥
``DEADLOCK_MIN_SPEED``). Held for ``deadlock_s`` seconds in a row, its nominal look-ahead
velocity is turned ``DEADLOCK_TURN_RAD`` to its right for the next ``deadlock_s`` seconds (a
right-hand rule: two robots head-on both veer right and pass; a robot at a wall slides along
it); the QP then filters the turned command as any other, so the guarantee is unchanged. The rule
is deterministic (no random draw) and off while nothing holds a robot.

**Solvers.** ``auto`` takes DAQP for QPs of up to ``AUTO_DENSE_VARIABLES`` variables and above
them ``_active_set``, a primal-dual active-set method vectorised over the QP's components (block
solves batched by size; when every component is small, ``_dense_active_set``: each component a
dense padded block, the bounds at their limit eliminated, one batched solve a round); the
components it leaves unsettled go alone to DAQP or OSQP, and every answer is checked the same way.

One module of about 1,000 lines on purpose (a fifth of it this docstring): the rows, their
components, the four solvers and the checks and repairs of their answers are one algorithm over
the row layout ``_rows`` builds; split, each part would reach into the others' arrays.
"""

from __future__ import annotations

import time
from typing import Callable, Iterable, Sequence

import numpy as np

from controllers.geometry import box_distance, disc_distance
from controllers.protocols import SafetyResult

#: a clearance function: points (n, 2) → (distance (n, K) to each obstacle's surface, m,
#: outward unit normal at the nearest point (n, K, 2)); distance must be convex in the point.
Clearance = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

SOLVERS = ("auto", "active_set", "osqp", "clarabel", "daqp")
# auto: DAQP (dense active set) up to this many QP variables (2 per robot in the QP, 1 per slack), above
# it the vectorised active-set method (``_active_set``), what it leaves unsettled by DAQP or OSQP.
# Measured on the swap task (benchmarks/bench_safety.py), CPU ms per step while the filter acts,
# every plus sign crossing at once, best of 3 repeats: 50 robots DAQP 1.18, OSQP 2.28, Clarabel 1.54;
# 100 robots 3.62 / 2.54 / 2.31; 1000 robots OSQP 15.7, Clarabel 17.4 (DAQP, dense, took minutes).
# Issue 28, the swap scenario's acting steps replayed on a loaded machine: 10 robots DAQP 1.25, the
# active-set method 2.6; 50 robots 1.13 / 1.88; 100 robots 3.86 / 2.79 (OSQP 4.5).
AUTO_DENSE_VARIABLES = 120

# extra radius of the neighbour (Verlet) list, m: the cell-grid search reruns once a point moved half of it
VERLET_SKIN = 0.2
_HALF_SKIN = np.array(0.5 * VERLET_SKIN)   # a 0-d array: compared without a Python float's promotion
_UNMOVED_M = np.array(0.5 * VERLET_SKIN - 1e-6)   # ``BarrierFilter._unmoved``'s bound on the points' motion

# the QP's rows are tightened by this much (m/s, twice OSQP's tolerance) so that a solution within the
# solver's tolerance still meets the rows themselves
_TIGHTEN = 2e-5
# a solution violating a row itself (not tightened) by more than this (m/s) is not accepted
_ACCEPT = 1e-6
# rounds of hooking before ``components`` hands a deep graph to SciPy, and the most edges it hooks
# (above, SciPy's compiled search is cheaper than ``np.minimum.at``)
_HOOK_ROUNDS = 12
_HOOK_EDGES = 2000
# above this many entries of the constraints the Gram matrix of the active-set method is SciPy's sparse
# product (compiled) rather than numpy's pairing of entries by variable
_GRAM_SPARSE = 4000
# the pair arrays of a step with no two robots near (never written to)
_NO_PAIRS, _NO_DISTANCES = np.empty(0, np.complex128), np.empty(0)
_NO_PAIRS.flags.writeable = _NO_DISTANCES.flags.writeable = False
# a row's four triplets: u_i = (v_i, ω_i) in columns 2i, 2i + 1, then u_j's
_FOUR_COLUMNS = np.array([0, 1, 0, 1])
# the quick all-slack check leaves a row this close to binding (m/s) to the full rows
_SLACK_CHECK = 1e-9
# price of the slack s (m/s) of a row with h < 0, against Δv² + l² Δω²: s ≈ multiplier / weight
RECOVERY_WEIGHT = 1e4
# the solver tried when the first one's answer is rejected (auto: the active-set method, then by size)
SECOND_SOLVER = {"daqp": "osqp", "osqp": "clarabel", "clarabel": "osqp", "active_set": "osqp"}
# the active-set method: rounds before it gives the QP to the next solver, and of them the rounds of
# simultaneous switching before one change per component and round
ACTIVE_SET_ROUNDS = 40
ACTIVE_SET_PLAIN_ROUNDS = 4
# the largest block of active constraints solved as one without looking for smaller ones inside it
ACTIVE_SET_BLOCK = 24
# QPs whose components all have at most this many variables and rows the active-set method solves as dense
# padded blocks, all at once (``_dense_active_set``); larger ones by its sparse bookkeeping
DENSE_VARIABLES = 24
DENSE_ROWS = 48
# added to the diagonal of G_S W⁻¹ G_Sᵀ: dependent binding rows (a robot at both a barrier and its speed
# limit, a symmetric crossing) share their multiplier instead of making the system singular; each row is
# then met to about this times its multiplier (m/s), far inside the tightening _TIGHTEN
ACTIVE_SET_REGULARIZATION = 1e-9
# the active-set method's answer meets every constraint to this (m/s, rad/s), or its component is unsettled
ACTIVE_SET_TOL = 1e-8
# the deadlock rule (module notes): held = less than this share of the nominal progress ...
DEADLOCK_PROGRESS = 0.1
# ... with a nominal look-ahead speed of at least this, m/s; turned by this angle to the right, rad
DEADLOCK_MIN_SPEED = 0.01
DEADLOCK_TURN_RAD = np.pi / 2


def disc_clearance(discs: np.ndarray) -> Clearance:
    """Clearance to round obstacles, rows (x, y, radius) in m: ‖p − c‖ − radius and (p − c)/‖p − c‖."""
    discs = np.asarray(discs, dtype=float).reshape(-1, 3)

    def clearance(points: np.ndarray):
        nearest = disc_distance(points, discs)
        return nearest.distance, nearest.normal

    return clearance


def box_clearance(boxes: np.ndarray) -> Clearance:
    """Clearance to oriented boxes, rows (x, y, length_x, length_y, yaw) in m, m, m, m, rad
    (``controllers.geometry``'s convention): the signed distance to the box and its gradient."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 5)

    def clearance(points: np.ndarray):
        nearest = box_distance(points, boxes)
        return nearest.distance, nearest.normal

    return clearance


def arena_clearance(boundary: Sequence[float]) -> Clearance:
    """Clearance to the walls of an arena [x_min, y_min, x_max, y_max] (m), from inside: four half-planes."""
    x_min, y_min, x_max, y_max = (float(b) for b in boundary)
    normals = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])

    def clearance(points: np.ndarray):
        distance = np.column_stack([points[:, 0] - x_min, points[:, 1] - y_min,
                                    x_max - points[:, 0], y_max - points[:, 1]])
        return distance, np.broadcast_to(normals, (len(points), 4, 2))

    return clearance


def neighbour_pairs(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j with ‖points_i − points_j‖ < radius, by a uniform cell grid of cell size ``radius``.

    Each point is compared with the points of its own cell and of four of its eight neighbour
    cells (the other four see it from their side), so the work is O(n + candidate pairs).
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if n < 2:
        return np.empty(0, np.intp), np.empty(0, np.intp)
    if n <= 48:   # below this, all pairs at once is cheaper than sorting into cells
        i, j = np.triu_indices(n, 1)
    else:
        cell = np.floor((points - points.min(axis=0)) / radius).astype(np.int64)
        width = int(cell[:, 0].max()) + 3        # one empty column each side: neighbours never wrap
        key = (cell[:, 1] + 1) * width + cell[:, 0] + 1
        order = np.argsort(key, kind="stable")
        sorted_key = key[order]
        pieces_i, pieces_j = [], []
        for shift in (0, 1, width - 1, width, width + 1):
            target = key + shift
            start = np.searchsorted(sorted_key, target, "left")
            count = np.searchsorted(sorted_key, target, "right") - start
            total = int(count.sum())
            if not total:
                continue
            first = np.repeat(np.cumsum(count) - count, count)
            a = np.repeat(np.arange(n), count)
            b = order[np.repeat(start, count) + np.arange(total) - first]
            if shift == 0:
                keep = a < b   # same cell: each unordered pair once, never a point with itself
                a, b = a[keep], b[keep]
            pieces_i.append(np.minimum(a, b))
            pieces_j.append(np.maximum(a, b))
        if not pieces_i:
            return np.empty(0, np.intp), np.empty(0, np.intp)
        i, j = np.concatenate(pieces_i), np.concatenate(pieces_j)
    d = points[i] - points[j]
    near = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < radius * radius
    return i[near], j[near]


def components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) a label per node of the undirected graph with edges (a_k, b_k), equal exactly within a
    connected component (the least node of it), by vectorised hooking and pointer jumping: a few rounds
    of array operations for the small, shallow graphs of binding barriers; SciPy's ``connected_components``
    for a graph of more than ``_HOOK_EDGES`` edges or one that has not settled after ``_HOOK_ROUNDS``."""
    label = np.arange(n)
    if not len(a):
        return label
    for _ in range(_HOOK_ROUNDS if len(a) <= _HOOK_EDGES else 0):
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]   # pointer jumping: each node takes its label's label
        if (new == label).all():
            return label
        label = new
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    _, label = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
    return label


class BarrierFilter:
    """Barrier-certificate safety filter for unicycles (module notes: the look-ahead form and its guarantee).

    Args:
        robot_radius: r, m.
        max_speed: v_max > 0, m/s (finite: it bounds how far a robot gets in one step).
        max_turn_rate: ω_max > 0, rad/s (finite).
        control_dt: the control period the commands are held for, s.
        gamma: class-K gain γ > 0, 1/s (closing speed ≤ γ · gap); used as min(γ, 1/dt).
        margin: extra distance kept between rims and off obstacles, m (≥ 0).
        look_ahead: l > 0, m.
        sensing_radius: pairs (and obstacles) whose look-ahead distance is below this enter
            the QP, m; at least D + 2 s_max dt (checked).
        obstacles: (K, 3) discs x, y, radius, m.
        boundary: optional arena [x_min, y_min, x_max, y_max], m.
        boxes: (B, 5) oriented boxes x, y, length_x, length_y (m), yaw (rad): walls, doorways.
        clearances: further clearance functions (other obstacle shapes).
        deadlock_s: how long the filter must hold a robot before the deadlock rule turns it, and for
            how long it turns it, s (module notes); ``None`` switches the rule off.
        solver: ``auto`` | ``active_set`` | ``osqp`` | ``clarabel`` | ``daqp``, all solving the same QP;
            ``auto`` takes DAQP for QPs of up to ``AUTO_DENSE_VARIABLES`` variables and the active-set
            method above (measured, see there).
    """

    # the poses at the last Verlet search, when it found no pair (``_verlet``; ``_unmoved``)
    _verlet_pose: np.ndarray | None = None

    def __init__(self, *, robot_radius: float, max_speed: float, max_turn_rate: float, control_dt: float,
                 gamma: float = 4.0, margin: float = 0.02, look_ahead: float = 0.05,
                 sensing_radius: float | None = None,
                 obstacles=(), boundary: Sequence[float] | None = None, boxes=(),
                 clearances: Iterable[Clearance] = (), deadlock_s: float | None = 1.0, solver: str = "auto"):
        for name, value in (("robot_radius", robot_radius), ("max_speed", max_speed),
                            ("max_turn_rate", max_turn_rate), ("control_dt", control_dt), ("gamma", gamma),
                            ("look_ahead", look_ahead), ("sensing_radius", 1.0 if sensing_radius is None else sensing_radius)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be finite and ≥ 0, got {margin}")
        if deadlock_s is not None and not (np.isfinite(deadlock_s) and deadlock_s > 0):
            raise ValueError(f"deadlock_s must be finite and > 0 (or None: no deadlock rule), got {deadlock_s}")
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.robot_radius = float(robot_radius)
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        self._limits = np.array([self.max_speed, self.max_turn_rate])
        self.dt = float(control_dt)
        self.gamma = min(float(gamma), 1.0 / self.dt)   # γ dt ≤ 1: the one-step argument needs it
        self.margin = float(margin)
        self.look_ahead = float(look_ahead)
        self.solver = solver
        # import the solvers now: a missing package fails here, and no control step pays for the import
        try:
            import scipy.sparse.csgraph  # noqa: F401
            for name in {"auto": ("daqp", "osqp"), "active_set": ("osqp",)}.get(solver, (solver,)):
                __import__(name)
        except ImportError as exc:
            raise ImportError(f"the barrier filter needs {exc.name}: pip install 'formation-testbed[safety]'") from None
        speed = np.hypot(self.max_speed, self.look_ahead * self.max_turn_rate)
        self.arc_error = 0.5 * speed * self.max_turn_rate * self.dt ** 2   # ε, m
        self.pair_distance = 2 * self.robot_radius + self.margin + 2 * self.look_ahead + 2 * self.arc_error  # D
        self.obstacle_distance = self.robot_radius + self.margin + self.look_ahead + self.arc_error
        self.max_point_speed = speed   # s_max, m/s
        # beyond D + 2 s_max / γ no pair row can bind: the closing speed never exceeds 2 s_max
        self.exact_radius = self.pair_distance + 2 * speed / self.gamma
        if sensing_radius is None:
            sensing_radius = self.exact_radius
        need = self.pair_distance + 2 * speed * self.dt
        if sensing_radius < need:
            raise ValueError(f"sensing_radius must be ≥ {need:.3g} m (barrier distance {self.pair_distance:.3g} m plus "
                             f"two robots' travel in one step), got {sensing_radius}")
        self.sensing_radius = float(sensing_radius)
        if boundary is not None:
            boundary = [float(b) for b in boundary]
            if len(boundary) != 4 or not (boundary[0] < boundary[2] and boundary[1] < boundary[3]):
                raise ValueError(f"boundary must be [x_min, y_min, x_max, y_max] with min < max, got {boundary}")
        self.boundary = boundary
        self.clearances: list[Clearance] = []
        discs = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        if len(discs):
            self.clearances.append(disc_clearance(discs))
        if boundary is not None:
            self.clearances.append(arena_clearance(boundary))
        boxes = np.asarray(boxes, dtype=float).reshape(-1, 5)
        if len(boxes):
            self.clearances.append(box_clearance(boxes))
        self.clearances.extend(clearances)
        # the deadlock rule's steps: held this long in a row, then turned this long
        self.deadlock_steps = None if deadlock_s is None else max(1, int(round(deadlock_s / self.dt)))
        self._held: np.ndarray | None = None      # (m,) steps each robot has been held in a row
        self._turning: np.ndarray | None = None   # (m,) steps of the right-hand rule left
        self._held_any = self._turning_any = False   # whether any entry of those is non-zero
        self._solved_last = False   # whether the last step had a violated row (a QP)
        self._failed: np.ndarray | None = None    # (m,) bool, robots that will not move again
        # warm start: the previous QP's solution per robot and its multipliers per barrier key
        self._last_u: np.ndarray | None = None
        self._last_keys = np.empty(0, np.int64)
        self._last_duals = np.empty(0)
        self._verlet_points: np.ndarray | None = None
        self._verlet_pairs = None
        self.last_solve_s = 0.0   # CPU seconds of the last QP solve (for benchmarks)
        self._tiles = (np.empty(0), np.empty(0))   # the QP's weights and limits per command column (``_qp_form``)

    def set_failed(self, failed) -> None:
        """Robots that will not move again ((m,) bool, ``controllers.protocols.SafetyFilter``): from now
        on each is a fixed obstacle to the others, and its own command is left as it is."""
        failed = np.asarray(failed, dtype=bool).reshape(-1)
        self._failed = failed.copy() if failed.any() else None

    # -- the rows ------------------------------------------------------------------------------

    def _rows(self, pose: np.ndarray, geometry=None):
        """Every barrier row n·ṗ ≥ −γh as (robot i, robot j or −1, coefficients on u_i, on u_j, rhs, key);
        ``geometry``: this pose's ``_geometry``, if already computed."""
        m = len(pose)
        l = self.look_ahead
        e, z, i, j, dz, dist = self._geometry(pose) if geometry is None else geometry
        # (m, 2) and (pairs, 2) float views of the complex arrays: e = (cos φ, sin φ), the look-ahead points
        cs = e.view(np.float64).reshape(-1, 2)
        c, s = cs[:, 0], cs[:, 1]
        p = z.view(np.float64).reshape(-1, 2)
        near = dist < self.sensing_radius
        ii, jj = i[near], j[near]
        keys = (ii.astype(np.int64) << 32) + jj
        d = dz[near].view(np.float64).reshape(-1, 2)
        dist = np.hypot(d[:, 0], d[:, 1])
        if dist.all():
            n = d / dist[:, None]
        else:   # two points at one place: any unit normal
            n = d / np.where(dist > 0, dist, 1.0)[:, None]
            n[dist == 0] = (1.0, 0.0)
        # J(φ)ᵀ n = (n·e, l n·e⊥) with e = (cos φ, sin φ), e⊥ = (−sin φ, cos φ): from the products
        # (n_x c, n_y s) and (n_y c, n_x s) of each end
        at_i, at_j = cs[ii], cs[jj]
        swapped = n[:, ::-1]
        coef_i = _pair((n * at_i).sum(axis=1), l * np.subtract(*(swapped * at_i).T))
        coef_j = -_pair((n * at_j).sum(axis=1), l * np.subtract(*(swapped * at_j).T))
        rhs = -self.gamma * (dist - self.pair_distance)
        failed = self._failed if self._failed is not None and len(self._failed) == m else None
        if failed is not None:
            # a failed end is a fixed point: the row is the other robot's alone; two failed ends, no row
            fi, fj = failed[ii], failed[jj]
            keep = ~(fi & fj)
            swap = fi[keep]
            ii, jj, keys, coef_i, coef_j, rhs = ii[keep], jj[keep], keys[keep], coef_i[keep], coef_j[keep], rhs[keep]
            ii = np.where(swap, jj, ii)
            coef_i = np.where(swap[:, None], coef_j, coef_i)
            jj = np.where(swap | fj[keep], -1, jj)
            coef_j = np.where((jj < 0)[:, None], 0.0, coef_j)
        if not self.clearances:
            return ii, jj, coef_i, coef_j, rhs, keys
        robot_i, robot_j = [ii], [jj]
        coefs_i, coefs_j, rhss, all_keys = [coef_i], [coef_j], [rhs], [keys]
        base = m << 32   # static keys above every pair key
        measured = [clearance(p) for clearance in self.clearances]
        total = sum(distance.shape[1] for distance, _ in measured)
        offset = 0
        for distance, normal in measured:
            near = distance < self.sensing_radius
            if failed is not None:
                near &= ~failed[:, None]
            r, k = np.nonzero(near)
            nr = normal[r, k]
            robot_i.append(r)
            robot_j.append(np.full(len(r), -1))
            coefs_i.append(_pair(nr[:, 0] * c[r] + nr[:, 1] * s[r], l * (nr[:, 1] * c[r] - nr[:, 0] * s[r])))
            coefs_j.append(np.zeros((len(r), 2)))
            rhss.append(-self.gamma * (distance[r, k] - self.obstacle_distance))
            all_keys.append(base + r.astype(np.int64) * total + offset + k)
            offset += distance.shape[1]
        return (np.concatenate(robot_i), np.concatenate(robot_j), np.concatenate(coefs_i), np.concatenate(coefs_j),
                np.concatenate(rhss), np.concatenate(all_keys))

    def _pairs_within_sensing_radius(self, p: np.ndarray):
        """The pairs i < j of look-ahead points ((m, 2), m) closer than the sensing radius (``_verlet``)."""
        z = p[:, 0] + 1j * p[:, 1]
        i, j = self._verlet(z)
        d = np.abs(z[i] - z[j])
        near = d < self.sensing_radius
        return i[near], j[near]

    def _geometry(self, pose: np.ndarray):
        """What the all-slack check and the rows share, computed once a step: e = exp(iφ), the look-ahead
        points z = x + l e (complex, m), the Verlet pairs (i, j) (``_verlet``), z_i − z_j and |z_i − z_j|."""
        e = _heading(pose[:, 2])
        # l e with l as a complex scalar: the product numpy forms for a float l (cast to l + 0i), without
        # its promotion of a Python float (a third of the multiplication's cost here)
        if pose.flags.c_contiguous and pose.shape[1] == 3:
            z = pose[:, :2].view(np.complex128)[:, 0] + e * complex(self.look_ahead)
        else:
            z = pose[:, 0] + 1j * pose[:, 1] + e * complex(self.look_ahead)
        i, j = self._verlet(z, pose)
        if not len(i):   # the common step: no two robots near
            return e, z, i, j, _NO_PAIRS, _NO_DISTANCES
        dz = z[i] - z[j]
        return e, z, i, j, dz, np.abs(dz)

    def _verlet(self, z: np.ndarray, pose: np.ndarray | None = None):
        """The pairs i < j of look-ahead points z (complex, m) within the sensing radius plus ``VERLET_SKIN``
        of where they were at the last search: a superset of the pairs now within the sensing radius.

        The cell-grid search runs with the radius plus the skin and its pairs are kept until some point
        has moved half the skin: until then every pair now within the radius is among them (neither end
        moved more than half the skin), so a distance check of those few is the whole search. About one
        search every VERLET_SKIN / (2 v_max) seconds instead of each step. ``pose``: the poses z was
        made from, kept with a new search that found no pair, for ``_unmoved``.
        """
        points = self._verlet_points
        if points is not None and len(points) == len(z):
            moved = np.abs(z - points)
            # max(moved) > skin / 2 (NaN-propagating, as before): count_nonzero costs a fraction of a reduction
            if not np.count_nonzero(moved > _HALF_SKIN) or np.isnan(moved).any():
                return self._verlet_pairs
        self._verlet_points = z.copy()
        self._verlet_pairs = neighbour_pairs(z.view(np.float64).reshape(-1, 2), self.sensing_radius + VERLET_SKIN)
        near, _ = self._verlet_pairs
        self._verlet_pose = None if pose is None or len(near) else pose.copy()
        return self._verlet_pairs

    def _unmoved(self, pose: np.ndarray) -> bool:
        """True when no look-ahead point can have moved half ``VERLET_SKIN`` since the last search, bounded
        without sines and cosines: |z − z₀| ≤ |x − x₀| + l |e^{iφ} − e^{iφ₀}| ≤ |x − x₀| + l |φ − φ₀| (a chord is
        no longer than its arc). The bound is kept ``_UNMOVED_M`` below half the skin, a micrometre, far
        above the rounding of the look-ahead points: where it holds, the exact test of ``_verlet`` would
        keep the list too (positions below 10⁸ m), so the step is the one it was; where it does not
        (or on NaN), the exact test decides, and does until the next search: the points rarely come back."""
        last = self._verlet_pose
        if last.shape == pose.shape:
            d = pose - last
            moved = np.hypot(d[:, 0], d[:, 1]) + self.look_ahead * np.abs(d[:, 2])
            if np.count_nonzero(moved <= _UNMOVED_M) == len(moved):
                return True
        self._verlet_pose = None
        return False

    # -- the filter ----------------------------------------------------------------------------

    def filter(self, pose, velocity, v, omega) -> SafetyResult:
        """Filtered (v, ω) for one control step (``velocity`` is unused: the barriers need only the poses)."""
        pose = np.asarray(pose, dtype=float)
        m = len(pose)
        turning = self._turning_any and len(self._turning) == m
        if (not turning and not self._solved_last and not self.clearances and self._verlet_pose is not None
                and self._unmoved(pose)):
            # the common step: no two points near at the last search and none moved half the skin since,
            # so no pair within the sensing radius (the Verlet list is still a superset) and no row at all
            self._nothing_held()
            return SafetyResult(v, omega)
        v_asked, omega_asked = np.asarray(v, dtype=float), np.asarray(omega, dtype=float)
        geometry = self._geometry(pose)
        # the quick check only after a step without a QP: after one, this step most likely needs the rows too
        # (either way the answer is the same)
        if not turning and not self._solved_last and self._all_slack(pose, v_asked, omega_asked, geometry):
            self._nothing_held()
            return SafetyResult(v, omega)
        u_asked = _pair(v_asked, omega_asked)
        u0 = self._turned_right(pose, u_asked) if turning else u_asked
        ri, rj, ci, cj, rhs, keys = self._rows(pose, geometry)
        pair = rj >= 0
        rj_safe = rj if pair.all() else np.where(pair, rj, 0)   # a static row's coefficients on its (placeholder) second robot are 0
        value = (ci * u0[ri]).sum(axis=1) + (cj * u0[rj_safe]).sum(axis=1)
        violated = value < rhs
        self._solved_last = bool(violated.any())
        if not self._solved_last:
            self._nothing_held()
            if not turning:
                return SafetyResult(v, omega)
            self._count_turns(m)
            return SafetyResult(u0[:, 0], u0[:, 1], active=True, correction=self._correction(u0 - u_asked))
        # a row that holds for every command within the limits can never bind: leave it out
        worst = -(np.abs(ci) @ self._limits) - (np.abs(cj) @ self._limits)
        keep = worst < rhs + _TIGHTEN
        if not keep.all():
            ri, rj, rj_safe, ci, cj, rhs, keys, pair, violated = (
                a[keep] for a in (ri, rj, rj_safe, ci, cj, rhs, keys, pair, violated))

        # the QP is separable over the components of the pair graph: solve only those with a violated row
        label = components(m, ri[pair], rj[pair])
        hit = np.zeros(m, bool)
        hit[label[ri[violated]]] = True
        in_qp = hit[label]
        robots = in_qp.nonzero()[0]
        rows = in_qp[ri]
        if not rows.all():
            ri, rj_safe, ci, cj, rhs, keys, pair = (a[rows] for a in (ri, rj_safe, ci, cj, rhs, keys, pair))
        local = np.empty(m, np.intp)
        local.fill(-1)
        local[robots] = np.arange(len(robots))

        u = self._solve(robots, local, u0, ri, rj_safe, ci, cj, rhs + _TIGHTEN, keys, pair, label[robots])
        infeasible = u is None
        new = u0.copy()
        new[robots] = 0.0 if infeasible else u
        if self.deadlock_steps is not None:
            self._note_held(pose, u_asked, new, robots, geometry[0])
        return SafetyResult(new[:, 0], new[:, 1], active=True, infeasible=infeasible,
                            correction=self._correction(new - u_asked))

    def _all_slack(self, pose, v, omega, geometry=None) -> bool:
        """True when every row clearly holds at the nominal command: the common step, priced at a few
        dozen array operations (no coefficients built; points and velocities as complex numbers).
        Conservative by ``_SLACK_CHECK``: a row within it of binding, or a pair at one point, leaves the
        decision to the full rows, so the filter's answer is the same with or without this check.
        ``geometry``: this pose's ``_geometry``, if already computed."""
        e, z, i, j, d, dist = self._geometry(pose) if geometry is None else geometry
        if not len(i) and not self.clearances:
            return True
        rate = e * (v + (1j * self.look_ahead) * omega)   # ṗ = J(φ) u
        if self._failed is not None and len(self._failed) == len(pose):
            rate = np.where(self._failed, 0.0, rate)
        if len(i):
            # n·(ṗ_i − ṗ_j) ≥ −γ (dist − D), both sides times dist > 0; pairs beyond the sensing radius have no row
            closing = (d.conj() * (rate[i] - rate[j])).real
            if (not np.all((closing > (self.gamma * (self.pair_distance - dist) + _SLACK_CHECK) * dist)
                           | (dist >= self.sensing_radius)) or not dist.all()):
                return False
        if self.clearances:
            points = np.column_stack([z.real, z.imag])
            for clearance in self.clearances:
                distance, normal = clearance(points)
                value = normal[..., 0] * rate.real[:, None] + normal[..., 1] * rate.imag[:, None]
                near = distance < self.sensing_radius
                if np.any(near & (value <= -self.gamma * (distance - self.obstacle_distance) + _SLACK_CHECK)):
                    return False
        return True

    def _correction(self, delta: np.ndarray) -> float:
        """‖Δu‖ in the QP's metric, √(Σ Δv² + l² Σ Δω²), m/s."""
        return float(np.sqrt((delta[:, 0] ** 2).sum() + self.look_ahead ** 2 * (delta[:, 1] ** 2).sum()))

    # -- the deadlock rule (module notes) -------------------------------------------------------------

    def _point_velocity(self, pose, u):
        """ṗ = J(φ) u of each look-ahead point, (m, 2) m/s."""
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        lw = self.look_ahead * u[:, 1]
        return _pair(u[:, 0] * c - lw * s, u[:, 0] * s + lw * c)

    def _turned_right(self, pose, u):
        """The commands with the turning robots' nominal ṗ turned ``DEADLOCK_TURN_RAD`` clockwise, within the limits."""
        on = self._turning > 0
        rate = self._point_velocity(pose[on], u[on])
        a = -DEADLOCK_TURN_RAD
        turned = np.column_stack([rate[:, 0] * np.cos(a) - rate[:, 1] * np.sin(a),
                                  rate[:, 0] * np.sin(a) + rate[:, 1] * np.cos(a)])
        c, s = np.cos(pose[on, 2]), np.sin(pose[on, 2])
        out = u.copy()
        out[on, 0] = np.clip(turned[:, 0] * c + turned[:, 1] * s, -self.max_speed, self.max_speed)
        out[on, 1] = np.clip((turned[:, 1] * c - turned[:, 0] * s) / self.look_ahead,
                             -self.max_turn_rate, self.max_turn_rate)
        return out

    def _count_turns(self, m):
        if self._turning is not None and len(self._turning) == m:
            np.subtract(self._turning, 1, out=self._turning, where=self._turning > 0)
            self._turning_any = bool(self._turning.any())

    def _nothing_held(self):
        """A step that changed no command: no warm start for the next QP, no robot held."""
        if self._last_u is not None or len(self._last_keys):
            self._forget()
        if self._held_any:
            self._held[:] = 0
            self._held_any = False

    def _note_held(self, pose, u_asked, u_filtered, robots, e=None):
        """Count the steps each robot of this QP was held (module notes) and start the rule where due;
        ``e``: exp(iφ) of the poses, if known."""
        m = len(pose)
        if self._held is None or len(self._held) != m:
            self._held, self._turning = np.zeros(m, np.int64), np.zeros(m, np.int64)
        self._count_turns(m)
        e = _heading(pose[robots, 2]) if e is None else e[robots]
        # ṗ = e^{iφ} (v + i l ω) as complex numbers (``_point_velocity``'s numbers, fewer operations)
        asked = e * (u_asked[robots, 0] + (1j * self.look_ahead) * u_asked[robots, 1])
        got = e * (u_filtered[robots, 0] + (1j * self.look_ahead) * u_filtered[robots, 1])
        speed2 = asked.real ** 2 + asked.imag ** 2
        progress = asked.real * got.real + asked.imag * got.imag
        held = (speed2 >= DEADLOCK_MIN_SPEED ** 2) & (progress < DEADLOCK_PROGRESS * speed2)
        count = np.zeros(m, np.int64)
        count[robots] = np.where(held, self._held[robots] + 1, 0)
        due = count >= self.deadlock_steps
        self._turning[due] = self.deadlock_steps
        count[due] = 0
        self._held = count
        self._held_any = bool(count.any())
        self._turning_any = bool(self._turning.any())

    # -- the QP ------------------------------------------------------------------------------------

    def _forget(self):
        self._last_u = None
        self._last_keys = np.empty(0, np.int64)
        self._last_duals = np.empty(0)

    def _solve(self, robots, local, u0, ri, rj, ci, cj, rhs, keys, pair, robot_label=None):
        """min ½ Σ Δv² + l² Δω² + RECOVERY_WEIGHT Σ s² s.t. the rows (those standing still does not meet
        with a slack s) and the velocity limits; the solution (k, 2), or None when no solver answered.
        ``robot_label``: the robots' components of the pair graph, if known."""
        k, nrows = len(robots), len(ri)
        ii, jj = local[ri], local[rj]
        x_nominal = u0[robots].reshape(-1)
        # warm start: last solution for robots that were in the last QP, else the nominal command
        x0u = x_nominal.copy()
        if self._last_u is not None and len(self._last_u) == len(local):
            was = ~np.isnan(self._last_u[robots, 0])
            x0u.reshape(k, 2)[was] = self._last_u[robots[was]]
        y0 = np.zeros(nrows)
        if len(self._last_keys):
            at = np.minimum(np.searchsorted(self._last_keys, keys), len(self._last_keys) - 1)
            found = self._last_keys[at] == keys
            y0[found] = self._last_duals[at[found]]

        t0 = time.process_time()
        if self.solver == "auto" and 2 * k + np.count_nonzero(rhs > 0) <= AUTO_DENSE_VARIABLES:
            x, duals, _ = self._qp(k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0, ("daqp", "osqp"))
        elif self.solver == "auto":
            if robot_label is None:
                robot_label = components(k, ii[pair], jj[pair])
            x, duals, unsettled = self._qp(k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0, ("active_set",), robot_label)
            if unsettled is not None:
                x, duals = self._finish(k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0, pair, x, duals, unsettled)
        else:
            x, duals, _ = self._qp(k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0,
                                   (self.solver, SECOND_SOLVER[self.solver]))
        self.last_solve_s = time.process_time() - t0
        if x is None:
            self._forget()
            return None
        last = np.empty((len(local), 2))
        last.fill(np.nan)
        last[robots] = x.reshape(k, 2)
        order = np.argsort(keys)
        self._last_u, self._last_keys = last, keys[order]
        self._last_duals = (np.zeros(nrows) if duals is None else np.asarray(duals, dtype=float))[order]
        return x.reshape(k, 2)

    def _finish(self, k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0, pair, x, duals, unsettled):
        """auto on a large QP, after the active-set method: the components of the pair graph holding a robot it left
        unsettled (all of them when it gave no answer) solved by DAQP (small) or OSQP (large), then the
        whole answer checked again; one that fails the check is solved whole by those solvers."""
        def by_size(n):
            return "daqp" if n <= AUTO_DENSE_VARIABLES else "osqp"

        label = components(k, ii[pair], jj[pair])
        hit = np.zeros(k, bool)
        hit[label[unsettled]] = True
        redo = hit[label]
        if x is not None and not redo.all():
            sub = np.flatnonzero(redo)
            rows = redo[ii]
            sub_local = np.full(k, -1)
            sub_local[sub] = np.arange(len(sub))
            take = np.column_stack([2 * sub, 2 * sub + 1]).reshape(-1)
            n_sub = 2 * len(sub) + int(np.sum(rhs[rows] > 0))
            part, part_duals, _ = self._qp(len(sub), sub_local[ii[rows]], sub_local[jj[rows]], ci[rows], cj[rows],
                                           rhs[rows], x_nominal[take], x0u[take], y0[rows],
                                           (by_size(n_sub), SECOND_SOLVER[by_size(n_sub)]))
            if part is not None:
                x, duals = x.copy(), np.asarray(duals, dtype=float).copy()
                x[take] = part
                duals[rows] = 0.0 if part_duals is None else part_duals
                # the merged answer: the rows and bounds of the whole QP, checked as any solver's
                triplets, upper, _, soft = self._qp_form(k, ii, jj, ci, cj, rhs)
                full = np.concatenate([x, np.maximum(rhs[soft] - _row_values(triplets, x, len(rhs), 2 * k)[soft], 0.0)])
                if self._accepted(full, triplets, rhs, upper, len(rhs)):
                    return x, duals
        n = 2 * k + int(np.sum(rhs > 0))
        x, duals, _ = self._qp(k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0, (by_size(n), SECOND_SOLVER[by_size(n)]))
        return x, duals

    def _qp_form(self, k, ii, jj, ci, cj, rhs):
        """The QP's rows as (row, column, value) triplets (a slack column per soft row, after the 2k
        command columns), its bounds, its weights, and the soft rows."""
        nrows = len(rhs)
        soft = (rhs > 0).nonzero()[0]   # u = 0 meets every other row: these are the h < 0 (recovery) rows
        ns = len(soft)
        if len(self._tiles[0]) < 2 * k:   # (1, l², 1, l², …) and (v_max, ω_max, v_max, ω_max, …), kept
            self._tiles = (np.tile([1.0, self.look_ahead ** 2], 2 * k), np.tile(self._limits, 2 * k))
        weight, limit = self._tiles[0][:2 * k], self._tiles[1][:2 * k]
        # the rows as triplets (row, column, value); a static row's second robot has zero coefficients
        rows = np.repeat(np.arange(nrows), 4)
        cols = (2 * np.array([ii, ii, jj, jj]).T + _FOUR_COLUMNS).reshape(-1)
        data = np.concatenate([ci, cj], axis=1).reshape(-1)
        nonzero = data != 0
        rows, cols, data = rows[nonzero], cols[nonzero], data[nonzero]
        if ns:
            rows = np.concatenate([rows, soft])
            cols = np.concatenate([cols, 2 * k + np.arange(ns)])
            data = np.concatenate([data, np.ones(ns)])
            weight = np.concatenate([weight, np.full(ns, RECOVERY_WEIGHT)])
            # a slack needs no bound: one below 0 would only tighten its row and cost more, so the optimum has s ≥ 0
            upper = np.concatenate([limit, np.full(ns, np.inf)])
        else:
            weight, upper = weight.copy(), limit.copy()
        return (rows, cols, data), upper, weight, soft

    def _qp(self, k, ii, jj, ci, cj, rhs, x_nominal, x0u, y0, order, robot_label=None):
        """The QP over k robots (local indices ii, jj) by the solvers of ``order``, each answer checked
        (``_accepted``), a second rejected one repaired: (u (2k,), multipliers of the rows or None,
        None), or (None, None, None) when no solver answered. The active-set method may instead return a
        partial answer: (x, multipliers, the local robots whose components it left unsettled)."""
        nrows = len(rhs)
        triplets, upper, weight, soft = self._qp_form(k, ii, jj, ci, cj, rhs)
        n = len(weight)
        q = -weight[:2 * k] * x_nominal
        x0 = x0u
        if len(soft):
            q = np.concatenate([q, np.zeros(n - 2 * k)])
            x0 = np.concatenate([x0u, np.maximum(rhs[soft] - _row_values(triplets, x0u, nrows, 2 * k)[soft], 0.0)])
        limit = upper[:2 * k]
        x = duals = None
        for solver in order:   # a rejected answer is solved again by another solver
            if solver == "active_set" and len(order) == 1:
                var_label = None if robot_label is None else np.concatenate([np.repeat(robot_label, 2),
                                                                             robot_label[ii[soft]]])
                x, duals, unsettled_vars = self._active_set(weight, q, triplets, (nrows, n), rhs, upper, y0, var_label,
                                                            x0)
                if x is not None and not unsettled_vars.any():
                    if self._accepted(x, triplets, rhs, upper, nrows):
                        return np.minimum(np.maximum(x[:2 * k], -limit), limit), duals, None
                    return None, None, np.arange(k)
                if x is None or unsettled_vars.all():
                    return None, None, np.arange(k)
                # the robots of the unsettled variables (a command column's robot, a slack column's row's);
                # the settled part is exact, and _finish checks the merged answer
                robot = np.concatenate([np.arange(2 * k) // 2, ii[soft]])
                return x[:2 * k], duals, np.unique(robot[unsettled_vars])
            try:
                x, duals = getattr(self, "_solve_" + solver)(weight, q, triplets, (nrows, n), rhs, upper, x0, y0)
            except ImportError:
                x = None
            if x is None or not np.isfinite(x).all():
                x = None
                continue
            x = np.asarray(x, dtype=float)
            if self._accepted(x, triplets, rhs, upper, nrows):
                break
        else:
            if x is not None:   # finite but rejected twice: scaled towards standing still, which meets the hard rows
                hard = np.ones(nrows, bool)
                hard[soft] = False
                x = self._repaired(x, triplets, rhs, hard, limit, nrows, 2 * k)
                duals = None
        if x is None:
            return None, None, None
        return np.minimum(np.maximum(x[:2 * k], -limit), limit), duals, None

    @staticmethod
    def _accepted(x, triplets, rhs, upper, nrows) -> bool:
        """The solver's answer meets every row (untightened, slack included) and every bound within _ACCEPT."""
        r, c, a = triplets
        value = np.bincount(r, weights=a * x[c], minlength=nrows)
        return bool((value >= rhs - _TIGHTEN - _ACCEPT).all() and (np.abs(x) <= upper + _ACCEPT).all())

    @staticmethod
    def _repaired(x, triplets, rhs, hard, limit, nrows, nu):
        """u clipped to the limits, then scaled by the largest t ∈ [0, 1] meeting every hard row (untightened):
        u = 0 meets them (their rhs ≤ −τ) and the rows are linear in u."""
        u = np.clip(x[:nu], -limit, limit)
        value = _row_values(triplets, u, nrows, nu)
        need = rhs - _TIGHTEN
        short = hard & (value < need)
        t = min(1.0, float(np.min(need[short] / value[short]))) if short.any() else 1.0
        return np.concatenate([t * u, np.zeros(len(x) - nu)])

    # -- the solvers: each takes the same QP, min ½ xᵀ diag(w) x + qᵀx, A x ≥ b, |x| ≤ upper (inf: free),
    #    A as (row, column, value) triplets; each returns (x, multipliers of A x ≥ b, ≥ 0) or (None, None)

    def _solve_osqp(self, weight, q, triplets, shape, b, upper, x0, y0):
        import osqp
        from scipy.sparse import csc_matrix

        nrows, n = shape
        r, c, a = triplets
        # the rows of A, then the identity for the bounds, in one matrix
        A = csc_matrix((np.concatenate([a, np.ones(n)]), (np.concatenate([r, nrows + np.arange(n)]),
                                                          np.concatenate([c, np.arange(n)]))), shape=(nrows + n, n))
        P = csc_matrix((weight, (np.arange(n), np.arange(n))), shape=(n, n))
        solver = osqp.OSQP()
        solver.setup(P, q, A, np.concatenate([b, -upper]), np.concatenate([np.full(nrows, np.inf), upper]),
                     verbose=False, eps_abs=1e-5, eps_rel=1e-5, polishing=True, max_iter=20000,
                     warm_starting=True)
        # OSQP's multipliers of active lower bounds are negative
        solver.warm_start(x=x0, y=np.concatenate([-y0, np.zeros(n)]))
        result = solver.solve(raise_error=False)
        status = result.info.status_val
        if status not in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
            return None, None
        return result.x, -result.y[:nrows]

    def _solve_clarabel(self, weight, q, triplets, shape, b, upper, x0, y0):
        # an interior-point method: it has no warm start
        import clarabel
        from scipy.sparse import csc_matrix

        nrows, n = shape
        r, c, a = triplets
        # A x + s = b', s ≥ 0: −A x ≥ −b, then x ≤ upper, then −x ≤ upper (finite bounds only)
        up = np.flatnonzero(np.isfinite(upper))
        nb = len(up)
        stacked = csc_matrix((np.concatenate([-a, np.ones(nb), -np.ones(nb)]),
                              (np.concatenate([r, nrows + np.arange(nb), nrows + nb + np.arange(nb)]),
                               np.concatenate([c, up, up]))),
                             shape=(nrows + 2 * nb, n))
        eye = np.arange(n)
        P = csc_matrix((weight, (eye, eye)), shape=(n, n))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        solver = clarabel.DefaultSolver(P, q, stacked, np.concatenate([-b, upper[up], upper[up]]),
                                        [clarabel.NonnegativeConeT(nrows + 2 * nb)], settings)
        solution = solver.solve()
        if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
            return None, None
        return np.asarray(solution.x), np.asarray(solution.z)[:nrows]

    def _solve_active_set(self, weight, q, triplets, shape, b, upper, x0, y0):
        # a primal-dual active-set method (``_active_set``); an answer only when every component settled
        x, duals, unsettled = self._active_set(weight, q, triplets, shape, b, upper, y0)
        if x is None or unsettled.any():
            return None, None
        return x, duals

    @staticmethod
    def _active_set(weight, q, triplets, shape, b, upper, y0, var_label=None, x0=None):
        """The primal-dual active-set method (Hintermüller, Ito & Kunisch, SIAM J. Optim. 13(3), 2003) on
        min ½ xᵀ diag(w) x + qᵀx, A x ≥ b, |x| ≤ upper, all components at once.

        Guess the binding constraints S (rows and bounds: last step's rows, y0 > 0, and what the
        unconstrained optimum breaks); solve the equality QP on S, which with diag(w) is one linear system
        G_S W⁻¹ G_Sᵀ λ = h_S + G_S W⁻¹ q, block diagonal by the components of S (solved block by block,
        batched by size: small blocks, no threaded BLAS call, which crawls on a loaded machine); move to
        S' = {λ > 0} ∪ {broken}.
        Where S' = S the point meets KKT, so it is the optimum (the QP is convex), and since the QP is
        separable over its components that holds component by component. After ACTIVE_SET_PLAIN_ROUNDS
        rounds (the simultaneous switch can cycle) each component changes one constraint per round.

        ``var_label``: (n,) a label per variable equal within each component, if known (else found here);
        ``x0``: a warm start (last step's solution), whose bounds at their limit start in S too.

        Returns (x, multipliers of A x ≥ b, (n,) bool: the variables of components that had not settled
        after ACTIVE_SET_ROUNDS or break a constraint by more than ACTIVE_SET_TOL), or (None, None, None)
        when a block is singular.
        """
        nrows, n = shape
        r, c, a = triplets
        if var_label is None:
            var_label = _variable_components(n, r, c)
        small = _dense_active_set(weight, q, triplets, shape, b, upper, y0, var_label, x0)
        if small is not None:
            return small
        bounded = np.flatnonzero(np.isfinite(upper))
        nb = len(bounded)
        # G x ≥ h as entries: the rows, then x ≥ −upper, then −x ≥ −upper (finite bounds only)
        g_rows = np.concatenate([r, nrows + np.arange(nb), nrows + nb + np.arange(nb)])
        g_cols = np.concatenate([c, bounded, bounded])
        g_vals = np.concatenate([a, np.ones(nb), -np.ones(nb)])
        h = np.concatenate([b, -upper[bounded], -upper[bounded]])
        total = nrows + 2 * nb
        inv_w = 1.0 / weight
        free = -q * inv_w   # the unconstrained optimum

        def residual(x):   # G x − h
            return np.bincount(g_rows, weights=g_vals * x[g_cols], minlength=total) - h

        # for the Gram matrix of the active constraints: the entries sorted by variable (numpy's pairing), or
        # for many entries G and G W⁻¹ as compressed sparse rows (SciPy's product)
        if len(g_rows) > _GRAM_SPARSE:
            from scipy.sparse import csr_matrix

            by_var = (csr_matrix((g_vals, (g_rows, g_cols)), shape=(total, n)),
                      csr_matrix((g_vals * inv_w[g_cols], (g_rows, g_cols)), shape=(total, n)))
        else:
            by_var = np.argsort(g_cols, kind="stable")
        if var_label is None:
            label = _constraint_components(n, g_rows, g_cols, total)
        else:   # a constraint's component is that of any of its variables
            label = np.full(total, n)
            label[g_rows] = var_label[g_cols]
        slack_free = residual(free)
        active = slack_free < 0
        active[:nrows] |= y0 > 0
        if x0 is not None:   # bounds the warm start sits on: x ≥ −upper rows, then −x ≥ −upper rows
            at_limit = np.abs(x0[bounded]) >= upper[bounded] * (1 - 1e-12)
            active[nrows:nrows + nb] |= at_limit & (x0[bounded] < 0)
            active[nrows + nb:] |= at_limit & (x0[bounded] > 0)
        lam = np.zeros(total)
        x = free
        changed = np.ones(total, bool)
        for round_ in range(ACTIVE_SET_ROUNDS):
            on = np.flatnonzero(active)
            gram = _gram(active, g_rows, g_cols, g_vals, inv_w, by_var)
            # blocks: the QP's components, or where one holds more than ACTIVE_SET_BLOCK active constraints the
            # components of the active constraints alone (linked where they share a variable): smaller
            blocks = label[on]
            if len(on) and np.bincount(blocks).max() > ACTIVE_SET_BLOCK:
                blocks = components(total, gram[0], gram[1])[on]
            lam_on = _block_solve(gram, -slack_free[on], blocks, on, total)
            if lam_on is None or not np.all(np.isfinite(lam_on)):
                return None, None, None
            lam[:] = 0.0
            lam[on] = lam_on
            x = free + inv_w * np.bincount(g_cols, weights=g_vals * lam[g_rows], minlength=n)
            slack = residual(x)
            broken = slack < 0
            broken[on] = False
            settled = active.copy()
            settled[on] = lam_on > 0
            settled |= broken
            changed = settled != active
            if not changed.any():
                break
            if round_ >= ACTIVE_SET_PLAIN_ROUNDS:
                # one change per component and round, as a primal active-set method: the most broken
                # constraint added, or, where none is broken, the most negative multiplier dropped
                add = _most_per_label(label, -slack, broken)
                blocked = np.zeros(max(n, int(label.max())) + 1, bool)
                blocked[label[broken]] = True
                drop = _most_per_label(label, -lam, active & (lam <= 0) & ~blocked[label])
                settled = active.copy()
                settled[add] = True
                settled[drop] = False
            active = settled
        else:
            slack = residual(x)
        # a binding constraint met only to the regularization's error is met; one broken beyond
        # ACTIVE_SET_TOL (dependent rows asking for the impossible) is as unsettled as one that changed
        changed |= slack < -ACTIVE_SET_TOL
        # the variables of those constraints, and (by the caller) their components
        unsettled = np.zeros(n, bool)
        if changed.any():
            unsettled[g_cols[changed[g_rows]]] = True
        return x, lam[:nrows], unsettled

    def _solve_daqp(self, weight, q, triplets, shape, b, upper, x0, y0):
        # a dense active-set method: warm-started from last step's active barriers
        import daqp

        nrows, n = shape
        r, c, a = triplets
        A = np.zeros((nrows, n))
        A[r, c] = a
        sense = np.zeros(n + nrows, dtype=np.intc)   # C int
        sense[n:][y0 > 0] = 3   # DAQP's flags ACTIVE (1) | LOWER (2): the row starts active at its lower bound b
        bound = np.minimum(upper, 1e30)
        x, _, exitflag, info = daqp.solve(np.diag(weight), q, A, np.concatenate([bound, np.full(nrows, 1e30)]),
                                          np.concatenate([-bound, b]), sense)
        if exitflag < 1:
            return None, None
        return np.asarray(x), -np.asarray(info["lam"])[n:]   # DAQP's multipliers of active lower bounds are < 0


def _pair(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 2) columns a and b: ``np.column_stack`` for two 1-D arrays of n (a third of its cost)."""
    out = np.empty((np.size(a), 2))
    out[:, 0] = a
    out[:, 1] = b
    return out


def _heading(phi: np.ndarray) -> np.ndarray:
    """exp(iφ) as cos φ + i sin φ, computed into one complex array (np.exp of an imaginary array costs twice as much)."""
    e = np.empty(len(phi), np.complex128)
    np.cos(phi, out=e.real)
    np.sin(phi, out=e.imag)
    return e


def _rank_in_group(group: np.ndarray, count: np.ndarray) -> np.ndarray:
    """(len(group),) each element's index among the elements of its group, in order of appearance."""
    order = np.argsort(group, kind="stable")
    start = np.cumsum(count) - count
    rank = np.empty(len(group), np.intp)
    rank[order] = np.arange(len(group)) - start[group[order]]
    return rank


def _dense_active_set(weight, q, triplets, shape, b, upper, y0, var_label, x0):
    """``BarrierFilter._active_set`` for QPs whose components are all small (the usual crossing: a few robots
    each): each component as one dense, padded (rows × variables) block, every component at once as
    arrays of shape (components, rows or variables). The same primal-dual active-set method, with the
    bounds at their limit eliminated (their variables fixed) rather than kept as rows: each round is
    one batched solve of the components' (rows × rows) systems (G D Gᵀ + ACTIVE_SET_REGULARIZATION I on
    the active rows, the identity on the others; D = W⁻¹ on the free variables, 0 on the fixed ones),
    two dozen array operations whatever the number of components. Returns what ``_active_set`` returns,
    or None when the components are too large for it (``DENSE_VARIABLES``, ``DENSE_ROWS``)."""
    nrows, n = shape
    r, c, a = triplets
    if not nrows:
        return None
    # components numbered 0 … C − 1 in order of their labels
    present = np.zeros(int(var_label.max()) + 1, bool)
    present[var_label] = True
    var_label = (np.cumsum(present) - 1)[var_label]
    n_comp = int(var_label.max()) + 1
    var_count = np.bincount(var_label, minlength=n_comp)
    row_comp = np.full(nrows, -1)
    row_comp[r] = var_label[c]   # all of a row's entries are in one component
    if row_comp.min() < 0:   # a row without entries (not one of the filter's): left to the sparse bookkeeping
        return None
    row_count = np.bincount(row_comp, minlength=n_comp)
    nv, nr = int(var_count.max()), int(row_count.max())
    if nv > DENSE_VARIABLES or nr > DENSE_ROWS:
        return None
    var_at = _rank_in_group(var_label, var_count)
    row_at = _rank_in_group(row_comp, row_count)
    # the padded blocks: a padding variable is free, weight 1, q = 0 (it stays 0); a padding row is 0 ≥ −1
    G = np.zeros((n_comp, nr, nv))
    G[row_comp[r], row_at[r], var_at[c]] = a   # (row, column) pairs are distinct
    per_var = np.zeros((4, n_comp, nv))   # w, 1 / w, q, u
    per_var[:2] = 1.0
    per_var[3] = np.inf
    per_var[:, var_label, var_at] = (weight, 1.0 / weight, q, upper)
    w, inv_w, qq, u = per_var
    neg_u = -u
    h = np.full((n_comp, nr), -1.0)
    h[row_comp, row_at] = b
    free_x = -qq * inv_w   # the unconstrained optimum
    # the active set, one row per component: its rows, its bounds at −u (lower), at +u (upper); first
    # the rows with y0 > 0 or broken at the unconstrained optimum, the bounds it breaks or the warm start sits on
    on = np.zeros((n_comp, nr + 2 * nv), bool)
    rows_on, low_on, up_on = on[:, :nr], on[:, nr:nr + nv], on[:, nr + nv:]
    rows_on[row_comp, row_at] = y0 > 0
    rows_on |= np.einsum("crv,cv->cr", G, free_x) < h
    low_on[:] = free_x < -u
    up_on[:] = free_x > u
    if x0 is not None:
        x_warm = np.zeros((n_comp, nv))
        x_warm[var_label, var_at] = x0[:n]
        at_limit = np.abs(x_warm) >= u * (1 - 1e-12)
        low_on |= at_limit & (x_warm < 0)
        up_on |= at_limit & (x_warm > 0)
    diagonal = np.arange(nr)
    lam = np.zeros((n_comp, nr))
    x = free_x
    changed = np.ones(n_comp, bool)
    for round_ in range(ACTIVE_SET_ROUNDS):
        rows_on, low_on, up_on = on[:, :nr], on[:, nr:nr + nv], on[:, nr + nv:]
        fixed = low_on | up_on
        x_base = np.where(low_on, neg_u, np.where(up_on, u, free_x))
        d = np.where(fixed, 0.0, inv_w)
        G_on = G * rows_on[:, :, None]   # the inactive rows out of the system
        M = (G_on * d[:, None, :]) @ G_on.transpose(0, 2, 1)
        M[:, diagonal, diagonal] += np.where(rows_on, ACTIVE_SET_REGULARIZATION, 1.0)
        rhs = (h - np.einsum("crv,cv->cr", G, x_base)) * rows_on
        try:
            lam = np.linalg.solve(M, rhs[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            return None, None, None
        if not np.isfinite(lam).all():
            return None, None, None
        lam *= rows_on
        push = np.einsum("crv,cr->cv", G, lam)   # Gᵀ λ
        x = x_base + d * push
        # the bounds' multipliers, from the gradient of the Lagrangian: w x + q − Gᵀλ = μ_low − μ_up
        grad = w * x + qq - push
        slack = np.concatenate([np.einsum("crv,cv->cr", G, x) - h, x + u, u - x], axis=1)   # rows, lower, upper
        keep = np.concatenate([lam > 0, grad > 0, grad < 0], axis=1)
        # (a fixed variable sits exactly on its bound, x = ±u: neither of its bounds is broken)
        broken = ~on & (slack < 0)
        new = (on & keep) | broken
        changed = (new != on).any(axis=1)
        if not changed.any():
            break
        if round_ >= ACTIVE_SET_PLAIN_ROUNDS:
            # one change per component and round: the most broken constraint added, or, where none is
            # broken, the most negative multiplier dropped (rows, then lower bounds, then upper bounds)
            each = np.arange(n_comp)
            add = np.argmin(np.where(broken, slack, np.inf), axis=1)
            adding = broken[each, add]
            mult = np.where(on & ~keep, np.concatenate([lam, grad, -grad], axis=1), np.inf)
            drop = np.argmin(mult, axis=1)
            dropping = ~adding & np.isfinite(mult[each, drop])
            new = on.copy()
            new[each[adding], add[adding]] = True
            new[each[dropping], drop[dropping]] = False
        on = new
    else:
        slack = np.concatenate([np.einsum("crv,cv->cr", G, x) - h, x + u, u - x], axis=1)
    # a component that changed in the last round, or whose answer breaks a constraint by more than
    # ACTIVE_SET_TOL (dependent rows asking for the impossible), is unsettled
    changed |= (slack < -ACTIVE_SET_TOL).any(axis=1)
    return x[var_label, var_at], lam[row_comp, row_at], changed[var_label]


def _variable_components(n, r, c):
    """(n,) a label per variable, equal exactly within a connected component of the rows' (row, column) entries."""
    order = np.argsort(r, kind="stable")
    r, c = r[order], c[order]
    same = r[1:] == r[:-1]
    return components(n, c[:-1][same], c[1:][same])


def _constraint_components(n, g_rows, g_cols, total):
    """(total,) a label per constraint in [0, n], equal exactly within a connected component of the QP
    (variables linked by the constraints they share); constraints with no entry share the label n."""
    order = np.argsort(g_rows, kind="stable")
    r, c = g_rows[order], g_cols[order]
    same = r[1:] == r[:-1]
    var_label = components(n, c[:-1][same], c[1:][same])
    label = np.full(total, n)
    label[r] = var_label[c]
    return label


def _gram(active, g_rows, g_cols, g_vals, inv_w, by_var):
    """The entries (row, column, value) of G_S W⁻¹ G_Sᵀ, S = ``active`` (duplicates to be summed), from G's
    entries: every two entries of active constraints on the same variable give one, g_a g_b / w_v.
    ``by_var``: the entries' order by variable, or (G, G W⁻¹) as SciPy sparse rows (then SciPy's product)."""
    if isinstance(by_var, tuple):
        on = np.flatnonzero(active)
        G, Gw = by_var
        M = (G[on] @ Gw[on].T).tocoo()
        return on[M.row], on[M.col], M.data
    keep = by_var[active[g_rows[by_var]]]
    rows, cols, vals = g_rows[keep], g_cols[keep], g_vals[keep]
    if not len(keep):
        return rows, rows, vals
    starts = np.flatnonzero(np.concatenate([[True], cols[1:] != cols[:-1]]))
    counts = np.diff(np.append(starts, len(keep)))
    size = np.repeat(counts, counts)   # per entry, how many entries share its variable
    first = np.repeat(starts, counts)
    a = np.repeat(np.arange(len(keep)), size)
    offset = np.arange(len(a)) - np.repeat(np.cumsum(size) - size, size)
    b = np.repeat(first, size) + offset
    return rows[a], rows[b], vals[a] * vals[b] * inv_w[cols[a]]


def _block_solve(entries, rhs, label, on, total):
    """Solve (M + ACTIVE_SET_REGULARIZATION I) y = rhs for the active constraints ``on``, M given by its
    entries (row, column, value; constraint indices, duplicates summed), block diagonal by ``label``: the
    blocks of each size as one batched dense solve. None when a block is singular."""
    k = len(on)
    if not k:
        return np.empty(0)
    rows, cols, vals = entries
    order = np.argsort(label, kind="stable")
    sorted_label = label[order]
    starts = np.flatnonzero(np.concatenate([[True], sorted_label[1:] != sorted_label[:-1]]))
    sizes = np.diff(np.append(starts, k))
    block_of = np.repeat(np.arange(len(starts)), sizes)   # by sorted position
    position = np.arange(k) - starts[block_of]
    rank = np.full(total, -1)
    rank[on[order]] = np.arange(k)   # constraint → sorted position
    r, c = rank[rows], rank[cols]
    out = np.empty(k)
    sorted_rhs = rhs[order]
    for size in np.unique(sizes):
        these = np.flatnonzero(sizes == size)
        slot = np.full(len(starts), -1)
        slot[these] = np.arange(len(these))
        entry = slot[block_of[r]] >= 0
        flat = (slot[block_of[r[entry]]] * size + position[r[entry]]) * size + position[c[entry]]
        blocks = np.bincount(flat, weights=vals[entry], minlength=len(these) * size * size).reshape(-1, size, size)
        blocks[:, np.arange(size), np.arange(size)] += ACTIVE_SET_REGULARIZATION
        at = (starts[these][:, None] + np.arange(size)).reshape(-1)
        try:
            out[at] = np.linalg.solve(blocks, sorted_rhs[at].reshape(len(these), size, 1)).reshape(-1)
        except np.linalg.LinAlgError:
            return None
    y = np.empty(k)
    y[order] = out
    return y


def _most_per_label(label, score, mask):
    """Indices of the constraints in ``mask`` with the highest ``score``, one per label."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return idx
    idx = idx[np.lexsort((-score[idx], label[idx]))]
    first = np.ones(len(idx), bool)
    first[1:] = label[idx][1:] != label[idx][:-1]
    return idx[first]


def _row_values(triplets, x, nrows, ncols):
    """A x for the rows' (row, column, value) triplets, reading only the first ``ncols`` entries of x."""
    r, c, a = triplets
    use = c < ncols
    return np.bincount(r[use], weights=a[use] * x[c[use]], minlength=nrows)
