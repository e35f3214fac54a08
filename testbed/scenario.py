"""Scenarios: typed dataclasses loaded from YAML (``yaml.safe_load`` only), checked, overridable.

A scenario file is a partial mapping; every missing field takes its default. Each field
declares its unit, default and a one-line description in its metadata, which is also where
the README's field reference comes from (``field_reference()``).

Errors are ``ScenarioError``: one line naming the file, the dotted field path and what is
wrong, e.g. ``error: bad.yaml: tracker.gamma: must be > 0, got -1``.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.resources
import math
import os
import re
import stat
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import yaml

from testbed import registry
from testbed.errors import ScenarioError
from testbed.worlds.kinematic import BACKENDS

_PLAIN_NAME = re.compile(r"[A-Za-z0-9._-]{1,100}")
_SCIENTIFIC = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")
DEFAULT_SCENARIO = "carry_triangle"
MAX_ROBOTS = 1_000_000   # 100× the largest team benchmarked (10,000 kinematic robots)
# YAML documents are refused past these (a scenario is a few levels deep and needs no large
# aliases): a "billion laughs" alias bomb of a few hundred bytes expands to gigabytes when the
# loaded data is copied, and a document nested thousands deep overflows the recursive parser
MAX_YAML_ALIAS_NODES = 10_000   # nodes that aliases may add to a document, expanded
MAX_YAML_DEPTH = 32


# spec and _section run when this module is imported (the dataclasses below call them), before
# mutation testing chooses a mutant, so mutmut cannot test them: "no mutate" (what they build,
# every field's default and metadata, is tested in tests/test_scenario_validation.py).
def spec(default=dataclasses.MISSING, *, doc: str, unit: str = "", check: str = "", choices=(), shape=None,  # pragma: no mutate
         factory=dataclasses.MISSING, kind: str | None = None):  # pragma: no mutate
    """A scenario field: its default, unit, description and the check its value must pass.

    check: "" | "positive" (> 0) | "nonnegative" (≥ 0) | "integer≥1".
    shape: for lists of numbers, e.g. (2,) or (None, 3) (None: any length ≥ 1).
    """
    meta = dict(doc=doc, unit=unit, check=check, choices=tuple(choices), shape=shape, kind=kind)  # pragma: no mutate
    if factory is not dataclasses.MISSING:  # pragma: no mutate
        return field(default_factory=factory, metadata=meta)  # pragma: no mutate
    return field(default=default, metadata=meta)  # pragma: no mutate


# -- the scenario ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Rates:
    physics_hz: int = spec(240, doc="physics step rate (pybullet backend)", unit="Hz", check="positive")
    control_hz: int = spec(48, doc="control rate; must divide physics_hz", unit="Hz", check="positive")


@dataclass(frozen=True)
class RobotJoints:
    base_link: str = spec("base_link", doc="the chassis link (its collision is the robot's footprint)")
    left_wheel: str = spec("left_wheel_joint", doc="the left driven wheel's continuous joint")
    right_wheel: str = spec("right_wheel_joint", doc="the right driven wheel's continuous joint")
    deck: Optional[str] = spec("deck_joint", doc="the passive turntable joint a carried plate rests on; null for a "
                               "robot without a deck (it can push, not carry)")


@dataclass(frozen=True)
class Robots:
    count: int = spec(3, doc="number of robots", check="integer≥1")
    start: Optional[tuple] = spec(None, doc="start pose [x, y, heading] per robot; default: on the formation at "
                                  "the path start, facing along the path", unit="m, m, deg", shape=(None, 3))
    max_speed: float = spec(0.5, doc="v_max, saturation of the forward speed", unit="m/s", check="positive")
    max_turn_rate: float = spec(2.0, doc="ω_max, saturation of the turn rate", unit="rad/s", check="positive")
    urdf: Optional[str] = spec(None, doc="a differential-drive robot of your own: its URDF file (relative to the "
                               "working directory); default the shipped robot (urdf/diff_drive.urdf)")
    joints: RobotJoints = spec(factory=lambda: RobotJoints(), doc="the names of the robot's parts in its URDF")


@dataclass(frozen=True)
class Formation:
    shape: str = spec("polygon", doc="polygon | line | grid | offsets | distances | swap (plus signs `spacing` apart "
                      "whose four robots start at the far ends and swap: every slot pinned, F = Σ‖x̃_i − a_i‖²)",
                      choices=("polygon", "line", "grid", "offsets", "distances", "swap"))
    side: float = spec(1.0, doc="side length of the regular polygon", unit="m", check="positive")
    spacing: float = spec(0.8, doc="neighbour spacing of line and grid; distance between the plus signs of swap",
                          unit="m", check="positive")
    axis: str = spec("lateral", doc="line across (lateral) or along the path", choices=("lateral", "along"))
    rows: Optional[int] = spec(None, doc="grid rows (default: as square as count allows)", check="integer≥1")
    offsets: Optional[tuple] = spec(None, doc="shape offsets: [x, y] of each robot about the virtual leader "
                                    "(x ahead along the path)", unit="m", shape=(None, 2))
    distances: Optional[tuple] = spec(None, doc="shape distances: [i, j, d_ij] rows", unit="-, -, m", shape=(None, 3))
    leader_distances: Optional[tuple] = spec(None, doc="shape distances: d_i, each robot's distance to the "
                                             "virtual leader", unit="m", shape=(None,))
    graph: str = spec("complete", doc="pairs constrained for polygon/line/offsets: complete | neighbours "
                      "(k nearest); grid always uses its triangulated neighbour graph",
                      choices=("complete", "neighbours"))
    neighbours: int = spec(6, doc="k of the k-nearest-neighbour graph", check="integer≥1")
    pair_weight: float = spec(1.0, doc="τ_ij, weight of the pair terms of F (§IV)", check="nonnegative")
    leader_weight: float = spec(1.0, doc="τ_i, weight of the leader-distance terms of F (§IV)", check="nonnegative")
    normalize_weights: bool = spec(False, doc="divide τ_ij by 4 d_ij² and τ_i by 4 d_i², so each term reads as a "
                                   "squared distance error (large formations)")
    frame: str = spec("translating", doc="translating (the paper: orientation free) | path (turns with the "
                      "path tangent)", choices=("translating", "path"))


PLANNERS = ("rrtconnect", "rrtstar", "bitstar", "prm")


@dataclass(frozen=True)
class PathSpec:
    type: str = spec("polyline", doc="line | arc | circle | polyline | planned (OMPL, through the obstacles)",
                     choices=("line", "arc", "circle", "polyline", "planned"))
    points: tuple = spec(factory=lambda: ((0.0, 0.0), (4.0, 0.0)), doc="polyline waypoints; line: [start, end]",
                         unit="m", shape=(None, 2))
    corner_radius: float = spec(0.8, doc="polyline corner arc radius; planned: the arcs' radius (frame path: the "
                                "turning radius of its Dubins curves; translating: the largest corner radius)",
                                unit="m", check="positive")
    center: tuple = spec((0.0, 0.0), doc="arc/circle centre", unit="m", shape=(2,))
    radius: float = spec(2.0, doc="arc/circle radius", unit="m", check="positive")
    start_angle: float = spec(-90.0, doc="arc/circle: angle of the start point about the centre", unit="deg")
    sweep: float = spec(180.0, doc="arc: swept angle, positive turns left; circle: ±360", unit="deg")
    start: Optional[tuple] = spec(None, doc="planned: the virtual leader's start [x, y, heading]", unit="m, m, deg",
                                  shape=(3,))
    goal: Optional[tuple] = spec(None, doc="planned: the leader's goal [x, y, heading] (translating: heading "
                                 "unused, the formation keeps the start heading)", unit="m, m, deg", shape=(3,))
    planner: str = spec("rrtstar", doc="planned: rrtconnect | rrtstar | bitstar | prm (frame path: rrtstar or "
                        "bitstar, forward Dubins curves)", choices=PLANNERS)
    time_limit: float = spec(10.0, doc="planned: search time at most; no path by then is an error", unit="s",
                             check="positive")
    margin: float = spec(0.05, doc="planned: clearance kept between the footprint (robots and payload) and "
                         "every obstacle", unit="m", check="nonnegative")
    seed: Optional[int] = spec(None, doc="planned: OMPL's seed (default: the scenario's seed)", check="nonnegative")
    bounds: Optional[tuple] = spec(None, doc="planned: where the leader may go [x_min, y_min, x_max, y_max] "
                                   "(default: around the obstacles, start and goal)", unit="m", shape=(4,))


@dataclass(frozen=True)
class Box:
    center: tuple = spec(doc="centre [x, y]", unit="m", shape=(2,))
    size: tuple = spec(doc="side lengths [along its own x, along its own y]", unit="m", shape=(2,))
    yaw: float = spec(0.0, doc="turn of its x axis from the world's x axis", unit="deg")


@dataclass(frozen=True)
class Obstacle:
    at: Optional[tuple] = spec(None, doc="round obstacle: centre [x, y]", unit="m", shape=(2,))
    radius: float = spec(0.25, doc="radius of the round obstacle", unit="m", check="positive")
    box: Optional[Box] = spec(None, doc="or a box obstacle (walls, doorways): {center, size, yaw}, 0.5 m tall")


@dataclass(frozen=True)
class Payload:
    mode: str = spec("none", doc="carry (on the decks) | push (on the ground) | none; simulated on the pybullet "
                     "backend only", choices=("carry", "push", "none"))
    size: tuple = spec((1.4, 1.4, 0.05), doc="box extents along the path, across, up", unit="m", shape=(3,))
    mass: float = spec(2.0, doc="box mass", unit="kg", check="positive")
    friction: float = spec(0.8, doc="box lateral friction coefficient", check="nonnegative")
    goal: Optional[tuple] = spec(None, doc="where the box centre should end; default the path end", unit="m",
                                 shape=(2,))
    goal_radius: float = spec(0.15, doc="the goal region: box centre within this distance of goal", unit="m",
                              check="positive")
    gap: float = spec(0.02, doc="push: start gap between the robots' rims and the crate", unit="m",
                      check="nonnegative")
    course_weight: float = spec(1.0, doc="push: weight of the crate's course error added to ρ_a", check="nonnegative")
    offset_correction: bool = spec(True, doc="carry: when the plate has slid on the decks, shift the formation's "
                                   "goal over the path's last metre so the plate ends on its goal")


ESTIMATORS = ("truth", "noisy", "ekf")


@dataclass(frozen=True)
class Sensing:
    estimator: str = spec("noisy", doc="what the controllers see: truth | noisy (the true pose plus Gaussian noise "
                          "of position_noise / heading_noise) | ekf (odometry + gyro fused with absolute fixes)",
                          choices=ESTIMATORS)
    position_noise: float = spec(0.0, doc="noisy: std of Gaussian position noise", unit="m", check="nonnegative")
    heading_noise: float = spec(0.0, doc="noisy: std of Gaussian heading noise", unit="rad", check="nonnegative")
    fix_rate: float = spec(5.0, doc="ekf: rate of the absolute pose fixes (overhead tracker, GPS-like), at "
                           "most the control rate; a fix comes at the first control step of each 1/fix_rate", unit="Hz",
                           check="positive")
    fix_noise: float = spec(0.05, doc="ekf: std of a fix's position", unit="m", check="nonnegative")
    fix_heading_noise: float = spec(0.05, doc="ekf: std of a fix's heading", unit="rad", check="nonnegative")
    fix_loss: float = spec(0.0, doc="ekf: probability that a fix is missing (dropout)", check="nonnegative")
    odometry_noise: float = spec(0.02, doc="ekf: std of the wheel encoders' speed, a fraction of the speed",
                                 check="nonnegative")
    gyro_noise: float = spec(0.01, doc="ekf: std of the gyro's yaw rate", unit="rad/s", check="nonnegative")


FAULT_TYPES = ("stall", "wheel_slip", "motor_weak", "wheel_noise", "push", "sensor_dropout", "fail")


@dataclass(frozen=True)
class Fault:
    type: str = spec(doc="stall | wheel_slip | motor_weak | wheel_noise | push | sensor_dropout | fail",
                     choices=FAULT_TYPES)
    at: float = spec(0.0, doc="start time", unit="s", check="nonnegative")
    duration: Optional[float] = spec(None, doc="how long it lasts; omitted: to the end (fail: always)", unit="s",
                                     check="positive")
    robot: Optional[int] = spec(None, doc="index of the robot it applies to (push: omitted = on the payload)",
                                check="nonnegative")
    wheel: str = spec("both", doc="wheel_slip: left | right | both", choices=("left", "right", "both"))
    friction: float = spec(0.05, doc="wheel_slip: the wheel's lateral friction while slipping (rolling friction "
                           "drops to 0)", check="nonnegative")
    torque: float = spec(0.1, doc="motor_weak: the wheel motors' torque limit", unit="N·m", check="nonnegative")
    std: float = spec(0.0, doc="wheel_noise: std of the multiplicative noise on each wheel's commanded speed",
                      check="nonnegative")
    bias: float = spec(0.0, doc="wheel_noise: bias on each wheel's commanded speed, a fraction of it")
    force: tuple = spec((0.0, 0.0, 0.0), doc="push: force [fx, fy, fz] in the world frame", unit="N", shape=(3,))


@dataclass(frozen=True)
class Communication:
    delay: float = spec(0.0, doc="latency of every message, rounded to whole control steps", unit="s",
                        check="nonnegative")
    loss: float = spec(0.0, doc="probability that a message is lost (long-run rate); below 1", check="nonnegative")
    model: str = spec("bernoulli", doc="loss model: bernoulli (independent) | gilbert_elliott (bursts)",
                      choices=("bernoulli", "gilbert_elliott"))
    burst: float = spec(1.0, doc="gilbert_elliott: mean length of a burst of losses", unit="messages",
                        check="positive")
    range: Optional[float] = spec(None, doc="links longer than this drop (robot to the coordinator, which sits at "
                                  "the virtual leader); omitted: unlimited", unit="m", check="positive")


@dataclass(frozen=True)
class Recorder:
    video: bool = spec(True, doc="write video.<format> of the run")
    camera: str = spec("follow", doc="follow (smoothed centroid, from behind and above) | overhead (straight down "
                       "over the smoothed centroid) | top (whole path) | fixed (eye, target)",
                       choices=("follow", "overhead", "top", "fixed"))
    width: int = spec(640, doc="frame width", unit="px", check="integer≥1")
    height: int = spec(480, doc="frame height", unit="px", check="integer≥1")
    fps: float = spec(30.0, doc="video frame rate", unit="1/s", check="positive")
    format: str = spec("mp4", doc="mp4 (H.264, fragmented while written) | webm (VP9)", choices=("mp4", "webm"))
    renderer: str = spec("tiny", doc="tiny (TinyRenderer, ~150 MB a process) | egl (faster at large sizes; Mesa "
                         "llvmpipe costs ~450 MB a process) | auto (egl where it loads, else tiny)",
                         choices=("auto", "tiny", "egl"))
    speed: float = spec(1.0, doc="fast-forward factor: video seconds = simulated seconds / speed", check="positive")
    overlays: bool = spec(True, doc="draw path, leader, references, edges, d_OA circles and a status line")
    workers: int = spec(2, doc="render worker processes (0: render in the main process)", check="nonnegative")
    snapshots: tuple = spec((), doc="times of PNG snapshots", unit="s", shape=(None,))
    eye: Optional[tuple] = spec(None, doc="fixed camera position", unit="m", shape=(3,))
    target: Optional[tuple] = spec(None, doc="fixed camera target", unit="m", shape=(3,))
    view_height: float | None = spec(None, doc="follow and overhead cameras: the ground the image's height spans "
                                     "at the camera's target; null: about 3 formation radii (follow), 2.2 (overhead)",
                                     unit="m", check="positive")


@dataclass(frozen=True)
class Completion:
    tolerance: float = spec(0.05, doc="settled: every ρ_i and the shape error at most this", unit="m",
                            check="positive")
    payload_speed: float = spec(0.01, doc="payload at rest: its speed at most this", unit="m/s", check="positive")


@dataclass(frozen=True)
class Section:
    """A plug-in section (``coordinator``, ``tracker``, ``safety``): the factory's ``type`` name and
    its keyword parameters, every default filled in (``testbed.registry``).

    Parameters read as attributes (``scenario.tracker.gamma``); ``params`` keeps them in the
    factory's order, as (name, value) pairs so the scenario stays hashable.
    """

    kind: str
    type: str
    params: tuple = ()

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        for key, value in self.__dict__.get("params", ()):
            if key == name:
                return value
        raise AttributeError(f"{self.__dict__.get('kind', 'section')} type {self.__dict__.get('type')!r} has no "
                             f"parameter {name!r}")

    def get(self, name, default=None):
        return dict(self.params).get(name, default)

    def to_dict(self) -> dict:
        return {"type": self.type, **{k: _plain(v) for k, v in self.params}}


def _section(kind: str):
    """A default section: the kind's default type with every parameter at its default."""
    return lambda: _build_section(kind, {}, kind)  # pragma: no mutate (runs at import: see spec)


@dataclass(frozen=True)
class Scenario:
    name: str = spec("scenario", doc="name, used for the results directory (letters, digits, . _ -)")
    description: str = spec("", doc="one line shown by `list`")
    seed: int = spec(0, doc="seed of the run's one random generator (sensor noise draws from it)", check="nonnegative")
    backend: str = spec("pybullet", doc=" | ".join(BACKENDS), choices=BACKENDS)
    duration: float = spec(60.0, doc="simulated time at most; the run ends earlier once completed", unit="s",
                           check="positive")
    rates: Rates = spec(factory=Rates, doc="physics and control rates")
    robots: Robots = spec(factory=Robots, doc="the robots")
    formation: Formation = spec(factory=Formation, doc="the formation constraint F")
    coordinator: Section = spec(factory=_section("coordinator"), kind="coordinator", doc="the coordination layer: type (paper | "
                                "leader_follower | package.module:factory) and its parameters (§II gains for paper)")
    path: PathSpec = spec(factory=PathSpec, doc="the virtual leader's path p0(s)")
    tracker: Section = spec(factory=_section("tracker"), kind="tracker", doc="the tracking layer: type (paper | kanayama | "
                            "proportional | package.module:factory) and its parameters (Algorithm III.1, §IV.A for paper)")
    obstacles: tuple = spec((), doc="obstacles: round [{at, radius}] or boxes [{box: {center, size, yaw}}]")
    payload: Payload = spec(factory=Payload, doc="the shared box")
    sensing: Sensing = spec(factory=Sensing, doc="what the controllers see of the robots' state")
    communication: Communication = spec(factory=Communication, doc="the links between the robots and the "
                                        "coordinator (ρ_i up, x_id and ẋ_id down); default perfect")
    faults: tuple = spec((), doc="timed faults [{type, at, duration, robot, ...}]")
    recorder: Recorder = spec(factory=Recorder, doc="video, camera, snapshots")
    completion: Completion = spec(factory=Completion, doc="when a run counts as completed")
    paper_figure: str = spec("none", doc="also draw the paper's figure of this kind: fig1 (the formation at "
                             "moments along the path) | fig2 (robots splitting round an obstacle) | none",
                             choices=("none", "fig1", "fig2"))
    safety: Section = spec(factory=_section("safety"), kind="safety", doc="a safety filter after the tracker: type (none | barrier | "
                           "package.module:factory) and its parameters")

    def to_dict(self) -> dict:
        """Plain YAML-ready mapping with every field filled in."""
        return _plain({f.name: _as_plain(getattr(self, f.name)) for f in dataclasses.fields(self)})

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None, width=100, allow_unicode=True)

    def replace(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)


# list-of-dataclass fields: the element type (typing cannot say it of a tuple field simply)
ELEMENT_TYPES = {(Scenario, "obstacles"): Obstacle, (Scenario, "faults"): Fault}


def _as_plain(value):
    if isinstance(value, Section):
        return value.to_dict()
    if dataclasses.is_dataclass(value):
        return {f.name: _as_plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple)):
        return [_as_plain(v) for v in value]
    return value


def _plain(value):
    """Dataclass dict → YAML-ready: tuples become lists."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# -- loading -------------------------------------------------------------------------------------


class YAMLLimitError(yaml.YAMLError):
    """A YAML document refused before it is built: aliases that expand too far, or nesting too deep."""


def safe_load_yaml(text: str):
    """``yaml.safe_load`` that first refuses alias bombs and deep nesting (``YAMLLimitError``).

    The document is composed into its node graph (aliases are shared nodes there, nothing is
    expanded yet), the graph's expanded size and depth are counted without recursion, and
    only then are the Python objects constructed.
    """
    # libyaml's parser (when PyYAML has it) is fast and refuses nesting past 1000 levels itself;
    # the pure-Python scanner takes seconds on a few thousand open brackets
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise YAMLLimitError(f"nested too deeply (a scenario is at most {MAX_YAML_DEPTH} levels deep)") from None
        if node is None:
            return None
        _check_node_graph(node)
        try:
            return loader.construct_document(node)
        except ValueError as exc:   # PyYAML's constructors: an integer of more than 4300 digits (Python's
            # limit on int from text), a date that does not exist (2024-13-01)
            raise yaml.constructor.ConstructorError(problem=f"cannot read a value: {str(exc).split(';')[0]}") from None
    finally:
        loader.dispose()


def _check_node_graph(root) -> None:
    """Refuse a composed YAML node graph whose expansion adds more than MAX_YAML_ALIAS_NODES
    nodes, that is deeper than MAX_YAML_DEPTH, or that refers to itself."""
    size: dict[int, int] = {}    # id(node) → nodes in its expansion
    depth: dict[int, int] = {}
    stack = [(root, False)]
    active: set[int] = set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = ([c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode)
                    else node.value if isinstance(node, yaml.SequenceNode) else [])
        if done:
            active.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            depth[key] = 1 + max((depth[id(c)] for c in children), default=0)
            if depth[key] > MAX_YAML_DEPTH:
                raise YAMLLimitError(f"nested more than {MAX_YAML_DEPTH} levels deep")
            continue
        if key in size:
            continue
        if key in active:
            raise YAMLLimitError("an alias refers to the node that contains it (a recursive structure)")
        active.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in size)
        if len(active) > MAX_YAML_DEPTH:
            raise YAMLLimitError(f"nested more than {MAX_YAML_DEPTH} levels deep")
    added = size[id(root)] - len(size)
    if added > MAX_YAML_ALIAS_NODES:
        raise YAMLLimitError(f"aliases expand to {size[id(root)]:,} nodes from {len(size):,} written (at most "
                             f"{MAX_YAML_ALIAS_NODES:,} more allowed); write the values out instead")


def scenario_library() -> dict[str, Path]:
    """The embedded scenarios: name → file (package data ``testbed/scenarios/*.yaml``)."""
    root = importlib.resources.files("testbed.scenarios")
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".yaml")}


def resolve_source(name_or_path: str | Path | None) -> Path:
    """A scenario name from the library, or a path to a YAML file (a regular file: not a
    directory, FIFO or device, which are named as such)."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    candidate = Path(name_or_path)
    label = _short(str(candidate))
    try:
        info = candidate.stat()
    except (FileNotFoundError, NotADirectoryError):
        info = None
    except OSError as exc:   # a name too long for the file system, a loop of links, ...
        raise ScenarioError("(file)", f"cannot use this path: {exc.strerror}", label) from None
    if info is not None:
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError("(file)", f"is {_file_kind(info.st_mode)}, not a scenario file", label)
        return candidate
    if candidate.suffix in (".yaml", ".yml") or os.sep in str(name_or_path):
        raise ScenarioError("(file)", "no such file", label)
    library = scenario_library()
    if str(name_or_path) in library:
        return library[str(name_or_path)]
    hint = difflib.get_close_matches(str(name_or_path), library, n=1)
    suffix = f" (did you mean {hint[0]!r}?)" if hint else f"; known: {', '.join(sorted(library))}"
    raise ScenarioError("(scenario)", f"no scenario or file named {_short(str(name_or_path))!r}{suffix}", label)


def _file_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def _short(text: str, limit: int = 80) -> str:
    """A user's text shortened for an error line (a 300-character name stays one readable line)."""
    return text if len(text) <= limit else f"{text[:limit - 21]}…({len(text)} characters)"


def source_label(name_or_path: str | Path | None) -> str:
    """How error lines name a scenario: the library name, or the file as given."""
    source = resolve_source(name_or_path)
    return str(source) if source.parent != Path(str(importlib.resources.files("testbed.scenarios"))) else source.stem


def load_scenario(name_or_path: str | Path | None = None, overrides: dict | list | None = None, **changes) -> Scenario:
    """Load a scenario by library name or file path, apply overrides, fill defaults, validate.

    overrides: {"tracker.gamma": 4, "obstacles.0.radius": 0.3, ...} (values as Python objects)
        or a list of "key.path=yaml-value" strings as given to ``--set``.
    changes: top-level shortcuts, e.g. seed=3, backend="kinematic".
    """
    source = resolve_source(name_or_path)
    label = source_label(source)
    try:
        text = source.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("(file)", f"cannot read: {exc}", label) from None
    try:
        data = safe_load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError("(yaml)", f"{where}{problem}", label) from None
    if data is None:
        raise ScenarioError("(file)", f"is empty (no fields); to run the defaults give no scenario, or name one "
                            f"like {DEFAULT_SCENARIO}", label)
    try:
        return scenario_from_dict(data, overrides=overrides, **changes)
    except ScenarioError as exc:
        raise exc.with_source(label) from None


def scenario_from_dict(data: Any, overrides: dict | list | None = None, **changes) -> Scenario:
    """Build and validate a scenario from a plain mapping (what YAML gives)."""
    if not isinstance(data, dict):
        raise ScenarioError("(top level)", f"must be a mapping of fields, got {type(data).__name__}")
    data = _deep_copy(data)
    for key, value in _types_first(parse_overrides(overrides)):
        apply_override(data, key, value)
    for key, value in changes.items():
        if value is not None:
            apply_override(data, key, value)
    scenario = _build(Scenario, data, "")
    validate(scenario)
    return scenario


def _types_first(overrides: dict) -> list:
    """The overrides in their order, except that a plug-in section's ``type`` comes before the
    section's parameters: ``--set tracker.gamma=4 --set tracker.type=paper`` keeps γ = 4, and a
    parameter the new type does not have is refused instead of dropped."""
    items = list(overrides.items())
    is_type = [key.count(".") == 1 and key.endswith(".type") and key.split(".")[0] in registry.DEFAULT_TYPES
               for key, _ in items]
    return [item for item, t in zip(items, is_type) if t] + [item for item, t in zip(items, is_type) if not t]


def parse_overrides(overrides) -> dict:
    """--set strings ("a.b=value", value parsed as YAML) or a mapping → {dotted key: value}."""
    if overrides is None:
        return {}
    if isinstance(overrides, dict):
        return dict(overrides)
    parsed = {}
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item}", "expected key.path=value")
        key, text = item.split("=", 1)
        try:
            parsed[key.strip()] = safe_load_yaml(text)
        except YAMLLimitError as exc:
            raise ScenarioError(key.strip(), f"value refused: {exc}") from None
        except yaml.YAMLError:
            raise ScenarioError(key.strip(), f"cannot parse value {text!r} (--set takes YAML values)") from None
    return parsed


def apply_override(data: dict, key: str, value) -> None:
    """Set a dotted path in the raw mapping; list items by index (``obstacles.0.radius``).

    Missing intermediate mappings are created from the defaults, so ``payload.goal=[1, 2]``
    works on a file that has no ``payload`` section.
    """
    parts = key.split(".")
    node: Any = data
    cls: Any = Scenario   # the dataclass that ``node`` holds (or a list's element type), None for plain lists
    for depth, part in enumerate(parts):
        here = ".".join(parts[: depth + 1])
        last = depth == len(parts) - 1
        if isinstance(node, list):
            try:   # isdigit() alone passes '--1' and '²', which int() refuses
                index = int(part) if part.lstrip("-").isdigit() else None
            except ValueError:
                index = None
            if index is None:
                raise ScenarioError(here, f"is a list item: expected an index, got {part!r}")
            if not -len(node) <= index < len(node):
                raise ScenarioError(here, f"index {index} is out of range: the list has {len(node)} items "
                                    f"(to add items, set the whole list: --set {'.'.join(parts[:depth])}=[...])")
            if last:
                node[index] = value
                return
            if node[index] is None or (cls is not None and not isinstance(node[index], dict)):
                node[index] = {}
            node = node[index]
            continue
        if not isinstance(node, dict):
            raise ScenarioError(here, f"{'.'.join(parts[:depth]) or 'the scenario'} has no fields to set")
        if isinstance(cls, str):   # inside a plug-in section of this kind: the factory's parameters
            if part == "type" and last:
                # a new type starts its section afresh from that type's defaults (the old type's
                # parameters mean nothing to it): what a sweep over tracker.type needs; the same
                # type keeps the parameters already set
                if value != node.get("type", registry.DEFAULT_TYPES[cls]):
                    node.clear()
                node["type"] = value
                return
            type_name = node.get("type", registry.DEFAULT_TYPES[cls])
            factory = registry.factory_for(cls, type_name, f"{'.'.join(parts[:depth])}.type")
            names = list(registry.schema(factory).parameters)
            if part not in names and part != "type":
                raise ScenarioError(here, _unknown(part, names) + f" (of {cls} type {type_name!r})")
            if last:
                node[part] = value
                return
            child = node.get(part)
            if not isinstance(child, (dict, list)):
                raise ScenarioError(here, "has no items to set: give the whole value")
            node, cls = child, None
            continue
        if cls is not None:
            names = [f.name for f in dataclasses.fields(cls)]
            if part not in names:
                raise ScenarioError(here, _unknown(part, names))
        if last:
            node[part] = value
            return
        child_cls = typing.get_type_hints(cls)[part] if cls is not None else None
        element = ELEMENT_TYPES.get((cls, part))
        child = node.get(part)
        if child is None:
            default = _default_of(cls, part) if cls is not None else None
            if default is None and not dataclasses.is_dataclass(child_cls):
                raise ScenarioError(here, f"is not set, so it has no items yet: give the whole list, --set {here}=[...]")
            child = _deep_copy(default) if isinstance(default, (dict, list, tuple)) else {}
        elif isinstance(child, tuple):
            child = list(child)
        node[part] = child
        node = child
        if child_cls is Section:
            cls = {f.name: f for f in dataclasses.fields(cls)}[part].metadata["kind"]
        else:
            cls = child_cls if dataclasses.is_dataclass(child_cls) else element


def _default_of(cls, name):
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
        return _plain(_as_plain(value)) if dataclasses.is_dataclass(value) else value
    return None


def _deep_copy(value):
    if isinstance(value, dict):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_deep_copy(v) for v in value]
    return value


def _unknown(name, known) -> str:
    hint = difflib.get_close_matches(str(name), known, n=1)
    return "unknown field" + (f" (did you mean {hint[0]!r}?)" if hint else f"; fields here: {', '.join(known)}")


def _build(cls, data: Any, path: str):
    """Typed conversion of a raw mapping into dataclass ``cls``, naming the field on error."""
    where = path or "(top level)"
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(where, f"must be a mapping, got {_kind(data)}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            raise ScenarioError(_join(path, str(key)), _unknown(key, list(fields)))
    hints = typing.get_type_hints(cls)
    values = {}
    for name, f in fields.items():
        fpath = _join(path, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(fpath, "required field is missing")
            continue
        values[name] = _convert(hints[name], data[name], fpath, f.metadata, (cls, name))
    try:
        return cls(**values)
    except TypeError as exc:  # a required field of a nested item
        raise ScenarioError(where, str(exc)) from None


def _build_section(kind: str, data: Any, path: str) -> Section:
    """A plug-in section from its raw mapping: ``type`` resolved to a factory, the other keys
    checked against the factory's keyword parameters (``testbed.registry.schema``)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(path, f"must be a mapping with a type and its parameters, got {_kind(data)}")
    type_name = data.get("type", registry.DEFAULT_TYPES[kind])
    if not isinstance(type_name, str):
        raise ScenarioError(_join(path, "type"), f"must be text (a built-in name or 'package.module:factory'), got "
                            f"{_kind(type_name)} {type_name!r}")
    factory = registry.factory_for(kind, type_name, _join(path, "type"))
    parameters = registry.schema(factory).parameters
    for key in data:
        if key != "type" and key not in parameters:
            raise ScenarioError(_join(path, str(key)), _unknown(key, list(parameters)) + f" (of {kind} type {type_name!r})")
    values = []
    for name, p in parameters.items():
        fpath = _join(path, name)
        if name in data:
            meta = dataclasses.asdict(p.meta)
            value = (_convert(p.annotation, data[name], fpath, meta, None) if p.annotation not in (None, typing.Any)
                     else _frozen(data[name]))
        elif p.default is dataclasses.MISSING:
            raise ScenarioError(fpath, f"required parameter of {kind} type {type_name!r} is missing")
        else:
            value = _frozen(p.default)
        values.append((name, value))
    return Section(kind, type_name, tuple(values))


def _frozen(value):
    """Plain YAML data made hashable: lists become tuples, mappings tuples of pairs."""
    if isinstance(value, dict):
        return tuple((k, _frozen(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _kind(value) -> str:
    if value is None:
        return "nothing (null)"
    return {bool: "true/false", int: "an integer", float: "a number", str: "text", list: "a list",
            dict: "a mapping"}.get(type(value), type(value).__name__)


def _convert(hint, value, path: str, meta, owner):
    origin = typing.get_origin(hint)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _convert(args[0], value, path, meta, owner)
    if hint is Section:
        return _build_section(meta["kind"], value, path)
    if dataclasses.is_dataclass(hint):
        return _build(hint, value, path)
    element = ELEMENT_TYPES.get(owner)
    if element is not None:
        if not isinstance(value, list):
            raise ScenarioError(path, f"must be a list, got {_kind(value)}")
        return tuple(_build(element, item, f"{path}.{i}") for i, item in enumerate(value))
    if hint is tuple or (owner is None and typing.get_origin(hint) in (tuple, list)):
        return _numbers(value, path, meta.get("shape"))
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(path, f"must be true or false, got {_kind(value)} {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ScenarioError(path, f"must be an integer, got {_kind(value)} {value!r}")
        _check_number(value, path, meta)
        return value
    if hint is float:
        if isinstance(value, str) and _SCIENTIFIC.fullmatch(value.strip()):
            value = float(value)   # YAML 1.1 reads 1e-9 (no dot) as text; it is plainly a number
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(path, f"must be a number, got {_kind(value)} {value!r}")
        value = _float(value, path)
        _check_number(value, path, meta)
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(path, f"must be text, got {_kind(value)} {value!r}")
        choices = meta.get("choices") or ()
        if choices and value not in choices:
            hint_ = difflib.get_close_matches(value, choices, n=1)
            extra = f" (did you mean {hint_[0]!r}?)" if hint_ else ""
            raise ScenarioError(path, f"must be one of {' | '.join(choices)}, got {value!r}{extra}")
        return value
    if owner is None:   # a plug-in parameter with an annotation the loader does not check
        return _frozen(value)
    raise ScenarioError(path, f"unsupported field type {hint}")  # pragma: no cover - a bug in this module


def _float(value, path) -> float:
    """A YAML int or float as a float; an integer beyond the float range is an error, not an OverflowError."""
    try:
        return float(value)
    except OverflowError:
        raise ScenarioError(path, f"must be finite, got an integer of {len(str(abs(value)))} digits") from None


def _check_number(value, path, meta):
    if isinstance(value, float) and not math.isfinite(value):   # ints are finite (and may not fit a float)
        raise ScenarioError(path, f"must be finite, got {value}")
    check = meta.get("check", "")
    if check == "positive" and not value > 0:
        raise ScenarioError(path, f"must be > 0, got {_g(value)}")
    if check == "nonnegative" and not value >= 0:
        raise ScenarioError(path, f"must be ≥ 0, got {_g(value)}")
    if check == "integer≥1" and not value >= 1:
        raise ScenarioError(path, f"must be an integer ≥ 1, got {_g(value)}")


def _g(value) -> str:
    """A number for an error line, ``:g`` style; an integer beyond the float range (which ``:g``
    cannot format) by its number of digits."""
    try:
        return f"{value:g}"
    except OverflowError:
        return f"an integer of {len(str(abs(value)))} digits"


def _numbers(value, path, shape):
    """A (nested) list of finite numbers of the declared shape, as nested tuples."""
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(path, f"must be a list, got {_kind(value)} {value!r}")
    shape = shape or (None,)
    if len(shape) == 2:
        if not value and shape[0] is None:
            return ()
        rows = []
        for i, row in enumerate(value):
            rows.append(_numbers(row, f"{path}.{i}", shape[1:]))
        return tuple(rows)
    (length,) = shape
    if length is not None and len(value) != length:
        raise ScenarioError(path, f"must have {length} numbers, got {len(value)}")
    out = []
    for i, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise ScenarioError(f"{path}.{i}", f"must be a number, got {_kind(item)} {item!r}")
        item = _float(item, f"{path}.{i}")
        if not math.isfinite(item):
            raise ScenarioError(f"{path}.{i}", f"must be finite, got {item}")
        out.append(item)
    return tuple(out)


# -- validation across fields -------------------------------------------------------------------


def validate(scenario: Scenario) -> None:
    """Checks that need more than one field. Raises ScenarioError naming the field."""
    if not _PLAIN_NAME.fullmatch(scenario.name) or scenario.name in (".", ".."):
        raise ScenarioError("name", f"must be a plain name of letters, digits, '.', '_' or '-' (it names the results "
                            f"directory), got {scenario.name!r}")
    rates = scenario.rates
    if rates.physics_hz % rates.control_hz:
        raise ScenarioError("rates.control_hz", f"must divide physics_hz ({rates.physics_hz}), got {rates.control_hz}")
    robots = scenario.robots
    if robots.count > MAX_ROBOTS:
        raise ScenarioError("robots.count", f"at most {MAX_ROBOTS:,} robots (every per-robot array is built "
                            f"before the run), got {robots.count:,}")
    if robots.start is not None and len(robots.start) != robots.count:
        raise ScenarioError("robots.start", f"has {len(robots.start)} poses for {robots.count} robots")
    recorder = scenario.recorder
    if recorder.camera == "fixed" and (recorder.eye is None or recorder.target is None):
        raise ScenarioError("recorder.eye" if recorder.eye is None else "recorder.target",
                            "camera: fixed needs both recorder.eye and recorder.target")
    for name in ("width", "height"):
        if recorder.video and getattr(recorder, name) % 2:
            raise ScenarioError(f"recorder.{name}", f"must be even for video (4:2:0 codecs), got {getattr(recorder, name)}")
    if any(t < 0 for t in recorder.snapshots):
        raise ScenarioError("recorder.snapshots", "times must be ≥ 0")
    for k, obstacle in enumerate(scenario.obstacles):
        if (obstacle.at is None) == (obstacle.box is None):
            raise ScenarioError(f"obstacles.{k}.at" if obstacle.at is None else f"obstacles.{k}.box",
                                "an obstacle is round (at, radius) or a box (box), one of the two")
        if obstacle.box is not None and min(obstacle.box.size) <= 0:
            raise ScenarioError(f"obstacles.{k}.box.size", f"side lengths must be > 0, got {list(obstacle.box.size)}")
    path = scenario.path
    if path.type == "planned":
        for name in ("start", "goal"):
            if getattr(path, name) is None:
                raise ScenarioError(f"path.{name}", "type: planned needs the leader's start and goal [x, y, heading]")
        if path.bounds is not None and not (path.bounds[0] < path.bounds[2] and path.bounds[1] < path.bounds[3]):
            raise ScenarioError("path.bounds", "must be [x_min, y_min, x_max, y_max] with min < max")
    _check_realism(scenario)


# the faults a plant without wheels, contact or forces cannot show
BULLET_ONLY_FAULTS = ("wheel_slip", "motor_weak", "push")
ROBOT_FAULTS = ("stall", "wheel_slip", "motor_weak", "wheel_noise", "sensor_dropout", "fail")


def _check_realism(scenario: Scenario) -> None:
    """Sensing, communication and fault fields that only make sense together."""
    s = scenario.sensing
    control_hz = scenario.rates.control_hz
    if s.estimator == "ekf":
        if s.fix_rate > control_hz:
            raise ScenarioError("sensing.fix_rate", f"must be at most the control rate ({control_hz} Hz), "
                                f"got {s.fix_rate:g}")
    if not s.fix_loss < 1:
        raise ScenarioError("sensing.fix_loss", f"must be below 1, got {s.fix_loss:g}")
    c = scenario.communication
    if not c.loss < 1:
        raise ScenarioError("communication.loss", f"must be below 1, got {c.loss:g}")
    if c.burst < 1:
        raise ScenarioError("communication.burst", f"must be ≥ 1 message, got {c.burst:g}")
    m = scenario.robots.count
    for k, f in enumerate(scenario.faults):
        where = f"faults.{k}"
        if f.robot is not None and f.robot >= m:
            raise ScenarioError(f"{where}.robot", f"robot index must be 0..{m - 1}, got {f.robot}")
        if f.type in ROBOT_FAULTS and f.robot is None:
            raise ScenarioError(f"{where}.robot", f"a {f.type} fault needs the robot it applies to")
        if f.type == "fail" and f.duration is not None:
            raise ScenarioError(f"{where}.duration", "a failed robot stays failed: omit duration")
        if scenario.backend != "pybullet" and f.type in BULLET_ONLY_FAULTS:
            raise ScenarioError(f"{where}.type", f"{f.type} needs the pybullet backend (wheels, contact and forces), "
                                f"not {scenario.backend}")
        if f.type == "push" and f.robot is None and scenario.payload.mode == "none":
            raise ScenarioError(f"{where}.robot", "a push without a robot acts on the payload, and there is none")


def field_reference() -> str:
    """The README's field table: every field with its unit, default and description."""
    rows = ["| field | unit | default | description |", "|---|---|---|---|"]

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            name = _join(prefix, f.name)
            if hints[f.name] is Section:
                section(f.metadata["kind"], name, f.metadata["doc"])
                continue
            if dataclasses.is_dataclass(hints[f.name]):
                walk(hints[f.name], name)
                continue
            inner = [a for a in typing.get_args(hints[f.name]) if dataclasses.is_dataclass(a)]
            if inner:   # an optional section: its own row, then its fields
                rows.append(f"| `{name}` | | `null` | {f.metadata['doc'].replace('|', '/')} |")
                walk(inner[0], name)
                continue
            element = ELEMENT_TYPES.get((cls, f.name))
            if element is not None:
                rows.append(f"| `{name}` | | `[]` | {f.metadata['doc']} |")
                walk(element, f"{name}.N")
                continue
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = "(required)"
            shown = "(required)" if default == "(required)" else yaml.safe_dump(_plain(default), default_flow_style=True).strip()
            shown = shown.removesuffix("\n...").removesuffix(" ...")
            rows.append(f"| `{name}` | {f.metadata.get('unit', '')} | `{shown}` | {f.metadata['doc'].replace('|', '/')} |")

    def section(kind, name, doc):
        rows.append(f"| `{name}.type` | | `{registry.DEFAULT_TYPES[kind]}` | {doc.replace('|', '/')} |")
        for type_name in registry.builtin_names(kind):
            for p in registry.schema(registry.factory_for(kind, type_name)).parameters.values():
                shown = yaml.safe_dump(_plain(p.default), default_flow_style=True).strip()
                shown = shown.removesuffix("\n...").removesuffix(" ...")
                doc_ = p.meta.doc.replace("|", "/")
                rows.append(f"| `{name}.{p.name}` | {p.meta.unit} | `{shown}` | type {type_name}: {doc_} |")

    walk(Scenario, "")
    return "\n".join(rows)
