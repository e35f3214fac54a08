"""Overrides: ``--set key.path=value`` strings parsed as YAML, and a dotted path set in the raw
mapping before it is built (list items by index, plug-in parameters checked against the factory)."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import yaml

from testbed import registry
from testbed.errors import ScenarioError
from testbed.scenario.fields import Section, _deep_copy, _default_of, _unknown, element_type
from testbed.scenario.schema import Scenario
from testbed.scenario.yaml_limits import YAMLLimitError, safe_load_yaml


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
        element = element_type(child_cls)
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
