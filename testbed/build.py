"""From a Scenario to the pieces of a run: formation, path, coordinator, tracker, start poses, world.

``prepare`` does everything that needs no simulator (and is what ``validate`` runs, so a bad
scenario fails before anything is written); ``make_world`` adds the plant for the chosen
backend; ``testbed.runner.run`` wires them into a ``testbed.loop.Simulation``. The formation's
shapes and its constraint F are made in ``testbed.shapes``.

Conventions:
* Formation offsets are in the formation frame: x ahead along the path, y to the left. In
  the paper's translating frame the initial virtual vehicles are those offsets turned to the
  path's start heading (F of a rigid-body formation does not change under rotation); in the
  path frame they stay as they are and the frame turns with the path. With explicit
  ``robots.start`` poses the virtual vehicles start on the robots instead (ρ_i(0) = 0), and
  the descent on F forms the formation from there (the paper's Fig. 1).
* Carry: the plate starts centred over the robots' start centroid, turned to the path's start
  heading. Push: the virtual leader *is* the crate's centre — the formation is shifted back
  by half the crate's length, a robot radius and ``payload.gap``, so the robots start just
  behind the crate and the leader's path is the crate's path.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass

import numpy as np

import controllers as C
from testbed import registry
from testbed.errors import DisplayUnavailableError, ScenarioError
from testbed.scenario import Scenario
from testbed.shapes import build_formation, formation_offsets, swap_layout


@dataclass(frozen=True)
class Geometry:
    """The robot's dimensions the controllers and checks need (read from the URDF by name)."""

    body_radius_m: float
    deck_radius_m: float
    deck_height_m: float
    wheel_radius_m: float
    track_width_m: float


def robot_model(scenario: Scenario):
    """The scenario's robot: its URDF and the names of its parts (``testbed.worlds.robot.RobotModel``)."""
    from pathlib import Path

    from testbed.worlds.robot import RobotModel, robot_urdf_path

    robots, joints = scenario.robots, scenario.robots.joints
    if robots.urdf is not None and not Path(robots.urdf).is_file():
        raise ScenarioError("robots.urdf", f"no such file: {robots.urdf}")
    urdf = Path(robots.urdf).resolve() if robots.urdf is not None else robot_urdf_path()
    return RobotModel(urdf, joints.base_link, joints.left_wheel, joints.right_wheel, joints.deck)


@functools.cache
def robot_geometry(model=None) -> Geometry:
    """The robot's dimensions read from its URDF (``model`` None: the shipped robot)."""
    from testbed.worlds.robot import default_model, read_geometry

    model = model or default_model()
    try:
        g = read_geometry(model.urdf, model)
    except (ValueError, OSError, AttributeError, TypeError, SyntaxError) as exc:   # ET.ParseError is a SyntaxError
        field = "robots.urdf" if "joint" not in str(exc) else "robots.joints"
        raise ScenarioError(field, f"{model.urdf.name}: {exc}") from None
    return Geometry(g.body_radius_m, g.deck_radius_m, g.deck_height_m, g.wheel_radius_m, g.track_width_m)


@dataclass
class Setup:
    """Everything a run needs except the plant.

    The controllers (``coordinator``, ``tracker``, ``safety``) are whatever the scenario's
    sections made; observers (log, metrics, recorder, plots) read the scene's facts from here
    (``obstacles``, ``geometry``, ``payload_start``, ``goal``, ``path``, ``formation``), never
    from a controller.
    """

    scenario: Scenario
    formation: C.FormationConstraint
    path: C.ReferencePath
    coordinator: object                 # controllers.protocols.CoordinatorLaw
    tracker: object                     # controllers.protocols.TrackerLaw
    start_pose: np.ndarray              # (m, 3) x, y, heading rad
    payload_start: np.ndarray | None    # (3,) x, y, yaw of the payload's centre
    goal: np.ndarray | None             # (2,) where the payload centre should end
    geometry: Geometry
    safety: object = None               # controllers.protocols.SafetyFilter, or None
    robot: object = None                # testbed.worlds.robot.RobotModel (None: the shipped robot)
    types: dict = dataclasses.field(default_factory=dict)   # kind → the type name that made it (metrics.json)
    plan: object | None = None          # testbed.planning.Plan of a planned path (written as plan.json)

    @property
    def obstacles(self) -> np.ndarray:
        """(K, 3) x, y, radius of the round obstacles."""
        return np.array([[*o.at, o.radius] for o in self.scenario.obstacles if o.box is None],
                        dtype=float).reshape(-1, 3)

    @property
    def boxes(self) -> np.ndarray:
        """(B, 5) x, y, length_x, length_y (m), yaw (rad) of the box obstacles (walls)."""
        return scenario_boxes(self.scenario)

    @property
    def obstacle_fields(self) -> list[int]:
        """Scenario index of each clearance column: the round obstacles, then the boxes."""
        obstacles = self.scenario.obstacles
        return [k for k, o in enumerate(obstacles) if o.box is None] + [k for k, o in enumerate(obstacles) if o.box]

    @property
    def robot_radius(self) -> float:
        """The robot body's rim radius, m (what clearance and separation are measured from)."""
        return self.geometry.body_radius_m

    @property
    def limits(self) -> tuple[float, float]:
        """(v_max m/s, ω_max rad/s): what the loop saturates every tracker's command to."""
        return self.scenario.robots.max_speed, self.scenario.robots.max_turn_rate


def scenario_boxes(scenario: Scenario) -> np.ndarray:
    """(B, 5) box obstacles of a scenario: x, y, length_x, length_y (m), yaw (rad)."""
    return np.array([[*o.box.center, *o.box.size, np.radians(o.box.yaw)] for o in scenario.obstacles
                     if o.box is not None], dtype=float).reshape(-1, 5)


def build_path(scenario: Scenario, footprint=None) -> C.ReferencePath:
    """p0(s) of the scenario; a planned path needs the formation's footprint (``plan_for``)."""
    p = scenario.path
    if p.type == "planned":
        if footprint is None:
            raise ValueError("a planned path needs the formation's footprint: use build.plan_for")
        return plan_for(scenario, footprint).path
    try:
        if p.type == "polyline":
            return C.polyline(p.points, p.corner_radius)
        if p.type == "line":
            if len(p.points) != 2:
                raise ScenarioError("path.points", f"a line takes exactly 2 points [start, end], got {len(p.points)}")
            return C.straight(p.points[0], p.points[1])
        if p.type == "arc":
            return C.arc(p.center, p.radius, np.radians(p.start_angle), np.radians(p.sweep))
        if abs(abs(p.sweep) - 360.0) > 1e-9:
            raise ScenarioError("path.sweep", f"a circle sweeps ±360°, got {p.sweep:g}")
        return C.circle(p.center, p.radius, np.radians(p.start_angle), clockwise=p.sweep < 0)
    except C.PathError as exc:
        raise ScenarioError(_path_field(p.type, str(exc)), str(exc)) from None


def _path_field(kind: str, message: str) -> str:
    if "corner_radius" in message:
        return "path.corner_radius"
    if "radius" in message:
        return "path.radius"
    if "sweep" in message:
        return "path.sweep"
    return "path.points" if kind in ("polyline", "line") else "path.center"


def footprint_of(scenario: Scenario, offsets: np.ndarray, geometry: Geometry):
    """The formation and its payload as one body in the formation frame (testbed.planning.Footprint):
    the robots' discs at their slots, the plate over their centroid (carry) or the crate about the
    leader (push), inflated by path.margin."""
    from testbed.planning import Footprint

    payload = scenario.payload
    discs = np.column_stack([offsets, np.full(len(offsets), geometry.body_radius_m)])
    boxes = np.zeros((0, 5))
    if payload.mode != "none":
        centre = offsets.mean(axis=0) if payload.mode == "carry" else np.zeros(2)
        boxes = np.array([[centre[0], centre[1], payload.size[0], payload.size[1], 0.0]])
    return Footprint(discs, boxes, float(scenario.path.margin))


def plan_for(scenario: Scenario, footprint):
    """The planned path of a ``path: {type: planned}`` scenario (testbed.planning.Plan), cached: the
    same scenario and footprint plan once per process (validation and the run both ask)."""
    p = scenario.path
    discs = np.array([[*o.at, o.radius] for o in scenario.obstacles if o.box is None]).reshape(-1, 3)
    key = (p, scenario.formation.frame, scenario.seed, footprint.discs.tobytes(), footprint.boxes.tobytes(),
           footprint.margin, discs.tobytes(), scenario_boxes(scenario).tobytes())
    if key not in _PLANS:
        try:
            import ompl.geometric  # noqa: F401  (the planner's two dependencies, imported lazily below)
            import shapely.prepared  # noqa: F401

            from testbed.planning import plan_path
        except ImportError as exc:
            raise ScenarioError("path.type", f"planned paths need OMPL and shapely (pip install "
                                f"'formation-testbed[planning]'): {exc}") from None
        deg = np.radians
        _PLANS[key] = plan_path(
            footprint=footprint, obstacle_discs=discs, obstacle_boxes=scenario_boxes(scenario),
            start=(p.start[0], p.start[1], deg(p.start[2])), goal=(p.goal[0], p.goal[1], deg(p.goal[2])),
            frame=scenario.formation.frame, planner=p.planner, time_limit_s=p.time_limit,
            seed=scenario.seed if p.seed is None else p.seed, turn_radius_m=p.corner_radius, bounds=p.bounds)
        while len(_PLANS) > 16:
            _PLANS.pop(next(iter(_PLANS)))
    return _PLANS[key]


_PLANS: dict = {}


def _rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def prepare(scenario: Scenario, rng: np.random.Generator | None = None) -> Setup:
    """Formation, path, controllers and start poses; every check that needs no simulator.

    rng: the run's one generator, handed to the plug-in factories that ask for it (``context.rng``);
    None gives them a generator of their own seeded with the scenario's seed (``validate``).
    """
    robot = robot_model(scenario)
    geometry = robot_geometry(robot)
    if scenario.payload.mode == "carry" and robot.deck_joint is None:
        raise ScenarioError("robots.joints.deck", "payload mode carry needs robots with a deck")
    offsets, edges, distances = formation_offsets(scenario, np.random.default_rng(scenario.seed))
    offsets = np.array(offsets, dtype=float)
    _check_slots(scenario, offsets, geometry)
    payload = scenario.payload
    if payload.mode == "push":
        if scenario.formation.frame != "path":
            raise ScenarioError("formation.frame", "payload mode push needs frame: path (the formation must turn "
                                "with the path to stay behind the crate)")
        # the leader is the crate's centre: the front-most robots start a gap behind its rear face
        back = 0.5 * payload.size[0] + geometry.body_radius_m + payload.gap
        offsets[:, 0] -= offsets[:, 0].max() + back
        distances = None  # leader distances changed with the shift: derive everything from the offsets
    formation = build_formation(scenario, offsets, edges, distances)

    plan = None
    if scenario.path.type == "planned":
        plan = plan_for(scenario, footprint_of(scenario, offsets, geometry))
        path = plan.path
    else:
        path = build_path(scenario)
    # translating: a planned path's first leg need not point the formation's way, the start heading does
    heading0 = float(plan.formation_heading_rad if plan is not None else path.heading(0.0))
    frame = scenario.formation.frame
    if scenario.robots.start is not None or scenario.formation.shape == "swap":
        # virtual vehicles start where the robots are (ρ_i(0) = 0); F then descends from there
        if scenario.robots.start is not None:
            start = np.array(scenario.robots.start, dtype=float)
            start[:, 2] = np.radians(start[:, 2])
            start_field = "robots.start"
        else:   # swap: each robot at the far end of its arm, facing its slot
            start = swap_layout(scenario.robots.count, scenario.formation.spacing)[1]
            start[:, :2] = path.position(0.0) + start[:, :2] @ _rotation(heading0).T
            start[:, 2] += heading0
            start_field = "formation"
        initial = start[:, :2] - path.position(0.0)
        if frame == "path":
            initial = initial @ _rotation(heading0)
    else:
        initial = offsets @ _rotation(heading0).T if frame == "translating" else offsets
        start = None
        start_field = "formation"
    robots = scenario.robots
    context = registry.Context(
        num_robots=robots.count, control_dt=1.0 / scenario.rates.control_hz, max_speed=robots.max_speed,
        max_turn_rate=robots.max_turn_rate, robot_radius=geometry.body_radius_m,
        obstacles=tuple((float(o.at[0]), float(o.at[1]), float(o.radius)) for o in scenario.obstacles
                        if o.box is None),
        boxes=tuple(tuple(float(v) for v in b) for b in scenario_boxes(scenario)),
        rng=rng if rng is not None else np.random.default_rng(scenario.seed), payload_mode=payload.mode,
        formation=formation, path=path, frame=frame, offsets=offsets, initial_offsets=initial,
        start_pose=None if start is None else start.copy())
    coordinator = registry.build("coordinator", scenario.coordinator, context)
    if start is None:
        refs = coordinator.positions()
        start = np.column_stack([refs, np.full(len(refs), heading0)])
    context = dataclasses.replace(context, start_pose=start.copy())
    tracker = registry.build("tracker", scenario.tracker, context)
    safety = registry.build("safety", scenario.safety, context)

    payload_start = goal = None
    if payload.mode != "none":
        centre = start[:, :2].mean(axis=0) if payload.mode == "carry" else coordinator.leader()
        payload_start = np.array([centre[0], centre[1], heading0])
        goal = np.array(payload.goal if payload.goal is not None else path.position(path.length), dtype=float)
    setup = Setup(scenario, formation, path, coordinator, tracker, start, payload_start, goal, geometry, safety, robot,
                  {kind: getattr(scenario, kind).type for kind in registry.DEFAULT_TYPES}, plan)
    _check_start(setup, start_field)
    return setup


# the field that sets the slots' spacing, by formation shape
SLOT_FIELDS = {"polygon": "formation.side", "line": "formation.spacing", "grid": "formation.spacing",
               "swap": "formation.spacing", "offsets": "formation.offsets", "distances": "formation.distances"}


def _check_slots(scenario: Scenario, offsets: np.ndarray, geometry: Geometry) -> None:
    """Refuse a formation whose slots are no more than two robot radii apart (centre to centre),
    plus the barrier filter's ``margin`` when ``safety.type`` is ``barrier``: robots holding it
    would touch or overlap, or sit inside the distance the filter keeps between rims. A study that
    wants such a formation uses a smaller robot (``robots.urdf``). Where the robots start is
    ``_check_start``'s."""
    sep, (i, j) = min_separation(offsets)
    radius = geometry.body_radius_m
    margin = float(scenario.safety.get("margin", 0.0)) if scenario.safety.type == "barrier" else 0.0
    reach = 2 * radius + margin
    if sep <= reach * (1 + 1e-9):   # touching counts: no room left for any tracking error
        kept = f" + safety.margin {margin:.3g}" if margin else ""
        raise ScenarioError(SLOT_FIELDS[scenario.formation.shape],
                            f"formation slots {i} and {j} are {sep:.3g} m apart (centre to centre), not more than two "
                            f"robot radii{' plus the barrier margin' if margin else ''} (2 × {radius:.3g}{kept} = "
                            f"{reach:.3g} m): the robots would touch or overlap; space the formation wider or use a "
                            "smaller robot (robots.urdf)")


def _check_start(setup: Setup, start_field: str) -> None:
    scenario, geometry, start = setup.scenario, setup.geometry, setup.start_pose
    m = len(start)
    if m > 1:
        sep, (i, j) = min_separation(start[:, :2])
        if sep < 2 * geometry.body_radius_m:
            raise ScenarioError(start_field, f"robots {i} and {j} start {sep:.3g} m apart (centre to centre), closer "
                                f"than two robot radii ({2 * geometry.body_radius_m:.3g} m)")
    if len(scenario.obstacles):
        clearance = C.clearance(start[:, :2], setup.obstacles, setup.robot_radius, setup.boxes)
        i, k = np.unravel_index(np.argmin(clearance), clearance.shape)
        if clearance[i, k] < 0:
            raise ScenarioError(f"obstacles.{setup.obstacle_fields[k]}", f"overlaps robot {i} at its start pose "
                                f"({start[i, 0]:.3g}, {start[i, 1]:.3g})")
    payload = scenario.payload
    if payload.mode == "carry":
        x, y, yaw = setup.payload_start
        local = (start[:, :2] - [x, y]) @ _rotation(yaw)
        reach = np.abs(local) + geometry.deck_radius_m
        need = 2 * reach.max(axis=0)
        short = np.flatnonzero((reach[:, 0] > 0.5 * payload.size[0] + 1e-9) | (reach[:, 1] > 0.5 * payload.size[1] + 1e-9))
        if len(short):
            raise ScenarioError("payload.size", f"a {payload.size[0]:g} × {payload.size[1]:g} m plate does not cover "
                                f"robot {int(short[0])}'s deck; it needs at least {need[0]:.3g} × {need[1]:.3g} m")
        if payload.size[2] <= 0:
            raise ScenarioError("payload.size.2", "thickness must be > 0")
    if payload.mode != "none" and min(payload.size) <= 0:
        raise ScenarioError("payload.size", "every extent must be > 0")


def min_separation(points: np.ndarray) -> tuple[float, tuple[int, int]]:
    """Smallest centre-to-centre distance among points (N, 2) and the pair, by a sweep in x.

    Exact: points are sorted by x, and pairs k apart in that order are compared for k = 1, 2, …
    until no pair k apart is closer in x than the best distance found.
    """
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    if n < 2:
        return float("inf"), (0, 0)
    order = np.argsort(pts[:, 0], kind="stable")
    p = pts[order]
    best, pair = float("inf"), (0, 1)
    for k in range(1, n):
        gap_x = p[k:, 0] - p[:-k, 0]
        if gap_x.min() >= best:
            break
        d = np.hypot(gap_x, p[k:, 1] - p[:-k, 1])
        idx = int(np.argmin(d))
        if d[idx] < best:
            best, pair = float(d[idx]), (int(order[idx]), int(order[idx + k]))
    return best, tuple(sorted(pair))


def check(scenario: Scenario) -> None:
    """Every cross-field check that needs no simulator (raises ScenarioError)."""
    prepare(scenario)


# -- the plant and the loop ----------------------------------------------------------------------


def _kinematic_world(setup: Setup, gui: bool):
    from testbed.worlds import KinematicWorld

    return KinematicWorld(setup.start_pose, 1.0 / setup.scenario.rates.control_hz)


def _ideal_world(setup: Setup, gui: bool):
    from testbed.worlds import IdealWorld

    return IdealWorld(setup.start_pose, 1.0 / setup.scenario.rates.control_hz)


def _bullet_world(setup: Setup, gui: bool):
    if gui and not os.environ.get("DISPLAY"):
        raise DisplayUnavailableError("the PyBullet window needs a display, and DISPLAY is not set")
    from testbed.worlds.bullet import BulletWorld

    scenario, geometry = setup.scenario, setup.geometry
    robots = scenario.robots
    # wheel speed needed for v_max and ω_max at once, with margin: saturation in the loop decides
    wheel = (robots.max_speed + 0.5 * geometry.track_width_m * robots.max_turn_rate) / geometry.wheel_radius_m
    return BulletWorld(
        start_pose=setup.start_pose,
        physics_hz=scenario.rates.physics_hz,
        control_hz=scenario.rates.control_hz,
        payload=payload_spec(setup),
        obstacles=[tuple(o) for o in setup.obstacles],
        boxes=[tuple(b) for b in setup.boxes],
        gui=gui,
        max_wheel_speed_rad_s=max(20.0, 1.2 * wheel),
        robot=setup.robot,
    )


# the plant of each backend (testbed.worlds.BACKENDS names them)
WORLDS = {"pybullet": _bullet_world, "kinematic": _kinematic_world, "ideal": _ideal_world}


def make_world(setup: Setup, *, gui: bool = False):
    """The plant for the scenario's backend."""
    return WORLDS[setup.scenario.backend](setup, gui)


def payload_spec(setup: Setup):
    """The PyBullet payload of the scenario at its start placement, or None without one."""
    from testbed.worlds.bullet import PayloadSpec

    p = setup.scenario.payload
    if p.mode == "none":
        return None
    x, y, yaw = (float(v) for v in setup.payload_start)
    return PayloadSpec(p.mode, tuple(float(v) for v in p.size), float(p.mass), float(p.friction), x, y, yaw)


def course_error(setup: Setup):
    """For pushing: the crate's course error, added to ρ_a so the leader waits for the crate.

    In the path frame at the leader: the crate's lateral offset plus how far it lags behind
    the leader (a crate ahead of the leader is not an error: the robots catch up with it).
    """
    coordinator = setup.coordinator
    weight = setup.scenario.payload.course_weight

    def error(payload_pose):
        if payload_pose is None:
            return 0.0
        leader = coordinator.leader()
        theta = float(coordinator.path.heading(coordinator.s0))
        dx, dy = payload_pose[0] - leader[0], payload_pose[1] - leader[1]
        along = np.cos(theta) * dx + np.sin(theta) * dy
        across = -np.sin(theta) * dx + np.cos(theta) * dy
        return weight * (abs(across) + max(0.0, -along))

    return error
