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
from the previous step's solution and multipliers (matched by robot and by barrier).

**Infeasible** (only possible when some h < 0 already, e.g. robots started closer than D or a
physics contact pushed them): the robots of that QP brake to v = ω = 0 — standing still is the
one command that lowers no barrier of theirs (their look-ahead points do not move) — and the
result says ``infeasible``. They stay stopped while it stays infeasible.

**Pairs held by the formation** (robots under a carried plate, side by side behind a crate):
``exempt_pairs`` lists pairs the filter leaves alone; the testbed exempts the formation pairs
whose slot distance is below D, which the filter could not keep at D without fighting the
formation (the plate or crate holds them; their tracker keeps them at the slot distance).
"""

from __future__ import annotations

import time
from typing import Callable, Iterable, Sequence

import numpy as np

from controllers.protocols import SafetyResult

#: a clearance function: points (n, 2) → (distance (n, K) to each obstacle's surface, m,
#: outward unit normal at the nearest point (n, K, 2)); distance must be convex in the point.
Clearance = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

SOLVERS = ("auto", "osqp", "clarabel", "daqp")
# auto: DAQP (dense active set) up to this many QP variables (2 per robot in the QP), OSQP (sparse
# ADMM) above. Measured on the swap task (benchmarks/bench_safety.py), CPU ms per step while the
# filter acts, every plus sign crossing at once, best of 3 repeats: 50 robots DAQP 1.18, OSQP 2.28,
# Clarabel 1.54; 100 robots 3.62 / 2.54 / 2.31; 1000 robots OSQP 15.7, Clarabel 17.4 (DAQP, dense,
# took minutes).
AUTO_DENSE_VARIABLES = 120

# extra radius of the neighbour (Verlet) list, m: the cell-grid search reruns once a point moved half of it
VERLET_SKIN = 0.2

# the QP's rows are tightened by this much (m/s, twice OSQP's tolerance) so that a solution within the
# solver's tolerance still meets the rows themselves
_TIGHTEN = 2e-5
# a solution violating a row itself (not tightened) by more than this (m/s) is not accepted
_ACCEPT = 1e-6


def disc_clearance(discs: np.ndarray) -> Clearance:
    """Clearance to round obstacles, rows (x, y, radius) in m: ‖p − c‖ − radius and (p − c)/‖p − c‖."""
    discs = np.asarray(discs, dtype=float).reshape(-1, 3)
    centres, radii = discs[:, :2], discs[:, 2]

    def clearance(points: np.ndarray):
        away = points[:, None, :] - centres[None, :, :]
        norm = np.hypot(away[..., 0], away[..., 1])
        safe = np.where(norm > 0, norm, 1.0)
        normal = away / safe[..., None]
        normal[norm == 0] = (1.0, 0.0)   # at the centre any direction is a gradient
        return norm - radii[None, :], normal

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
        clearances: further clearance functions (other obstacle shapes).
        exempt_pairs: (i, j) pairs the filter leaves alone (held by the formation).
        solver: ``auto`` | ``osqp`` | ``clarabel`` | ``daqp``, all solving the same QP; ``auto`` takes
            DAQP for QPs of up to ``AUTO_DENSE_VARIABLES`` variables and OSQP above (measured, see there).
    """

    def __init__(self, *, robot_radius: float, max_speed: float, max_turn_rate: float, control_dt: float,
                 gamma: float = 4.0, margin: float = 0.02, look_ahead: float = 0.05,
                 sensing_radius: float | None = None,
                 obstacles=(), boundary: Sequence[float] | None = None, clearances: Iterable[Clearance] = (),
                 exempt_pairs: Iterable[Sequence[int]] = (), solver: str = "auto"):
        for name, value in (("robot_radius", robot_radius), ("max_speed", max_speed),
                            ("max_turn_rate", max_turn_rate), ("control_dt", control_dt), ("gamma", gamma),
                            ("look_ahead", look_ahead), ("sensing_radius", 1.0 if sensing_radius is None else sensing_radius)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be finite and ≥ 0, got {margin}")
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
        self.robot_radius = float(robot_radius)
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        self.dt = float(control_dt)
        self.gamma = min(float(gamma), 1.0 / self.dt)   # γ dt ≤ 1: the one-step argument needs it
        self.margin = float(margin)
        self.look_ahead = float(look_ahead)
        self.solver = solver
        # import the solvers now: a missing package fails here, and no control step pays for the import
        try:
            import scipy.sparse.csgraph  # noqa: F401
            for name in (("daqp", "osqp") if solver == "auto" else (solver,)):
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
        self.clearances.extend(clearances)
        self.exempt(exempt_pairs)
        # warm start: the previous QP's solution per robot and its multipliers per barrier key
        self._last_u: np.ndarray | None = None
        self._last_keys = np.empty(0, np.int64)
        self._last_duals = np.empty(0)
        self._verlet_points: np.ndarray | None = None
        self._verlet_pairs = None
        self.last_solve_s = 0.0   # CPU seconds of the last QP solve (for benchmarks)

    def exempt(self, pairs: Iterable[Sequence[int]]) -> None:
        """Leave these (i, j) pairs alone from now on (pairs the formation holds, see the module notes)."""
        pairs = np.asarray(list(pairs), dtype=np.int64).reshape(-1, 2)
        self.exempt_pairs = [tuple(map(int, p)) for p in np.sort(pairs, axis=1)]
        self._exempt = np.unique(np.sort(pairs, axis=1) @ np.array([1 << 32, 1], dtype=np.int64))

    # -- the rows ------------------------------------------------------------------------------

    def _rows(self, pose: np.ndarray):
        """Every barrier row n·ṗ ≥ −γh as (robot i, robot j or −1, coefficients on u_i, on u_j, rhs, key)."""
        m = len(pose)
        l = self.look_ahead
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        p = np.column_stack([pose[:, 0] + l * c, pose[:, 1] + l * s])
        ii, jj = self._pairs_within_sensing_radius(p)
        keys = (ii.astype(np.int64) << 32) + jj
        if len(self._exempt) and len(ii):
            keep = ~np.isin(keys, self._exempt)
            ii, jj, keys = ii[keep], jj[keep], keys[keep]
        d = p[ii] - p[jj]
        dist = np.hypot(d[:, 0], d[:, 1])
        n = d / np.where(dist > 0, dist, 1.0)[:, None]
        n[dist == 0] = (1.0, 0.0)
        # J(φ)ᵀ n = (n·e, l n·e⊥) with e = (cos φ, sin φ), e⊥ = (−sin φ, cos φ)
        coef_i = np.column_stack([n[:, 0] * c[ii] + n[:, 1] * s[ii], l * (n[:, 1] * c[ii] - n[:, 0] * s[ii])])
        coef_j = -np.column_stack([n[:, 0] * c[jj] + n[:, 1] * s[jj], l * (n[:, 1] * c[jj] - n[:, 0] * s[jj])])
        rhs = -self.gamma * (dist - self.pair_distance)
        robot_i, robot_j = [ii], [jj]
        coefs_i, coefs_j, rhss, all_keys = [coef_i], [coef_j], [rhs], [keys]
        base = m << 32   # static keys above every pair key
        measured = [clearance(p) for clearance in self.clearances]
        total = sum(distance.shape[1] for distance, _ in measured)
        offset = 0
        for distance, normal in measured:
            r, k = np.nonzero(distance < self.sensing_radius)
            nr = normal[r, k]
            robot_i.append(r)
            robot_j.append(np.full(len(r), -1))
            coefs_i.append(np.column_stack([nr[:, 0] * c[r] + nr[:, 1] * s[r], l * (nr[:, 1] * c[r] - nr[:, 0] * s[r])]))
            coefs_j.append(np.zeros((len(r), 2)))
            rhss.append(-self.gamma * (distance[r, k] - self.obstacle_distance))
            all_keys.append(base + r.astype(np.int64) * total + offset + k)
            offset += distance.shape[1]
        return (np.concatenate(robot_i), np.concatenate(robot_j), np.concatenate(coefs_i), np.concatenate(coefs_j),
                np.concatenate(rhss), np.concatenate(all_keys))

    def _pairs_within_sensing_radius(self, p: np.ndarray):
        """The pairs i < j of look-ahead points closer than the sensing radius, through a Verlet list.

        The cell-grid search runs with the radius plus ``VERLET_SKIN`` and its pairs are kept until
        some point has moved half the skin: until then every pair now within the radius is among
        them (neither end moved more than half the skin), so a distance check of those few is the
        whole search. About one search every VERLET_SKIN / (2 v_max) seconds instead of each step.
        """
        if (self._verlet_points is None or len(self._verlet_points) != len(p)
                or np.max(np.abs(p - self._verlet_points).sum(axis=1)) > 0.5 * VERLET_SKIN):   # |dx|+|dy| ≥ distance
            self._verlet_points = p.copy()
            self._verlet_pairs = neighbour_pairs(p, self.sensing_radius + VERLET_SKIN)
        i, j = self._verlet_pairs
        d = p[i] - p[j]
        near = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < self.sensing_radius ** 2
        return i[near], j[near]

    # -- the filter ----------------------------------------------------------------------------

    def filter(self, pose, velocity, v, omega) -> SafetyResult:
        """Filtered (v, ω) for one control step (``velocity`` is unused: the barriers need only the poses)."""
        pose = np.asarray(pose, dtype=float)
        m = len(pose)
        ri, rj, ci, cj, rhs, keys = self._rows(pose)
        u0 = np.column_stack([np.asarray(v, dtype=float), np.asarray(omega, dtype=float)])
        pair = rj >= 0
        rj_safe = np.where(pair, rj, 0)
        cj = np.where(pair[:, None], cj, 0.0)
        value = (ci * u0[ri]).sum(axis=1) + (cj * u0[rj_safe]).sum(axis=1)
        violated = value < rhs
        if not violated.any():
            self._forget()
            return SafetyResult(v, omega)
        # a row that holds for every command within the limits can never bind: leave it out
        bound = np.array([self.max_speed, self.max_turn_rate])
        worst = -(np.abs(ci) @ bound) - (np.abs(cj) @ bound)
        keep = worst < rhs + _TIGHTEN
        ri, rj, rj_safe, ci, cj, rhs, keys, pair, violated = (
            a[keep] for a in (ri, rj, rj_safe, ci, cj, rhs, keys, pair, violated))

        # the QP is separable over the components of the pair graph: solve only those with a violated row
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        graph = coo_matrix((np.ones(int(pair.sum())), (ri[pair], rj[pair])), shape=(m, m))
        _, label = connected_components(graph, directed=False)
        hit = np.zeros(label.max() + 1, bool)
        hit[label[ri[violated]]] = True
        in_qp = hit[label]
        robots = np.flatnonzero(in_qp)
        rows = in_qp[ri]
        ri, rj_safe, ci, cj, rhs, keys, pair = (a[rows] for a in (ri, rj_safe, ci, cj, rhs, keys, pair))
        local = np.full(m, -1)
        local[robots] = np.arange(len(robots))

        u = self._solve(robots, local, u0, ri, rj_safe, ci, cj, rhs + _TIGHTEN, keys, pair)
        infeasible = u is None
        new = u0.copy()
        new[robots] = 0.0 if infeasible else u
        delta = new[robots] - u0[robots]
        correction = float(np.sqrt(np.sum(delta[:, 0] ** 2) + self.look_ahead ** 2 * np.sum(delta[:, 1] ** 2)))
        return SafetyResult(new[:, 0], new[:, 1], active=True, infeasible=infeasible, correction=correction)

    def _forget(self):
        self._last_u = None
        self._last_keys = np.empty(0, np.int64)
        self._last_duals = np.empty(0)

    def _solve(self, robots, local, u0, ri, rj, ci, cj, rhs, keys, pair):
        """min ½ Σ Δv² + l² Δω² s.t. the rows and the velocity limits; the solution (k, 2) or None."""
        k, nrows = len(robots), len(ri)
        n = 2 * k
        weight = np.tile([1.0, self.look_ahead ** 2], k)
        x_nominal = u0[robots].reshape(-1)
        q = -weight * x_nominal
        ii, jj = local[ri], local[rj]
        # the rows as triplets (row, column, value); a static row's second robot has zero coefficients
        rows = np.repeat(np.arange(nrows), 4)
        cols = np.column_stack([2 * ii, 2 * ii + 1, 2 * jj, 2 * jj + 1]).reshape(-1)
        data = np.column_stack([ci, cj]).reshape(-1)
        nonzero = data != 0
        triplets = (rows[nonzero], cols[nonzero], data[nonzero])
        upper = np.tile([self.max_speed, self.max_turn_rate], k)

        # warm start: last solution for robots that were in the last QP, else the nominal command
        x0 = x_nominal.copy()
        if self._last_u is not None and len(self._last_u) == len(local):
            was = ~np.isnan(self._last_u[robots, 0])
            x0.reshape(k, 2)[was] = self._last_u[robots[was]]
        y0 = np.zeros(nrows)
        if len(self._last_keys):
            at = np.minimum(np.searchsorted(self._last_keys, keys), len(self._last_keys) - 1)
            found = self._last_keys[at] == keys
            y0[found] = self._last_duals[at[found]]

        t0 = time.process_time()
        solver = self.solver if self.solver != "auto" else "daqp" if n <= AUTO_DENSE_VARIABLES else "osqp"
        x, duals = getattr(self, "_solve_" + solver)(weight, q, triplets, (nrows, n), rhs, upper, x0, y0)
        self.last_solve_s = time.process_time() - t0

        ok = x is not None and bool(np.all(np.isfinite(x)))
        if ok:
            r, c, a = triplets
            value = np.bincount(r, weights=a * x[c], minlength=nrows)
            ok = bool(np.all(value >= rhs - _TIGHTEN - _ACCEPT) and np.all(np.abs(x) <= upper + _ACCEPT))
        if not ok:
            self._forget()
            return None
        x = np.clip(x, -upper, upper)
        last = np.full((len(local), 2), np.nan)
        last[robots] = x.reshape(k, 2)
        order = np.argsort(keys)
        self._last_u, self._last_keys = last, keys[order]
        self._last_duals = (np.zeros(nrows) if duals is None else np.asarray(duals, dtype=float))[order]
        return x.reshape(k, 2)

    # -- the solvers: each takes the same QP, min ½ xᵀ diag(w) x + qᵀx, A x ≥ b, |x| ≤ upper,
    #    A as (row, column, value) triplets; each returns (x, multipliers of A x ≥ b, ≥ 0) or (None, None)

    def _solve_osqp(self, weight, q, triplets, shape, b, upper, x0, y0):
        import osqp
        from scipy.sparse import csc_matrix

        nrows, n = shape
        r, c, a = triplets
        # the rows of A, then the identity for the velocity limits, in one matrix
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
        # A x + s = b', s ≥ 0: −A x ≥ −b, then x ≤ upper, then −x ≤ upper
        eye = np.arange(n)
        stacked = csc_matrix((np.concatenate([-a, np.ones(n), -np.ones(n)]),
                              (np.concatenate([r, nrows + eye, nrows + n + eye]), np.concatenate([c, eye, eye]))),
                             shape=(nrows + 2 * n, n))
        P = csc_matrix((weight, (eye, eye)), shape=(n, n))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        solver = clarabel.DefaultSolver(P, q, stacked, np.concatenate([-b, upper, upper]),
                                        [clarabel.NonnegativeConeT(nrows + 2 * n)], settings)
        solution = solver.solve()
        if solution.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
            return None, None
        return np.asarray(solution.x), np.asarray(solution.z)[:nrows]

    def _solve_daqp(self, weight, q, triplets, shape, b, upper, x0, y0):
        # a dense active-set method: warm-started from last step's active barriers
        import daqp
        from ctypes import c_int

        nrows, n = shape
        r, c, a = triplets
        A = np.zeros((nrows, n))
        A[r, c] = a
        sense = np.zeros(n + nrows, dtype=c_int)
        sense[n:][y0 > 0] = 3   # DAQP's flags ACTIVE (1) | LOWER (2): the row starts active at its lower bound b
        x, _, exitflag, info = daqp.solve(np.diag(weight), q, A, np.concatenate([upper, np.full(nrows, 1e30)]),
                                          np.concatenate([-upper, b]), sense)
        if exitflag < 1:
            return None, None
        return np.asarray(x), -np.asarray(info["lam"])[n:]   # DAQP's multipliers of active lower bounds are < 0
