"""Planning p0(s) for a rigid formation and its payload through obstacles, with OMPL.

The formation with its payload is one rigid body (for a carried plate, the closed kinematic
chain of Yakey, LaValle & Kavraki moves as a whole), so a sampling-based planner for that
body plans exactly for the chain:

* frame ``path`` — the formation turns with the path tangent, so the body's heading *is* the
  path's heading: the planner works in OMPL's ``DubinsStateSpace`` (SE(2) joined by forward
  curves of turning radius ``turn_radius``) and every piece of the result is a straight or an
  arc of that radius — tangent-continuous with ‖∂p0/∂s‖ = 1, and with the heading the planner
  checked. The Dubins pieces become ``ReferencePath`` segments exactly (``dubins.py``).
* frame ``translating`` — the formation keeps the start heading: the planner works in R², and
  the straight legs get corner arcs (``controllers.paths.polyline``); an arc cuts its corner,
  so each candidate radius is verified and halved until the rounded path is collision-free.

Determinism: OMPL's seed is set before each plan (its seed generator then hands the same
seeds to the planner's and simplifier's generators), RRT-Connect stops at its first solution,
and the optimizing planners stop after a fixed number of validity checks past their first
solution (not after a time), and simplification runs fixed rounds. ``time_limit`` bounds the
search; a search cut by it can differ between runs, and one that found nothing is an error.

Every finished path is verified by ``footprint.clearance`` (numpy geometry, not the planner's
shapely checker) at poses no more than 1 cm apart along p0(s) — closer on arcs, so that no point
of the footprint moves more than 1 cm between checked poses.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from controllers.paths import PathError, ReferencePath, polyline
from testbed.errors import ScenarioError
from testbed.planning.dubins import dubins_segments
from testbed.planning.footprint import Footprint, ShapelyChecker, clearance

PLANNERS = ("rrtconnect", "rrtstar", "bitstar", "prm")
# forward Dubins curves are not symmetric: RRT-Connect's goal tree and PRM's undirected roadmap
# join states backwards (in tests their paths failed verification or never connected)
DUBINS_PLANNERS = ("rrtstar", "bitstar")
CHECK_STEP_M = 0.02          # planner: motion-check spacing along the path, m
VERIFY_STEP_M = 0.01         # the verifier's largest footprint-point motion between checked poses
CHUNK_CHECKS = 2000          # validity checks per call of the planner's solve
REFINE_CHUNKS = 2            # optimizing planners: chunks after the one that found a solution
MIN_CORNER_RADIUS_M = 0.02


@dataclass
class Plan:
    """A planned p0(s) and how it was found (what ``plan.json`` holds)."""

    path: ReferencePath
    frame: str
    planner: str
    seed: int
    start: tuple                  # (x m, y m, heading rad) of the virtual leader
    goal: tuple
    waypoints: np.ndarray         # (N, 2 or 3) the simplified planner states
    segments: list                # [(length m, curvature 1/m)] of p0
    turn_radius_m: float          # Dubins radius (path) or the corner radius used (translating)
    formation_heading_rad: float  # translating: the footprint's fixed heading
    planning_time_s: float
    min_clearance_m: float        # verified: least (signed distance − margin) along the path
    margin_m: float
    footprint: Footprint = field(repr=False)

    @property
    def length_m(self) -> float:
        return self.path.length

    @property
    def straight_line_m(self) -> float:
        """The lower bound on any path's length: start to goal in a straight line."""
        return float(math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1]))

    def poses(self, spacing_m: float = VERIFY_STEP_M) -> np.ndarray:
        """(N, 3) formation poses along p0 with no footprint point moving more than spacing_m between them."""
        return formation_poses(self.path, self.frame, self.formation_heading_rad, self.footprint.reach_m, spacing_m)

    def to_json(self) -> dict:
        s = np.linspace(0.0, self.path.length, max(2, int(math.ceil(self.path.length / 0.05)) + 1))
        return {
            "frame": self.frame, "planner": self.planner, "seed": self.seed,
            "start": [float(v) for v in self.start], "goal": [float(v) for v in self.goal],
            "length_m": self.length_m, "straight_line_m": self.straight_line_m,
            "planning_time_s": self.planning_time_s, "min_clearance_m": self.min_clearance_m,
            "margin_m": self.margin_m, "turn_radius_m": self.turn_radius_m,
            "waypoints": np.asarray(self.waypoints).tolist(),
            "segments": [[float(a), float(b)] for a, b in self.segments],
            "footprint": {"discs": self.footprint.discs.tolist(), "boxes": self.footprint.boxes.tolist()},
            "samples_xy": self.path.position(s).round(6).tolist(),
        }


def formation_poses(path: ReferencePath, frame: str, heading_rad: float, reach_m: float,
                    spacing_m: float = VERIFY_STEP_M) -> np.ndarray:
    """(N, 3) poses of the formation frame along p0: at most spacing_m apart in s, and on arcs close
    enough that a point reach_m from the leader moves at most spacing_m (its speed is 1 + κ·reach)."""
    kappa = np.abs(path._kappa) if frame == "path" else np.zeros(len(path._kappa))
    pieces = []
    for k, (s0, length) in enumerate(zip(path._s[:-1], path._length)):
        ds = spacing_m / (1.0 + kappa[k] * reach_m)
        pieces.append(np.linspace(s0, s0 + length, max(2, int(math.ceil(length / ds)) + 1)))
    s = np.unique(np.concatenate(pieces))
    xy = path.position(s)
    heading = path.heading(s) if frame == "path" else np.full(len(s), heading_rad)
    return np.column_stack([xy, heading])


def _bounds(footprint, discs, boxes, start, goal):
    from controllers.geometry import box_corners

    pts = [np.asarray(start[:2]), np.asarray(goal[:2])]
    pts += [d[:2] + sign * d[2] for d in np.reshape(discs, (-1, 3)) for sign in (-1, 1)]
    if len(boxes):
        pts += list(box_corners(boxes).reshape(-1, 2))
    pts = np.array(pts)
    grow = footprint.reach_m + footprint.margin
    return pts.min(axis=0) - grow, pts.max(axis=0) + grow


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)   # OMPL reports a re-seed after earlier plans as an error; it is intended
    return ob, og, ou


def _make_planner(og, ob, name, si):
    if name == "rrtconnect":
        return og.RRTConnect(si)
    if name == "rrtstar":
        return og.RRTstar(si)
    if name == "bitstar":
        return og.BITstar(si)
    return og.PRM(si)


def plan_path(*, footprint: Footprint, obstacle_discs, obstacle_boxes, start, goal, frame: str = "path",
              planner: str = "rrtconnect", time_limit_s: float = 5.0, seed: int = 0,
              turn_radius_m: float = 0.8, bounds=None) -> Plan:
    """Plan the virtual leader's path from pose ``start`` to ``goal`` (x m, y m, heading rad).

    Raises ScenarioError naming ``path.start`` / ``path.goal`` when either is in collision, and
    ``path.goal`` when no collision-free path is found within ``time_limit_s``.
    """
    if planner not in PLANNERS:
        raise ScenarioError("path.planner", f"must be one of {' | '.join(PLANNERS)}, got {planner!r}")
    if frame == "path" and planner not in DUBINS_PLANNERS:
        raise ScenarioError("path.planner", f"{planner} joins states in either direction, but with frame: path "
                            f"the formation only drives forward along Dubins curves: use "
                            f"{' or '.join(DUBINS_PLANNERS)}")
    discs = np.asarray(obstacle_discs, dtype=float).reshape(-1, 3)
    boxes = np.asarray(obstacle_boxes, dtype=float).reshape(-1, 5)
    start = tuple(float(v) for v in start)
    goal = tuple(float(v) for v in goal)
    heading0 = start[2]
    pose_of = (lambda p: p) if frame == "path" else (lambda p: (p[0], p[1], heading0))
    for name, pose in (("path.start", start), ("path.goal", goal)):
        gap = float(clearance(footprint, [pose_of(pose)], discs, boxes)[0])
        if gap < 0:
            raise ScenarioError(name, f"the footprint (robots and payload, inflated by margin "
                                f"{footprint.margin:g} m) overlaps an obstacle there by {-gap:.3g} m")
    low, high = (np.asarray(bounds[:2], float), np.asarray(bounds[2:], float)) if bounds is not None else \
        _bounds(footprint, discs, boxes, start, goal)
    # between two checked states a footprint point moves at most CHECK_STEP·(1 + reach/r): half of
    # that, added to the margin, keeps every pose in between collision-free
    turn = footprint.reach_m / turn_radius_m if frame == "path" else 0.0
    slack = 0.5 * CHECK_STEP_M * (1.0 + turn) + 1e-4
    checker = ShapelyChecker(footprint, discs, boxes, slack)
    for name, pose in (("path.start", start), ("path.goal", goal)):
        if not checker.free(*pose_of(pose)):
            raise ScenarioError(name, f"the footprint comes within margin + {slack:.3g} m (the planner's "
                                f"discretization allowance) of an obstacle there")

    t0 = time.perf_counter()
    states = None
    for attempt in range(3):   # a rounded path that fails verification is re-planned with a wider slack
        states = _search(footprint, checker, start, goal, frame, planner, time_limit_s, seed + attempt,
                         turn_radius_m, low, high, slack, t0)
        result = _to_path(states, footprint, discs, boxes, frame, heading0, turn_radius_m, start)
        if result is not None:
            path, segments, radius, gap = result
            return Plan(path, frame, planner, seed, start, goal, states, segments, radius, heading0,
                        time.perf_counter() - t0, gap, footprint.margin, footprint)
        slack *= 2.0
        checker = ShapelyChecker(footprint, discs, boxes, slack)
    raise ScenarioError("path.goal", "the planned paths failed the clearance check along p0(s); "
                        "try a larger path.margin")


def _search(footprint, checker, start, goal, frame, planner, time_limit_s, seed, turn_radius_m, low, high,
            slack, t0):
    ob, og, ou = _ompl()
    ou.RNG.setSeed(int(seed) + 1)   # OMPL ignores seed 0
    if frame == "path":
        space = ob.DubinsStateSpace(turn_radius_m)
        bounds = ob.RealVectorBounds(2)
        for i in range(2):
            bounds.setLow(i, float(low[i]))
            bounds.setHigh(i, float(high[i]))
        space.setBounds(bounds)
    else:
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        for i in range(2):
            bounds.setLow(i, float(low[i]))
            bounds.setHigh(i, float(high[i]))
        space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    checks = [0]
    heading0 = start[2]

    if frame == "path":
        def valid(state):
            checks[0] += 1
            return space.satisfiesBounds(state) and checker.free(state.getX(), state.getY(), state.getYaw())
    else:
        def valid(state):
            checks[0] += 1
            return space.satisfiesBounds(state) and checker.free(state[0], state[1], heading0)

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(CHECK_STEP_M / space.getMaximumExtent())
    si.setup()
    pdef = ob.ProblemDefinition(si)
    s, g = space.allocState(), space.allocState()
    if frame == "path":
        for st, pose in ((s, start), (g, goal)):
            st.setX(pose[0])
            st.setY(pose[1])
            st.setYaw(pose[2])
    else:
        for st, pose in ((s, start), (g, goal)):
            st[0], st[1] = pose[0], pose[1]
    pdef.setStartAndGoalStates(s, g)
    objective = ob.PathLengthOptimizationObjective(si)
    deadline = t0 + time_limit_s
    if planner == "prm":
        # OMPL's PRM searches its roadmap in a second thread, which must not call back into Python
        # (it would wait for the interpreter lock while the planning thread holds it): a plain
        # timer, and any solution satisfies, so PRM stops at its first (timing decides which)
        objective.setCostThreshold(ob.Cost(math.inf))
        pdef.setOptimizationObjective(objective)
        ptc = ob.timedPlannerTerminationCondition(max(deadline - time.perf_counter(), 1e-3))
        algo = _make_planner(og, ob, planner, si)
        algo.setProblemDefinition(pdef)
        algo.setup()
        algo.solve(ptc)
    else:
        # chunks of CHUNK_CHECKS validity checks until a solution exists, then REFINE_CHUNKS more
        # (RRT-Connect stops by itself at its first solution): a count, not a time, so the same
        # seed gives the same search
        pdef.setOptimizationObjective(objective)
        algo = _make_planner(og, ob, planner, si)
        algo.setProblemDefinition(pdef)
        algo.setup()
        refine = 0
        while time.perf_counter() < deadline and refine <= REFINE_CHUNKS:
            until = checks[0] + CHUNK_CHECKS
            algo.solve(ob.PlannerTerminationCondition(
                lambda: checks[0] >= until or time.perf_counter() > deadline))
            if pdef.hasExactSolution():
                if planner == "rrtconnect":
                    break
                refine += 1
    if not pdef.hasExactSolution():
        raise ScenarioError("path.goal", f"no collision-free path for the formation and payload found within "
                            f"path.time_limit ({time_limit_s:g} s, planner {planner})")
    path = pdef.getSolutionPath()
    simplifier = og.PathSimplifier(si)
    for _ in range(3):   # fixed rounds, not a time: the same seed gives the same path
        simplifier.reduceVertices(path)
        simplifier.collapseCloseVertices(path)
    if frame == "path":
        return np.array([[st.getX(), st.getY(), st.getYaw()] for st in path.getStates()])
    return np.array([[st[0], st[1]] for st in path.getStates()])


def _merge(segments):
    """Join neighbouring segments of equal curvature; drop empty ones."""
    out = []
    for length, kappa in segments:
        if length <= 1e-9:
            continue
        if out and out[-1][1] == kappa:
            out[-1] = (out[-1][0] + length, kappa)
        else:
            out.append((length, kappa))
    return out


def _to_path(states, footprint, discs, boxes, frame, heading0, turn_radius_m, start):
    """(path, segments, radius, verified clearance), or None when no rounding of the states verifies."""
    if frame == "path":
        segments = []
        for a, b in zip(states[:-1], states[1:]):
            segments += dubins_segments(a, b, turn_radius_m)
        segments = _merge(segments)
        path = ReferencePath(states[0, :2], states[0, 2], segments)
        gap = _verify(path, footprint, discs, boxes, frame, heading0)
        return (path, segments, turn_radius_m, gap) if gap >= 0 else None
    points = _dedupe(states)
    if len(points) < 2:
        raise ScenarioError("path.goal", "start and goal are the same point")
    radius = turn_radius_m
    while radius >= MIN_CORNER_RADIUS_M:
        try:
            path = polyline(points, radius)
        except PathError:   # legs too short for these corner arcs
            radius *= 0.5
            continue
        gap = _verify(path, footprint, discs, boxes, frame, heading0)
        if gap >= 0:
            return path, [(float(a), float(b)) for a, b in zip(path._length, path._kappa)], radius, gap
        radius *= 0.5
    return None


def _dedupe(points):
    keep = [points[0]]
    for p in points[1:]:
        if np.hypot(*(p - keep[-1])) > 1e-6:
            keep.append(p)
    return np.array(keep)


def _verify(path, footprint, discs, boxes, frame, heading0) -> float:
    poses = formation_poses(path, frame, heading0, footprint.reach_m)
    return float(clearance(footprint, poses, discs, boxes).min())
