"""Planning a sweep: the grid and seeds parsed and checked, one Run per grid point × seed, run ids."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from typing import Mapping, Sequence

import yaml

from testbed.build import prepare
from testbed.scenario import (
    Scenario,
    ScenarioError,
    YAMLLimitError,
    apply_override,
    load_scenario,
    parse_overrides,
    safe_load_yaml,
    scenario_from_dict,
)

FORMAT = 1


class SweepError(ValueError):
    """Bad sweep arguments, or a directory the sweep cannot use. ``str()`` is one line."""


@dataclass(frozen=True)
class Run:
    """One run of the sweep: a grid point and a seed, and the scenario they make (None if invalid)."""

    id: str
    point: dict
    seed: int
    scenario: Scenario | None
    error: str | None = None


@dataclass(frozen=True)
class Plan:
    """A resolved sweep: the base scenario (file + overrides + backend), the grid, seeds and runs."""

    base: Scenario
    label: str
    grid: dict
    seeds: list[int]
    runs: list[Run]


def parse_grid(items: Sequence[str]) -> dict[str, list]:
    """``--grid`` strings ``key.path=v1,v2,...`` → {key: [values]}; each value is YAML, and commas
    inside brackets or quotes do not split (``path.points.1=[5, 0],[6, 0]``)."""
    grid: dict[str, list] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SweepError(f"--grid {item}: expected KEY.PATH=V1,V2,...")
        if key in grid:
            raise SweepError(f"--grid {key}: given twice")
        if not text.strip():
            raise SweepError(f"--grid {key}: no values")
        values = []
        for piece in _split_top_level(text):
            piece = piece.strip()
            if not piece:
                raise SweepError(f"--grid {key}: empty value in {text!r}")
            try:
                values.append(safe_load_yaml(piece))
            except YAMLLimitError as exc:
                raise SweepError(f"--grid {key}: value refused: {exc}") from None
            except yaml.YAMLError:
                raise SweepError(f"--grid {key}: cannot parse value {piece!r} (values are YAML)") from None
        grid[key] = values
    return grid


def _split_top_level(text: str) -> list[str]:
    pieces, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            pieces.append(text[start:i])
            start = i + 1
    pieces.append(text[start:])
    return pieces


def parse_seeds(text: str) -> int | list[int]:
    """``--seeds N`` → N (seeds 0 … N−1); ``--seeds 3,7,11`` (or ``7,`` for one) → that list."""
    try:
        if "," not in text:
            return int(text)
        seeds = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        seeds = []
    if not seeds:
        raise SweepError(f"--seeds {text}: expected a count N or a list of integer seeds S1,S2,...")
    return seeds


def _seed_list(seeds, base_seed: int) -> list[int]:
    if seeds is None:
        return [base_seed]
    if isinstance(seeds, bool):
        raise SweepError(f"seeds: expected a count or a list of integers, got {seeds!r}")
    if isinstance(seeds, int):
        if seeds < 1:
            raise SweepError(f"seeds: the number of seeds must be at least 1, got {seeds}")
        return list(range(seeds))
    try:
        listed = list(seeds)
    except TypeError:
        raise SweepError(f"seeds: expected a count or a list of integers, got {seeds!r}") from None
    if not listed or not all(isinstance(s, int) and not isinstance(s, bool) for s in listed):
        raise SweepError(f"seeds: expected a non-empty list of integers, got {listed!r}")
    if len(set(listed)) != len(listed):
        raise SweepError(f"seeds: {listed} has repeated seeds")
    return listed


def _check_grid(grid) -> dict[str, list]:
    if grid is None:
        return {}
    if not isinstance(grid, Mapping):
        raise SweepError(f"grid: expected a mapping of dotted keys to lists of values, got {type(grid).__name__}")
    checked = {}
    for key, values in grid.items():
        if not isinstance(key, str) or not key:
            raise SweepError(f"grid: keys are dotted field paths, got {key!r}")
        if key == "seed":
            raise SweepError("grid seed: give the seeds as seeds (--seeds), not as a grid key")
        if isinstance(values, (str, bytes, Mapping)) or not hasattr(values, "__iter__"):
            raise SweepError(f"grid {key}: expected a list of values, got {values!r}")
        values = list(values)
        if not values:
            raise SweepError(f"grid {key}: no values")
        seen = [_canonical(v) for v in values]
        repeated = sorted({s for s in seen if seen.count(s) > 1})
        if repeated:
            raise SweepError(f"grid {key}: repeated value {repeated[0]}")
        checked[key] = values
    # one order whatever the order of the --grid flags: run ids, rows and columns follow the keys
    # sorted, so the same sweep given in another order resumes instead of running again
    return dict(sorted(checked.items()))


def plan(scenario, *, grid=None, seeds=None, overrides=None, backend: str | None = None) -> Plan:
    """Resolve the sweep before anything runs.

    The base is the scenario with ``overrides`` (``--set``) and ``backend`` applied; it must be
    valid, and every grid key must name a field of it (else ``SweepError`` / ``ScenarioError``:
    bad input, nothing runs). A grid value that makes a particular run invalid only makes that
    run a failed one (``Run.error``).
    """
    grid = _check_grid(grid)
    user = parse_overrides(overrides)
    for key in grid:
        clash = [k for k in user if k == key or k.startswith(key + ".") or key.startswith(k + ".")]
        if clash:
            raise SweepError(f"grid {key}: also set by an override ({clash[0]}); give it in one place")
    if not any(k == "recorder" or k.startswith("recorder.video") for k in [*user, *grid]):
        user["recorder.video"] = False   # a sweep is for numbers; video only when asked for
    if isinstance(scenario, Scenario):
        label = scenario.name
        try:
            base = scenario_from_dict(scenario.to_dict(), user, backend=backend)
        except ScenarioError as exc:
            raise exc.with_source(label) from None
    else:
        label = str(scenario)
        base = load_scenario(scenario, user, backend=backend)
    try:   # the base's checks across fields and its plug-ins, once (each run prepares its own again)
        prepare(base)
    except ScenarioError as exc:
        raise exc.with_source(label) from None
    base_dict = base.to_dict()
    for key, values in grid.items():
        try:
            apply_override(_deep_copy(base_dict), key, values[0])   # the key's path, whatever the value
        except ScenarioError as exc:
            where = "" if exc.field_path == key else f"{exc.field_path}: "
            raise SweepError(f"{label}: grid {key}: {where}{exc.message}") from None
    seed_list = _seed_list(seeds, base.seed)
    if not grid and seeds is None:
        raise SweepError("nothing to sweep: give a grid (--grid KEY=V1,V2,...) or seeds (--seeds N)")

    short = _short_names(list(grid))
    runs = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values))
        for seed in seed_list:
            run_id = _run_id(short, point, seed)
            try:
                runs.append(Run(run_id, point, seed, scenario_from_dict(base_dict, point, seed=seed)))
            except ScenarioError as exc:
                runs.append(Run(run_id, point, seed, None, str(exc.with_source(label))))
    ids = [r.id for r in runs]
    if len(set(ids)) != len(ids):   # only lossy names can collide; a hash of the exact overrides separates them
        runs = [Run(f"{r.id}-{_digest(r.point, r.seed)}", r.point, r.seed, r.scenario, r.error)
                if ids.count(r.id) > 1 else r for r in runs]
    return Plan(base, label, grid, seed_list, runs)


def _short_names(keys: list[str]) -> dict[str, str]:
    """The shortest trailing part of each key that is unique among the keys (``gamma``, ``0.radius``)."""
    parts = {k: k.split(".") for k in keys}
    take = {k: 2 if p[-1].lstrip("-").isdigit() and len(p) > 1 else 1 for k, p in parts.items()}
    while True:
        names = {k: ".".join(parts[k][-take[k]:]) for k in keys}
        clashes = [k for k in keys if list(names.values()).count(names[k]) > 1 and take[k] < len(parts[k])]
        if not clashes:
            return names
        for k in clashes:
            take[k] += 1


def _format_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (int, str)):
        return str(value)
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return ",".join(_format_value(v) for v in value)   # [5, 0] → 5,0
    return json.dumps(_jsonable(value), separators=(",", ":"))


def _run_id(short: dict[str, str], point: dict, seed: int) -> str:
    """``gamma=2_c0=0.1_seed=3``: readable and stable; names that had to be altered to be safe
    file names (or shortened) get a hash of the exact overrides, so they stay unique."""
    text = "_".join([f"{short[k]}={_format_value(v)}" for k, v in point.items()] + [f"seed={seed}"])
    safe = re.sub(r"[^A-Za-z0-9._,+=-]", "-", text)
    if safe != text or len(safe) > 120:
        safe = f"{safe[:100]}-{_digest(point, seed)}"
    return safe


def _digest(point, seed) -> str:
    return hashlib.sha1(_canonical([point, seed]).encode()).hexdigest()[:8]


def _canonical(value) -> str:
    return json.dumps(_jsonable(value), sort_keys=True, separators=(",", ":"))


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def _deep_copy(value):
    return json.loads(json.dumps(value))


def _one_line(exc: BaseException) -> str:
    text = str(exc) if isinstance(exc, ScenarioError) else f"{type(exc).__name__}: {exc}"
    text = " ".join(text.split())
    return text if len(text) <= 500 else text[:497] + "..."


def _failed(error: str) -> dict:
    return {"status": "failed", "metrics": None, "error": error}
