"""The scenario's formation: each shape's offsets in the formation frame (polygon, line, grid,
swap, explicit offsets, or a configuration realized from pair distances) and the formation
constraint F over its pair graph. Errors name the scenario field (``ScenarioError``).
"""

from __future__ import annotations

import numpy as np

import controllers as C
from controllers.formation import grid_edges, grid_offsets, line_offsets, polygon_offsets
from testbed.errors import ScenarioError
from testbed.scenario import Scenario


def formation_offsets(scenario: Scenario, rng: np.random.Generator | None = None):
    """(offsets (m, 2) in the formation frame, edges, pair distances or None) for the scenario's shape."""
    f, m = scenario.formation, scenario.robots.count
    try:
        if f.shape == "polygon":
            if m < 2:
                raise ScenarioError("robots.count", "a polygon needs at least 2 robots")
            return polygon_offsets(m, f.side), None, None
        if f.shape == "line":
            return line_offsets(m, f.spacing, axis=f.axis), None, None
        if f.shape == "grid":
            rows = f.rows or max(r for r in range(1, int(np.sqrt(m)) + 1) if m % r == 0)
            if m % rows:
                raise ScenarioError("formation.rows", f"{m} robots do not fill {rows} rows")
            return grid_offsets(rows, m // rows, f.spacing), grid_edges(rows, m // rows), None
        if f.shape == "swap":
            return swap_layout(m, f.spacing)[0], None, None
        if f.shape == "offsets":
            if f.offsets is None:
                raise ScenarioError("formation.offsets", "shape: offsets needs the offsets")
            if len(f.offsets) != m:
                raise ScenarioError("formation.offsets", f"has {len(f.offsets)} rows for {m} robots")
            return np.array(f.offsets, dtype=float), None, None
        return _realize_distances(scenario, rng)
    except C.FormationError as exc:
        raise ScenarioError("formation", str(exc)) from None


def swap_layout(count: int, spacing: float, arm: float = 1.0, lateral: float = 0.1, stagger: float = 0.2):
    """Slots (count, 2) and start poses (count, 3; heading in rad) of the swap task, centred on the origin.

    Robots come in groups of four at the ends of a plus sign of half-length ``arm`` (m), the
    plus signs on a square grid ``spacing`` apart (m): each robot starts at the far end of its
    arm's line and faces its slot, so the four meet in the middle. The east–west pair runs
    ``2 lateral`` apart side by side and so does the north–south pair (closer than two robot
    radii: without a safety filter they collide), and the north–south pair starts ``stagger``
    further out, so the two pairs do not reach the middle at the same instant.
    """
    per_row = int(np.ceil(np.sqrt(np.ceil(count / 4))))
    cx, cy = np.meshgrid(np.arange(per_row) * spacing, np.arange(per_row) * spacing)
    centres = np.column_stack([cx.ravel(), cy.ravel()])
    centres -= centres[: int(np.ceil(count / 4))].mean(axis=0)
    # east, west, north, south: a group cut short by the count keeps the east–west pair whole
    slot = np.array([[-arm, lateral], [arm, -lateral], [-lateral, -arm], [lateral, arm]])
    start = np.array([[arm, lateral], [-arm, -lateral], [-lateral, arm + stagger], [lateral, -arm - stagger]])
    heading = np.array([np.pi, 0.0, -0.5 * np.pi, 0.5 * np.pi])
    slots = (centres[:, None, :] + slot[None]).reshape(-1, 2)[:count]
    starts = (centres[:, None, :] + start[None]).reshape(-1, 2)[:count]
    return slots, np.column_stack([starts, np.tile(heading, len(centres))[:count]])


def _distance_graph(scenario: Scenario):
    f, m = scenario.formation, scenario.robots.count
    if f.distances is None or not len(f.distances):
        raise ScenarioError("formation.distances", "shape: distances needs rows [i, j, d_ij]")
    rows = np.array(f.distances, dtype=float)
    for k, (i, j, d) in enumerate(rows):
        for col, idx in ((0, i), (1, j)):
            if not (idx.is_integer() and 0 <= idx < m):
                raise ScenarioError(f"formation.distances.{k}.{col}", f"robot index must be 0..{m - 1}, got {idx:g}")
        if i == j:
            raise ScenarioError(f"formation.distances.{k}", f"joins robot {int(i)} to itself")
        if not d > 0:
            raise ScenarioError(f"formation.distances.{k}.2", f"distance must be > 0, got {d:g}")
    if f.leader_distances is None or len(f.leader_distances) != m:
        got = 0 if f.leader_distances is None else len(f.leader_distances)
        raise ScenarioError("formation.leader_distances", f"shape: distances needs {m} leader distances, got {got}")
    return rows[:, :2].astype(np.intp), rows[:, 2], np.array(f.leader_distances, dtype=float)


def _realize_distances(scenario: Scenario, rng):
    """A configuration with the given distances: classical MDS when every pair is known, else
    descent on F from seeded random starts (the check then is that F reaches 0)."""
    m = scenario.robots.count
    edges, d, d_leader = _distance_graph(scenario)
    try:
        coords = C.check_realizable(m, edges, d, d_leader)
    except C.FormationError as exc:
        raise ScenarioError("formation.distances", str(exc)) from None
    if coords is None:
        f = C.rigid_body(edges, d, d_leader, num_robots=m, normalize_weights=True)
        rng = rng or np.random.default_rng(0)
        scale = float(np.max(d))
        best = None
        for _ in range(8):
            x0 = rng.uniform(-scale, scale, size=(m, 2))
            x, ev, _ = C.descend(f, x0, np.ones(m), 200.0)
            if best is None or ev.value < best[1]:
                best = (x, ev.value)
        if f.shape_error(best[0]) > 1e-3 * scale:
            raise ScenarioError("formation.distances", f"no planar configuration found with these distances "
                                f"(best shape error {f.shape_error(best[0]):.3g} m)")
        coords = best[0]
    return coords, edges, d


# memory of F on the complete graph, per pair: about 190 B to build it (measured with
# tracemalloc at m = 500 and 1000) and as much again in a control step's temporaries
COMPLETE_GRAPH_BYTES_PER_PAIR = 400
MAX_FORMATION_BYTES = 4 * 2**30


def check_pair_count(m: int) -> None:
    """Refuse a complete pair graph whose F would not fit in MAX_FORMATION_BYTES, before building it."""
    pairs = m * (m - 1) // 2
    need = pairs * COMPLETE_GRAPH_BYTES_PER_PAIR
    if need > MAX_FORMATION_BYTES:
        largest = int((1 + (1 + 8 * MAX_FORMATION_BYTES / COMPLETE_GRAPH_BYTES_PER_PAIR) ** 0.5) / 2)
        raise ScenarioError("robots.count", f"{m} robots on formation.graph: complete are {pairs:,} pairs, about "
                            f"{need / 2**30:,.1f} GiB of memory (at most {MAX_FORMATION_BYTES / 2**30:g} GiB: "
                            f"{largest} robots); use formation.graph: neighbours")


def build_formation(scenario: Scenario, offsets, edges=None, distances=None) -> C.FormationConstraint:
    """F over the formation's pair graph: from explicit distances when given, else read off the offsets."""
    f = scenario.formation
    m = len(offsets)
    if distances is None and edges is None and f.graph == "complete":
        check_pair_count(m)
    kwargs = dict(pair_weight=f.pair_weight, leader_weight=f.leader_weight, normalize_weights=f.normalize_weights)
    try:
        if f.shape == "swap":
            # distances alone are blind to reflections, which would let the start stand as it is: pin every slot
            return C.absolute_position(offsets)
        if distances is not None:
            _, _, d_leader = _distance_graph(scenario)
            return C.rigid_body(edges, distances, d_leader, num_robots=m, offsets=offsets, **kwargs)
        if edges is None and f.graph == "neighbours":
            edges = C.nearest_neighbour_graph(offsets, f.neighbours)
        return C.from_offsets(offsets, edges=edges, **kwargs)
    except C.FormationError as exc:
        raise ScenarioError("formation", str(exc)) from None


def formation_over(scenario: Scenario, formation: C.FormationConstraint, survivors) -> C.FormationConstraint:
    """F rebuilt over the robots still in the formation (beyond the paper: a failed robot).

    A free shape (polygon, line) is made again with the survivors' count, centred where the
    whole formation was (a pushed crate's formation stays behind the crate), the survivors
    taking its places in their order (one robot left is anchored at that centre); any other shape keeps the survivors' own offsets (three
    corners of a carried square carry on as they are). The result still has all m robots,
    indexed as before: the robots out of it have no terms (no edges, no leader or anchor weight),
    so the descent leaves their virtual vehicles where they are and ``shape_error`` skips them.
    """
    survivors = np.asarray(survivors, dtype=np.intp)
    m, k = formation.num_robots, len(survivors)
    f = scenario.formation
    whole = formation.offsets
    if f.shape in ("polygon", "line") and k == 1 and whole is not None:
        # one robot left: to the formation's centre (a lone pusher behind the crate's middle)
        weight = np.zeros(m)
        weight[survivors] = 1.0
        anchor = formation.anchor.copy()
        anchor[survivors] = whole.mean(axis=0)
        full_offsets = whole.copy()
        full_offsets[survivors] = whole.mean(axis=0)
        return C.FormationConstraint(m, anchor_weight=weight, anchor=anchor, offsets=full_offsets)
    if f.shape in ("polygon", "line") and k >= 2 and whole is not None:
        shape = polygon_offsets(k, f.side) if f.shape == "polygon" else line_offsets(k, f.spacing, axis=f.axis)
        offsets = shape - shape.mean(axis=0) + whole.mean(axis=0)
    elif whole is not None:
        offsets = whole[survivors]
    else:
        offsets = None
    if offsets is None or k < 2:
        # one robot left (or no offsets known): only its distance to the leader is kept
        keep = np.zeros(m, dtype=bool)
        keep[survivors] = True
        return C.FormationConstraint(m, leader_weight=np.where(keep, formation.leader_weight, 0.0),
                                     leader_sq_distance=formation.leader_sq_distance,
                                     anchor_weight=np.where(keep, formation.anchor_weight, 0.0),
                                     anchor=formation.anchor, offsets=whole)
    sub = build_formation(scenario, offsets)
    full_offsets = whole.copy()
    full_offsets[survivors] = offsets

    def spread(values):
        out = np.zeros(m)
        out[survivors] = values
        return out

    anchor = formation.anchor.copy()
    anchor[survivors] = sub.anchor
    return C.FormationConstraint(m, edges=survivors[sub.edges], edge_weight=sub.edge_weight,
                                 edge_sq_length=sub.edge_sq_length, leader_weight=spread(sub.leader_weight),
                                 leader_sq_distance=spread(sub.leader_sq_distance),
                                 anchor_weight=spread(sub.anchor_weight), anchor=anchor, offsets=full_offsets)
