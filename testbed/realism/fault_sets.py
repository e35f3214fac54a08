"""Fault sets: what a campaign draws one trial's faults from (``campaign --faults NAME|FILE``).

A fault set is a mapping (the YAML file's, or a named one here) of

* ``faults``: a list of fault entries, each a scenario ``faults:`` entry whose numbers may be
  ranges ``[low, high]`` to draw from uniformly (``at: [3, 20]``, ``duration: [2, 5]``,
  ``bias: [-0.02, 0.02]``). ``robot`` is an index, ``any`` (one drawn uniformly) or ``each``
  (the entry repeated for every robot). A ``push`` takes ``force`` as a magnitude in N (or a
  range) along ``direction``: ``across`` the path at its start (the default; the side drawn
  ±), ``along`` it, or an explicit ``[fx, fy, fz]`` force. A push without ``robot`` acts on
  the payload, and on a robot drawn as ``any`` when the scenario carries nothing.
* ``sensing`` and ``communication``: scenario fields (numbers or ranges), e.g.
  ``communication: {delay: 0.05, loss: [0, 0.1]}``.

Faults that only the pybullet world can apply (push, wheel_slip, motor_weak) are left out on
the other backends. Each trial draws from its own Generator, in the file's order: the entries
one after another (robot, then the fields in the entry's order, then a push's side), then the
sensing and communication fields.

Parameters of a set are changed with ``--set fault_set.TYPE.FIELD=VALUE`` (every entry of that
type, e.g. ``fault_set.push.force=20``) or ``--set fault_set.communication.delay=0.5``, and
swept the same way (``--sweep fault_set.push.force=0,10,20``).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from testbed.errors import ScenarioError

PREFIX = "fault_set."
PYBULLET_ONLY = ("push", "wheel_slip", "motor_weak")
SECTIONS = ("sensing", "communication")
DIRECTIONS = ("across", "along")

# the testbed's standard set: sensing noise 5 mm / 0.01 rad, wheel noise on every robot, one
# stall of a random robot for 2–5 s, one 10 N × 0.5 s push across the path (below the shipped
# plate's friction limit on the decks, μ m g = 0.8 × 2 kg × 9.81 m/s² = 15.7 N), all starting
# in [3, 20] s, 50 ms link delay and 5 % Bernoulli loss
STANDARD = {
    "faults": [
        {"type": "wheel_noise", "robot": "each", "std": 0.05, "bias": [-0.02, 0.02]},
        {"type": "stall", "robot": "any", "at": [3.0, 20.0], "duration": [2.0, 5.0]},
        {"type": "push", "at": [3.0, 20.0], "duration": 0.5, "force": 10.0, "direction": "across"},
    ],
    "sensing": {"position_noise": 0.005, "heading_noise": 0.01},
    "communication": {"delay": 0.05, "loss": 0.05},
}

NAMED = {"standard": STANDARD, "none": {}}


def load_fault_set(path: str | Path) -> dict:
    """A fault set from a YAML file (the project's safe loader), checked; errors name the file."""
    from testbed.scenario.yaml_limits import safe_load_yaml

    label = str(path)
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("(file)", f"cannot read: {getattr(exc, 'strerror', None) or exc}", label) from None
    import yaml

    try:
        data = safe_load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ScenarioError("(yaml)", f"{where}{getattr(exc, 'problem', None) or exc}", label) from None
    try:
        return check_fault_set(data if data is not None else {})
    except ScenarioError as exc:
        raise exc.with_source(label) from None


def check_fault_set(data) -> dict:
    """The fault set's shape: known keys, numbers or [low, high] ranges (low ≤ high), known
    robot selectors; what the drawn values mean is checked by the scenario, per trial."""
    if not isinstance(data, dict):
        raise ScenarioError("(top level)", f"a fault set is a mapping (faults, sensing, communication), got "
                            f"{type(data).__name__}")
    unknown = set(data) - {"faults", *SECTIONS}
    if unknown:
        raise ScenarioError(sorted(unknown)[0], "unknown key; a fault set has faults, sensing, communication")
    faults = data.get("faults", [])
    if not isinstance(faults, list):
        raise ScenarioError("faults", f"must be a list of fault entries, got {type(faults).__name__}")
    for k, entry in enumerate(faults):
        where = f"faults.{k}"
        if not isinstance(entry, dict) or "type" not in entry:
            raise ScenarioError(where, "each entry is a mapping with a type (stall, push, ...)")
        for key, value in entry.items():
            if key == "type":
                continue
            if key == "robot":
                if not (value in ("any", "each") or (isinstance(value, int) and not isinstance(value, bool))):
                    raise ScenarioError(f"{where}.robot", f"an index, any or each, got {value!r}")
            elif key == "direction":
                if entry["type"] != "push":
                    raise ScenarioError(f"{where}.direction", "only a push has a direction")
                if not (value in DIRECTIONS or _is_vector(value)):
                    raise ScenarioError(f"{where}.direction", f"across, along or [x, y, z], got {value!r}")
            elif key == "force" and entry["type"] == "push" and _is_vector(value):
                if "direction" in entry:
                    raise ScenarioError(f"{where}.force", "a force [fx, fy, fz] has its direction; drop direction")
            elif key not in ("wheel",):
                _check_number_or_range(f"{where}.{key}", value)
    for section in SECTIONS:
        fields = data.get(section, {})
        if not isinstance(fields, dict):
            raise ScenarioError(section, f"must be a mapping of {section} fields, got {type(fields).__name__}")
        for key, value in fields.items():
            _check_number_or_range(f"{section}.{key}", value)
    return data


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_vector(value) -> bool:
    return isinstance(value, list) and len(value) == 3 and all(_is_number(v) for v in value)


def _check_number_or_range(where: str, value) -> None:
    if _is_number(value):
        return
    if isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value):
        if value[0] > value[1]:
            raise ScenarioError(where, f"a range is [low, high] with low ≤ high, got {value}")
        return
    raise ScenarioError(where, f"a finite number or a range [low, high], got {value!r}")


def with_parameters(fault_set: dict, changes: dict) -> dict:
    """The set with ``fault_set.TYPE.FIELD`` / ``fault_set.SECTION.FIELD`` changes applied."""
    out = copy.deepcopy(fault_set)
    for key, value in changes.items():
        parts = key[len(PREFIX):].split(".") if key.startswith(PREFIX) else []
        if len(parts) != 2:
            raise ScenarioError(key, "expected fault_set.TYPE.FIELD or fault_set.SECTION.FIELD")
        head, name = parts
        if head in SECTIONS:
            out.setdefault(head, {})[name] = value
            continue
        entries = [e for e in out.get("faults", []) if e.get("type") == head]
        if not entries:
            kinds = sorted({e.get("type") for e in out.get("faults", [])} | set(SECTIONS))
            raise ScenarioError(key, f"the fault set has no {head!r} entry; it has: {', '.join(kinds) or 'nothing'}")
        for entry in entries:
            entry[name] = value
            if head == "push" and name == "force" and not _is_vector(value):
                entry.setdefault("direction", "across")
            elif head == "push" and name == "force":
                entry.pop("direction", None)
    return check_fault_set(out)


def draw(fault_set: dict, scenario, rng: np.random.Generator) -> dict:
    """One trial's scenario overrides drawn from the set (see the module docstring)."""
    m = scenario.robots.count
    faults = []
    for entry in fault_set.get("faults", []):
        kind = entry["type"]
        if kind in PYBULLET_ONLY and scenario.backend != "pybullet":
            continue
        robot = entry.get("robot")
        if kind == "push" and robot is None and scenario.payload.mode == "none":
            robot = "any"
        robots = range(m) if robot == "each" else [int(rng.integers(m))] if robot == "any" else [robot]
        for i in robots:
            fault = {"type": kind}
            if i is not None:
                fault["robot"] = int(i)
            for key, value in entry.items():
                if key in ("type", "robot", "direction") or (key == "force" and kind == "push"):
                    continue
                fault[key] = value if key == "wheel" else _value(value, rng)
            if kind == "push":
                fault["force"] = _push_force(entry, scenario, rng)
            faults.append(fault)
    out = {"faults": faults} if "faults" in fault_set else {}
    for section in SECTIONS:
        for key, value in fault_set.get(section, {}).items():
            out[f"{section}.{key}"] = _value(value, rng)
    return out


def _value(value, rng):
    return float(rng.uniform(value[0], value[1])) if isinstance(value, list) else value


def _push_force(entry: dict, scenario, rng) -> list[float]:
    force = entry.get("force", 0.0)
    if _is_vector(force):
        return [float(f) for f in force]
    magnitude = _value(force, rng)
    direction = entry.get("direction", "across")
    if _is_vector(direction):
        unit = np.asarray(direction, dtype=float)
        unit = unit / (np.linalg.norm(unit) or 1.0)
    else:
        heading = _path_heading(scenario)
        if direction == "along":
            unit = np.array([math.cos(heading), math.sin(heading), 0.0])
        else:
            side = float(rng.choice([-1.0, 1.0]))
            unit = side * np.array([-math.sin(heading), math.cos(heading), 0.0])
    return [float(f) for f in float(magnitude) * unit]


def _path_heading(scenario) -> float:
    """p0's first heading; a planned path as the scenario's own seed plans it (``testbed.build.prepare``)."""
    from testbed.build import build_path, prepare

    path = prepare(scenario).path if scenario.path.type == "planned" else build_path(scenario)
    return float(path.heading(0.0))
