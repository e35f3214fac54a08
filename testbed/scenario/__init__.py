"""Scenarios: typed dataclasses loaded from YAML (``yaml.safe_load`` only), checked, overridable.

A scenario file is a partial mapping; every missing field takes its default. Each field
declares its unit, default and a one-line description in its metadata, which is also where
the field reference comes from (``field_reference()``).

Errors are ``ScenarioError``: one line naming the file, the dotted field path and what is
wrong, e.g. ``error: bad.yaml: tracker.gamma: must be > 0, got -1``.

The package, one module per concern, imports running one way (each module only from those
above it):

- ``fields``: ``spec`` (a field's unit, default, description and check), ``Section`` (a plug-in
  section), the typed conversion of plain YAML values;
- ``schema``: the section dataclasses, ``Scenario``, the limits;
- ``yaml_limits``: ``safe_load_yaml``, which refuses alias bombs and deep nesting;
- ``overrides``: ``parse_overrides``, ``apply_override``;
- ``validate``: the checks across fields, ``field_reference``;
- ``load``: the library, ``resolve_source``, ``load_scenario``, ``scenario_from_dict``.

Everything is importable from ``testbed.scenario`` itself.
"""

from testbed.errors import ScenarioError
from testbed.scenario.fields import Section, element_type, spec
from testbed.scenario.load import (
    DEFAULT_SCENARIO,
    load_scenario,
    resolve_source,
    scenario_from_dict,
    scenario_library,
    source_label,
)
from testbed.scenario.overrides import _types_first, apply_override, parse_overrides
from testbed.scenario.schema import (
    ELEMENT_TYPES,
    ESTIMATORS,
    FAULT_TYPES,
    MAX_ROBOTS,
    PLANNERS,
    Box,
    Communication,
    Completion,
    Fault,
    Formation,
    Obstacle,
    PathSpec,
    Payload,
    Rates,
    Recorder,
    RobotJoints,
    Robots,
    Scenario,
    Sensing,
)
from testbed.scenario.validate import BULLET_ONLY_FAULTS, ROBOT_FAULTS, field_reference, validate
from testbed.scenario.yaml_limits import MAX_YAML_ALIAS_NODES, MAX_YAML_DEPTH, YAMLLimitError, safe_load_yaml

__all__ = [
    "BULLET_ONLY_FAULTS", "DEFAULT_SCENARIO", "ELEMENT_TYPES", "ESTIMATORS", "FAULT_TYPES", "MAX_ROBOTS",
    "MAX_YAML_ALIAS_NODES", "MAX_YAML_DEPTH", "PLANNERS", "ROBOT_FAULTS", "Box", "Communication", "Completion",
    "Fault", "Formation", "Obstacle", "PathSpec", "Payload", "Rates", "Recorder", "RobotJoints", "Robots",
    "Scenario", "ScenarioError", "Section", "Sensing", "YAMLLimitError", "_types_first", "apply_override",
    "element_type", "field_reference", "load_scenario", "parse_overrides", "resolve_source", "safe_load_yaml",
    "scenario_from_dict", "scenario_library", "source_label", "spec", "validate",
]
