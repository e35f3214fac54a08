"""Loading: the embedded scenario library, a name or file resolved to its source, and a scenario
built from YAML (through the safe loader), overridden, filled with defaults and validated."""

from __future__ import annotations

import difflib
import importlib.resources
import os
import stat
from pathlib import Path
from typing import Any

from testbed import registry
from testbed.errors import ScenarioError
from testbed.scenario.fields import _build, _deep_copy
from testbed.scenario.overrides import _types_first, apply_override, parse_overrides
from testbed.scenario.schema import Scenario
from testbed.scenario.validate import validate
from testbed.scenario.yaml_limits import read_yaml_file

DEFAULT_SCENARIO = "carry_triangle"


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
    data = _read(source, label)
    try:
        return scenario_from_dict(data, overrides=overrides, **changes)
    except ScenarioError as exc:
        raise exc.with_source(label) from None


def _read(source: Path, label: str, chain: tuple[Path, ...] = ()) -> dict:
    """The plain fields of scenario file ``source``, its ``base`` (and the base's own) merged
    under them (``merge_base``)."""
    if label != source.stem:   # a file the user opened: its directory's modules are theirs (registry)
        registry.trust_scenario_directory(source.parent)
    data = read_yaml_file(source, label)
    if data is None:
        raise ScenarioError("(file)", f"is empty (no fields); to run the defaults give no scenario, or name one "
                            f"like {DEFAULT_SCENARIO}", label)
    if not isinstance(data, dict) or "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str) or not base.strip():
        raise ScenarioError("base", f"must be a scenario name or a scenario file's path, got {base!r}", label)
    candidate = Path(base)
    if not candidate.is_absolute() and label != source.stem and (source.parent / candidate).exists():
        candidate = source.parent / candidate   # a file beside this one
    try:
        base_source = resolve_source(candidate if candidate.exists() else base)
        base_label = source_label(base_source)
    except ScenarioError as exc:
        raise ScenarioError("base", exc.message, label) from None
    here = (*chain, source.resolve())
    if base_source.resolve() in here:
        loop = " -> ".join([*(p.name for p in here), base_source.name])
        raise ScenarioError("base", f"the bases form a loop: {loop}", label)
    try:
        under = _read(base_source, base_label, here)
    except ScenarioError as exc:   # what is wrong in the base, named as the base's
        raise ScenarioError("base", f"{base!r}: {exc}", label) from None
    if not isinstance(under, dict):
        raise ScenarioError("base", f"{base!r} is not a mapping of fields", label)
    return merge_base(under, data)


def merge_base(base: dict, fields: dict) -> dict:
    """``fields`` on top of ``base``: mappings merged key by key, anything else (a list, a number)
    replaced whole; a section whose ``type`` changes starts afresh from the new type (the
    base's parameters of another type do not carry over, as with ``--set``)."""
    merged = _deep_copy(base)
    for key, value in fields.items():
        under = merged.get(key)
        if isinstance(value, dict) and isinstance(under, dict) and value.get("type", under.get("type")) == under.get("type"):
            merged[key] = merge_base(under, value)
        else:
            merged[key] = _deep_copy(value)
    return merged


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
