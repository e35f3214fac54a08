"""Scenario fields: the ``spec`` metadata every field declares (unit, default, description,
check), plug-in ``Section`` values, and the typed conversion of plain YAML values into the
schema's dataclasses, naming the dotted field path on error.

This module knows no particular section: a list-of-items field's element class is read from its
type hint (``tuple[Fault, ...]``, ``element_type``), so the schema imports this module and not the
other way round.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Union

from testbed import registry
from testbed.errors import ScenarioError

_SCIENTIFIC = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


# spec and _section run when this module is imported (the dataclasses below call them), before
# mutation testing chooses a mutant, so mutmut cannot test them: "no mutate" (what they build,
# every field's default and metadata, is tested in tests/scenario/test_scenario_validation.py).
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


def element_type(hint):
    """The dataclass of a list-of-items field's elements, from its hint ``tuple[Fault, ...]``;
    None for any other hint."""
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis and dataclasses.is_dataclass(args[0]):
            return args[0]
    return None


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
    element = element_type(hint) if owner is not None else None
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
