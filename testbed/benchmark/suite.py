"""Benchmark suites: tasks × conditions, frozen by a content hash; the trials of a benchmark.

A suite is a YAML file (the project's safe loader), shipped as package data
(``testbed/benchmark/suites/<name>.yaml``: ``v1``, ``v1-lite``) or given as a path::

    name: v1
    description: one line
    draws: 20                        # trials per cell (task × condition × controller)
    carry_over:                      # a task's parameters that a switched-in law keeps, if it has them
      coordinator: [c0]
      tracker: [obstacle_distance, obstacle_brake]
    tasks:                           # name: a library scenario or a file beside the suite, and overrides
      carry_triangle: {scenario: carry_triangle}
      push_line: {scenario: push_line, set: {path.points: [[0, 0], [2, 0]]}}
    conditions:                      # name: a fault set of testbed.campaign to draw, overrides, draws
      nominal: {draws: 5}
      standard: {faults: standard}
      degraded_links: {set: {communication.delay: 0.2}}

Trial s (s = 0 … draws − 1) of a cell is the campaign's trial s (``testbed.campaign.plan_trials``):
seed s, the condition's fault set drawn from ``default_rng([DRAW_SEED, s])`` on the task as the
suite gives it, so every controller meets the same faults at the same times, and the condition's
``set`` on top. A controller is a coordinator type and a tracker type; a type other than the
task's starts from its own defaults (as ``--set tracker.type=...`` does) and keeps the task's
``carry_over`` parameters that it also takes (the task's leader speed and obstacle distance, which
belong to the task, not to a law's gains).

``suite_hash`` (16 hex digits of a SHA-256) covers the suite's content as parsed (comments and
layout aside), the content of every task's scenario file and the source of every fault set a
condition draws from: a change to any of them is another benchmark, and results of different
hashes are not put on one leaderboard.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import inspect
import json
import re
from dataclasses import dataclass
from pathlib import Path

from testbed import registry
from testbed.campaign import FAULT_SETS, plan_trials, task_path
from testbed.errors import ScenarioError
from testbed.scenario import Scenario, load_scenario, resolve_source
from testbed.scenario.yaml_limits import read_yaml_file
from testbed.sweep.planning import Run, _run_id

DEFAULT_SUITE = "v1"
_PLAIN_NAME = re.compile(r"[A-Za-z0-9._-]{1,60}")
_KEYS = {"name", "description", "draws", "carry_over", "tasks", "conditions"}


@dataclass(frozen=True)
class Task:
    name: str
    scenario: Scenario     # the library scenario (or file) with the task's overrides


@dataclass(frozen=True)
class Condition:
    name: str
    faults: str            # a name in testbed.campaign.FAULT_SETS ("none": nothing drawn)
    overrides: dict        # dotted key → value, on top of the drawn faults
    draws: int | None      # None: the suite's draws


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    draws: int
    carry_over: dict       # kind → parameter names
    tasks: dict            # name → Task, in the file's order
    conditions: dict       # name → Condition, in the file's order
    hash: str
    source: str            # how error lines name the file
    max_duration: float | None = None   # a smoke run's cap on every trial's simulated time (``smoke``)

    def draws_of(self, condition: str, override: int | None = None) -> int:
        """Trials per cell of ``condition``: ``override`` (``--draws``), else the condition's, else the suite's."""
        if override is not None:
            return override
        return self.conditions[condition].draws or self.draws


def smoke(suite: Suite, max_duration: float) -> Suite:
    """The suite with every trial cut at ``max_duration`` s of simulated time (``--max-duration``):
    each trial is the first ``max_duration`` s of the suite's (its faults drawn as the suite draws
    them, those starting later left out: they would never happen). Another benchmark: its own
    suite_hash, so its results never join the full suite's."""
    if isinstance(max_duration, bool) or not isinstance(max_duration, (int, float)) or not max_duration > 0 \
            or max_duration == float("inf"):
        raise ScenarioError("--max-duration", f"must be a finite number of seconds > 0, got {max_duration!r}")
    digest = hashlib.sha256(f"{suite.hash}:max_duration={float(max_duration)!r}".encode()).hexdigest()
    return dataclasses.replace(suite, hash=digest[:16], max_duration=float(max_duration))


def _cut(scenario: Scenario, max_duration: float | None) -> Scenario:
    if max_duration is None or scenario.duration <= max_duration:
        return scenario
    return scenario.replace(duration=max_duration, faults=tuple(f for f in scenario.faults if f.at < max_duration))


@dataclass(frozen=True)
class Controller:
    """A coordinator type and a tracker type (built-in names or ``package.module:factory``)."""

    coordinator: str
    tracker: str

    @property
    def label(self) -> str:
        return f"{self.coordinator} / {self.tracker}"


def suite_library() -> dict[str, Path]:
    """The shipped suites: name → file."""
    root = importlib.resources.files("testbed.benchmark") / "suites"
    return {Path(str(p)).stem: Path(str(p)) for p in root.iterdir() if str(p).endswith(".yaml")}


def resolve_suite(name_or_path: str | Path | None) -> Path:
    name = str(name_or_path or DEFAULT_SUITE)
    library = suite_library()
    if name in library:
        return library[name]
    path = Path(name)
    if path.is_file():
        return path
    raise ScenarioError("--suite", f"no suite or file named {name!r}; shipped: {', '.join(sorted(library))}")


def load_suite(name_or_path: str | Path | None = None) -> Suite:
    """A suite by shipped name or file path, every task loaded and checked; ``ScenarioError``
    (one line naming the file and the field) for anything wrong."""
    path = resolve_suite(name_or_path)
    label = path.stem if path.parent == Path(str(importlib.resources.files("testbed.benchmark") / "suites")) \
        else str(path)
    data = read_yaml_file(path, label)
    try:
        return _suite(data, path, label)
    except ScenarioError as exc:
        raise exc.with_source(label) from None


def _suite(data, path: Path, label: str) -> Suite:
    if not isinstance(data, dict):
        raise ScenarioError("(top level)", "a suite is a mapping with name, draws, tasks and conditions")
    unknown = sorted(set(map(str, data)) - _KEYS)
    if unknown:
        raise ScenarioError(unknown[0], f"unknown field; fields: {', '.join(sorted(_KEYS))}")
    name = _name(data.get("name"), "name")
    draws = _count(data.get("draws"), "draws")
    carry_over = data.get("carry_over") or {}
    if not isinstance(carry_over, dict) or any(k not in registry.DEFAULT_TYPES or not isinstance(v, list)
                                               or not all(isinstance(p, str) for p in v) for k, v in carry_over.items()):
        raise ScenarioError("carry_over", f"a mapping of {' | '.join(registry.DEFAULT_TYPES)} to lists of "
                            "parameter names")
    tasks, scenario_files = {}, {}
    for task_name, spec in _mapping(data.get("tasks"), "tasks").items():
        where = f"tasks.{task_name}"
        _name(task_name, where)
        spec = _fields(spec, where, {"scenario", "set"})
        if not isinstance(spec.get("scenario"), str):
            raise ScenarioError(f"{where}.scenario", "a library scenario name or a YAML file beside the suite")
        source = path.parent / spec["scenario"]
        source = source if source.is_file() else spec["scenario"]
        try:
            scenario = load_scenario(source, _mapping(spec.get("set") or {}, f"{where}.set"))
            scenario_files[task_name] = read_yaml_file(resolve_source(source), str(source))
        except ScenarioError as exc:
            field = f"{where}.scenario" if exc.field_path in ("(file)", "(scenario)", "(yaml)") else f"{where}.set"
            raise ScenarioError(field, str(exc)) from None
        tasks[task_name] = Task(task_name, scenario)
    conditions = {}
    for condition_name, spec in _mapping(data.get("conditions"), "conditions").items():
        where = f"conditions.{condition_name}"
        _name(condition_name, where)
        spec = _fields(spec, where, {"faults", "set", "draws"})
        faults = spec.get("faults", "none")
        if faults not in FAULT_SETS:
            raise ScenarioError(f"{where}.faults", f"unknown fault set {faults!r}; known: {', '.join(FAULT_SETS)}")
        draws_here = None if spec.get("draws") is None else _count(spec["draws"], f"{where}.draws")
        conditions[condition_name] = Condition(condition_name, faults, _mapping(spec.get("set") or {}, f"{where}.set"),
                                               draws_here)
    fault_sources = {c.faults: _fault_set_source(c.faults) for c in conditions.values() if c.faults != "none"}
    content = {"suite": data, "scenario_files": scenario_files, "fault_sets": fault_sources}
    digest = hashlib.sha256(json.dumps(content, sort_keys=True, separators=(",", ":"), default=str).encode()).hexdigest()
    return Suite(name, str(data.get("description") or ""), draws, carry_over, tasks, conditions, digest[:16], label)


def _fault_set_source(name: str) -> dict:
    """What a fault set's draws depend on: its function's source, its spec when it is one of
    ``testbed.realism.fault_sets.NAMED`` (the standard set's push force...), and the source of
    the module that draws specs and of ``campaign.task_path`` (the path the draws are placed on)."""
    from testbed.realism import fault_sets

    return {"function": inspect.getsource(FAULT_SETS[name]), "spec": fault_sets.NAMED.get(name),
            "drawn_by": inspect.getsource(fault_sets), "task_path": inspect.getsource(task_path)}


def _mapping(value, where: str) -> dict:
    if not isinstance(value, dict) or not value and where in ("tasks", "conditions"):
        raise ScenarioError(where, f"must be a {'non-empty ' if where in ('tasks', 'conditions') else ''}mapping, "
                            f"got {value!r}")
    return value


def _fields(value, where: str, allowed: set) -> dict:
    value = {} if value is None else value
    if not isinstance(value, dict):
        raise ScenarioError(where, f"must be a mapping of {', '.join(sorted(allowed))}, got {value!r}")
    for key in value:
        if key not in allowed:
            raise ScenarioError(f"{where}.{key}", f"unknown field; fields here: {', '.join(sorted(allowed))}")
    return value


def _name(value, where: str) -> str:
    if not isinstance(value, str) or not _PLAIN_NAME.fullmatch(value):
        raise ScenarioError(where, f"must be a plain name of letters, digits, '.', '_' or '-', got {value!r}")
    return value


def _count(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(where, f"must be an integer ≥ 1, got {value!r}")
    return value


def controllers(coordinators=None, trackers=None) -> list[Controller]:
    """Every coordinator × tracker asked for; a kind not asked for: every built-in type of it
    (``testbed.registry.BUILTINS``). Each name is checked (``ScenarioError`` naming the flag)."""
    chosen = {}
    for kind, names in (("coordinator", coordinators), ("tracker", trackers)):
        names = list(dict.fromkeys(names or registry.BUILTINS[kind]))
        for type_name in names:
            registry.factory_for(kind, type_name, f"--{kind}")
        chosen[kind] = names
    return [Controller(c, t) for c in chosen["coordinator"] for t in chosen["tracker"]]


def controller_overrides(task: Scenario, controller: Controller, carry_over: dict) -> dict:
    """The overrides that put ``controller`` on ``task``: a type other than the task's, starting
    from its defaults, with the task's ``carry_over`` parameters that the type also takes."""
    out = {}
    for kind, type_name in (("coordinator", controller.coordinator), ("tracker", controller.tracker)):
        section = getattr(task, kind)
        if type_name == section.type:
            continue
        out[f"{kind}.type"] = type_name
        takes = registry.schema(registry.factory_for(kind, type_name, f"--{kind}")).parameters
        given = section.to_dict()
        out.update({f"{kind}.{p}": given[p] for p in carry_over.get(kind, ()) if p in takes and p in given})
    return out


@dataclass(frozen=True)
class Trial:
    """One run of a benchmark: its cell, its draw, and the sweep run that executes it."""

    task: str
    condition: str
    controller: Controller
    draw: int
    run: Run

    @property
    def cell(self) -> tuple:
        return (self.task, self.condition, self.controller.coordinator, self.controller.tracker)


def plan(suite: Suite, controllers_: list[Controller], draws: int | None = None) -> list[Trial]:
    """Every trial of the suite for these controllers, in cell order (controller, task, condition,
    draw); every trial's scenario built and checked (nothing runs)."""
    trials = []
    for controller in controllers_:
        for task in suite.tasks.values():
            swap = controller_overrides(task.scenario, controller, suite.carry_over)
            for condition in suite.conditions.values():
                n = suite.draws_of(condition.name, draws)
                try:
                    planned = plan_trials(task.scenario, n, condition.faults, {**condition.overrides, **swap})
                except ScenarioError as exc:
                    raise ScenarioError(f"conditions.{condition.name}", f"on task {task.name}, {controller.label}: "
                                        f"{exc}", suite.source) from None
                point = {"task": task.name, "condition": condition.name, "coordinator": controller.coordinator,
                         "tracker": controller.tracker}
                for t in planned:
                    run = Run(_run_id({k: k for k in point}, point, t.seed), point, t.seed,
                              _cut(t.scenario, suite.max_duration))
                    trials.append(Trial(task.name, condition.name, controller, t.seed, run))
    return trials
