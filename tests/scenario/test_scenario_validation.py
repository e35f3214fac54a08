"""Scenario loading and validation in this process (testbed.scenario), fast enough for mutation testing.

Each error branch is reached with an input that names one field, and the test asserts that
field's dotted path (``ScenarioError.field_path``) exactly: the wording of a message is not
checked, except where a word is the point (the kind of a file, a line number). The numeric
checks are tested at their edge on both sides, with the fields and their checks read from the
dataclass specs and the plug-in factories' schemas, not listed by hand; the field reference
(docs/scenario-fields.md) is checked against the same specs.
"""

import copy
import dataclasses
import math
import os
import socket
import sys
import time
import traceback
import types
import typing
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

import testbed.scenarios
from testbed import registry
from testbed.errors import ScenarioError
from testbed.scenario import (
    BULLET_ONLY_FAULTS,
    DEFAULT_SCENARIO,
    ELEMENT_TYPES,
    MAX_ROBOTS,
    MAX_YAML_ALIAS_NODES,
    MAX_YAML_DEPTH,
    ROBOT_FAULTS,
    Box,
    Obstacle,
    Payload,
    Robots,
    Scenario,
    Section,
    YAMLLimitError,
    _types_first,
    apply_override,
    field_reference,
    load_scenario,
    parse_overrides,
    resolve_source,
    safe_load_yaml,
    scenario_from_dict,
    scenario_library,
    source_label,
    validate,
)

LIBRARY_DIR = Path(testbed.scenarios.__file__).parent


def field_of(call, *args, **kwargs) -> str:
    """The field_path of the ScenarioError that ``call`` raises."""
    with pytest.raises(ScenarioError) as caught:
        call(*args, **kwargs)
    return caught.value.field_path


def refused(data, **kwargs) -> str:
    return field_of(scenario_from_dict, data, **kwargs)


def put(data: dict, path: str, value) -> dict:
    """Set a dotted path in a nested mapping, independently of apply_override ("0": the first
    item of a list that must already be there)."""
    *parents, last = path.split(".")
    node = data
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


def lookup(obj, path: str):
    for part in path.split("."):
        obj = obj[int(part)] if part.isdigit() else getattr(obj, part)
    return obj


# -- the checked numeric fields, from the specs -------------------------------------------------


def _base(hint):
    """Optional[X] → X; any other hint as it is."""
    if typing.get_origin(hint) not in (typing.Union, types.UnionType):
        return hint
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if args else hint


def checked_fields():
    """(dotted path, int or float, check) of every scenario field with a numeric check; list
    items (obstacles, faults) as their item 0."""
    out = []

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            path = f"{prefix}{f.name}"
            hint = _base(hints[f.name])
            if hint is Section:
                continue
            if dataclasses.is_dataclass(hint):
                walk(hint, path + ".")
            elif (cls, f.name) in ELEMENT_TYPES:
                walk(ELEMENT_TYPES[(cls, f.name)], path + ".0.")
            elif f.metadata["check"]:
                assert hint in (int, float), path
                out.append((path, hint, f.metadata["check"]))

    walk(Scenario, "")
    return out


CHECKED = checked_fields()
# what else each field needs so that its edge value passes every other check
CONTEXT = {"obstacles": [{"at": [5.0, 5.0]}], "faults": [{"type": "stall", "robot": 0}],
           "recorder": {"video": False}}
EXTRA = {"rates.physics_hz": {"rates.control_hz": 1}}


def edge_cases(hint, check, path):
    """(accepted values, refused values) at a check's edge: "positive" (> 0), "nonnegative"
    (≥ 0), "integer≥1"; for an int field also the integral float, which becomes an int."""
    if check == "positive":
        tiny = 1.0 if path == "communication.burst" else 1e-9   # validate: a burst is ≥ 1 message
        return ([1, 2.0] if hint is int else [tiny, 3]), ([0, -1] if hint is int else [0.0, -1e-9, 0])
    if check == "nonnegative":
        return ([0, 2.0] if hint is int else [0.0, 0, 1e-300]), ([-1, 1.5, True] if hint is int else [-1e-9, -1])
    assert check == "integer≥1", check
    return [1, 2.0], [0, -1, 1.5, True, 0.999]


def test_every_checked_field_is_found_in_the_specs():
    paths = {p for p, _, _ in CHECKED}
    assert {"duration", "seed", "rates.physics_hz", "robots.count", "formation.rows", "obstacles.0.radius",
            "faults.0.robot", "recorder.width", "communication.burst", "path.seed"} <= paths
    assert len(CHECKED) >= 40


@pytest.mark.parametrize("path,hint,check", CHECKED, ids=[p for p, _, _ in CHECKED])
def test_a_checked_field_accepts_its_edge_and_refuses_just_past_it(path, hint, check):
    accepted, refused_values = edge_cases(hint, check, path)
    for value in accepted:
        data = put(copy.deepcopy(CONTEXT), path, value)
        for other, v in EXTRA.get(path, {}).items():
            put(data, other, v)
        got = lookup(scenario_from_dict(data), path)
        assert got == value and type(got) is hint, (path, value, got)
    for value in refused_values:
        data = put(copy.deepcopy(CONTEXT), path, value)
        assert refused(data) == path, (path, value)


def checked_parameters():
    out = []
    for kind in registry.DEFAULT_TYPES:
        for type_name in registry.builtin_names(kind):
            for p in registry.schema(registry.factory_for(kind, type_name)).parameters.values():
                if p.meta.check:
                    out.append((kind, type_name, p.name, _base(p.annotation), p.meta.check))
    return out


PARAMETERS = checked_parameters()


def test_the_plug_in_parameters_have_checks_to_test():
    assert {("tracker", "paper", "gamma"), ("tracker", "paper", "obstacle_distance"), ("safety", "barrier", "margin"),
            ("coordinator", "paper", "c")} <= {(k, t, n) for k, t, n, _, _ in PARAMETERS}


@pytest.mark.parametrize("kind,type_name,name,hint,check", PARAMETERS,
                         ids=[f"{k}.{t}.{n}" for k, t, n, _, _ in PARAMETERS])
def test_a_checked_plug_in_parameter_accepts_its_edge_and_refuses_just_past_it(kind, type_name, name, hint, check):
    accepted, refused_values = edge_cases(hint, check, name)
    for value in accepted:
        section = getattr(scenario_from_dict({kind: {"type": type_name, name: value}}), kind)
        assert section.type == type_name and getattr(section, name) == value
        assert type(getattr(section, name)) is hint
    for value in refused_values:
        assert refused({kind: {"type": type_name, name: value}}) == f"{kind}.{name}", value


@pytest.mark.slow
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_a_nonnegative_number_is_accepted_exactly_when_it_is_not_below_zero(x):
    data = {"sensing": {"position_noise": x}}
    if x >= 0:
        assert scenario_from_dict(data).sensing.position_noise == x
    else:
        assert refused(data) == "sensing.position_noise"


@given(st.floats(min_value=0, exclude_min=True, allow_infinity=False))
def test_a_number_given_to_set_as_text_reads_back_as_that_number(x):
    """repr(1e-05) is '1e-05', which YAML 1.1 reads as text: the loader takes it as the number."""
    assert scenario_from_dict({}, [f"duration={x!r}"]).duration == x


@pytest.mark.parametrize("data,field", [({"seed": -10 ** 400}, "seed"), ({"robots": {"count": -10 ** 400}}, "robots.count"),
                                        ({"duration": 10 ** 400}, "duration"),
                                        ({"path": {"center": [0, -10 ** 400]}}, "path.center.1")],
                         ids=["int", "integer_at_least_1", "float", "list"])
def test_an_integer_beyond_the_float_range_is_refused_naming_the_field(data, field):
    """Not an OverflowError from converting it, nor from writing it in the message."""
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(data)
    assert caught.value.field_path == field
    assert "401 digits" in caught.value.message


# -- types: conversions and refusals -------------------------------------------------------------


def test_an_integer_given_for_a_number_becomes_a_float_and_lists_become_tuples():
    s = scenario_from_dict({"duration": 5, "path": {"center": [1, 2], "points": [[0, 0], [3, 4], [5, 6]]},
                            "robots": {"count": 2, "start": [[0, 0, 90], [1, 1, 0]]},
                            "formation": {"leader_distances": [1, 2, 3, 4, 5]}, "recorder": {"view_height": 2}})
    assert s.duration == 5.0 and type(s.duration) is float
    assert s.path.center == (1.0, 2.0) and all(type(v) is float for v in s.path.center)
    assert s.path.points == ((0.0, 0.0), (3.0, 4.0), (5.0, 6.0)) and type(s.path.points[1]) is tuple
    assert s.robots.start == ((0.0, 0.0, 90.0), (1.0, 1.0, 0.0)) and type(s.robots.start[0][2]) is float
    assert s.formation.leader_distances == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert s.recorder.view_height == 2.0 and type(s.recorder.view_height) is float   # a `float | None` field
    hash(s)   # frozen all the way down


def test_an_integral_number_is_taken_for_an_integer_and_a_fraction_or_true_or_text_is_not():
    s = scenario_from_dict({"seed": 3.0, "robots": {"count": 4.0}})
    assert s.seed == 3 and type(s.seed) is int and s.robots.count == 4 and type(s.robots.count) is int
    for bad in (1.5, True, False, "3", [3], None):
        assert refused({"seed": bad}) == "seed", bad


def test_a_number_field_refuses_true_text_lists_and_non_finite_values():
    for bad in (True, False, "fast", "1e", "e5", [1.0], {"a": 1}, math.inf, -math.inf, math.nan):
        assert refused({"duration": bad}) == "duration", bad
    assert scenario_from_dict({"duration": "1e-9"}).duration == 1e-9
    assert scenario_from_dict({"duration": " 2E+3 "}).duration == 2000.0
    assert refused({"seed": "1e3"}) == "seed"   # only a number field reads scientific text


def test_optional_fields_take_null_and_check_a_value():
    s = scenario_from_dict({"robots": {"start": None}, "recorder": {"view_height": None}, "path": {"seed": None}})
    assert s.robots.start is None and s.recorder.view_height is None and s.path.seed is None
    assert refused({"recorder": {"view_height": 0}}) == "recorder.view_height"
    assert refused({"path": {"seed": -1}}) == "path.seed"
    assert scenario_from_dict({"path": {"seed": 0}}).path.seed == 0


def test_booleans_and_texts_are_not_coerced():
    for bad in (1, 0, "true", None):
        assert refused({"formation": {"normalize_weights": bad}}) == "formation.normalize_weights", bad
    assert scenario_from_dict({"formation": {"normalize_weights": True}}).formation.normalize_weights is True
    for bad in (5, 1.5, True, ["x"], None):
        assert refused({"description": bad}) == "description", bad
    assert refused({"formation": {"shape": "hexagon"}}) == "formation.shape"
    assert refused({"formation": {"shape": 5}}) == "formation.shape"
    assert scenario_from_dict({"formation": {"shape": "grid"}}).formation.shape == "grid"


@pytest.mark.parametrize("value,kind", [(None, "nothing (null)"), (True, "true/false"), (3, "an integer"),
                                        (1.5, "a number"), ([1], "a list"), ({"a": 1}, "a mapping"),
                                        ({1, 2}, "set")],
                         ids=["null", "bool", "int", "float", "list", "mapping", "set"])
def test_a_wrong_type_is_described_by_its_yaml_kind(value, kind):
    """The word for what was given is the point of the message."""
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict({"description": value})
    assert caught.value.field_path == "description"
    assert f"got {kind}" in caught.value.message


@pytest.mark.parametrize("value,field", [
    (5, "path.center"), ({"x": 1}, "path.center"), ("0, 0", "path.center"), ([1, 2, 3], "path.center"),
    ([1], "path.center"), ([], "path.center"), ([1, "a"], "path.center.1"), ([True, 1], "path.center.0"),
    ([0, math.nan], "path.center.1"), ([math.inf, 0], "path.center.0"), ([None, 0], "path.center.0"),
    ([0, [1]], "path.center.1"),
])
def test_a_fixed_length_list_of_numbers_names_the_bad_item(value, field):
    assert refused({"path": {"center": value}}) == field


def test_a_list_of_rows_names_the_bad_row_and_item_and_takes_an_empty_list():
    assert refused({"path": {"points": [[0, 0], [1]]}}) == "path.points.1"
    assert refused({"path": {"points": [[0, 0], 3]}}) == "path.points.1"
    assert refused({"path": {"points": [[0, 0], [1, "x"]]}}) == "path.points.1.1"
    assert refused({"path": {"points": 4}}) == "path.points"
    assert refused({"robots": {"count": 1, "start": [[0, 0]]}}) == "robots.start.0"
    assert scenario_from_dict({"formation": {"offsets": []}}).formation.offsets == ()
    assert scenario_from_dict({"formation": {"offsets": [[1, 2]]}}).formation.offsets == ((1.0, 2.0),)
    assert scenario_from_dict({"recorder": {"snapshots": []}}).recorder.snapshots == ()


# -- mappings, list items and required fields ---------------------------------------------------


def test_a_section_given_as_null_takes_its_defaults_and_a_non_mapping_is_refused():
    assert scenario_from_dict({"robots": None, "tracker": None}) == Scenario()
    for bad in (5, [1], "x", True):
        assert refused({"robots": bad}) == "robots"
        assert refused({"tracker": bad}) == "tracker"
    assert refused({"robots": {"joints": 3}}) == "robots.joints"
    assert refused(["name", "x"]) == "(top level)"
    assert refused("name: x") == "(top level)"


def test_an_unknown_key_is_named_where_it_is():
    assert refused({"robots": {"speed": 1}}) == "robots.speed"
    assert refused({"robots": {"joints": {"deck_joint": "x"}}}) == "robots.joints.deck_joint"
    assert refused({7: 1}) == "7"
    assert refused({"robots": {7: 1}}) == "robots.7"
    assert refused({"obstacles": [{"at": [1, 1]}, {"at": [2, 2], "radious": 1}]}) == "obstacles.1.radious"


def test_an_unknown_key_is_answered_with_the_close_name_or_the_fields_there():
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict({"rates": {"control": 1}})
    assert "'control_hz'" in caught.value.message
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict({"rates": {"zzz": 1}})
    assert caught.value.message.endswith("fields here: physics_hz, control_hz")


def test_list_items_are_checked_each_at_its_index():
    assert refused({"obstacles": {"at": [1, 1]}}) == "obstacles"
    assert refused({"obstacles": [{"at": [1, 1]}, 5]}) == "obstacles.1"
    assert refused({"obstacles": [{"at": [1, 1]}, {"at": [1]}]}) == "obstacles.1.at"
    assert refused({"obstacles": [{"box": {"size": [1, 1]}}]}) == "obstacles.0.box.center"
    assert refused({"obstacles": [{"box": {"center": [1, 1]}}]}) == "obstacles.0.box.size"
    assert refused({"faults": [{"type": "stall", "robot": 0}, {"robot": 1}]}) == "faults.1.type"
    assert refused({"faults": [{"type": "stal", "robot": 0}]}) == "faults.0.type"
    s = scenario_from_dict({"obstacles": [{"at": [1, 2]}, {"box": {"center": [3, 4], "size": [1, 2], "yaw": 30}}]})
    assert s.obstacles == (Obstacle(at=(1.0, 2.0)), Obstacle(box=Box(center=(3.0, 4.0), size=(1.0, 2.0), yaw=30.0)))


# -- plug-in sections -----------------------------------------------------------------------------


def test_a_section_type_must_be_a_known_name_given_as_text():
    for bad in (3, None, True, ["paper"]):
        assert refused({"tracker": {"type": bad}}) == "tracker.type", bad
    assert refused({"tracker": {"type": "papper"}}) == "tracker.type"
    assert refused({"safety": {"type": "no_such_module_xyz:make"}}) == "safety.type"


def test_a_section_takes_the_parameters_of_its_own_type_in_the_factorys_order():
    assert refused({"tracker": {"type": "kanayama", "gamma": 1}}) == "tracker.gamma"
    assert refused({"safety": {"gamma": 1}}) == "safety.gamma"     # the default safety (none) has no parameters
    tracker = scenario_from_dict({"tracker": {"type": "kanayama", "k_x": 1}}).tracker
    schema = registry.schema(registry.factory_for("tracker", "kanayama")).parameters
    assert [name for name, _ in tracker.params] == list(schema)
    assert dict(tracker.params) == {name: (1.0 if name == "k_x" else p.default) for name, p in schema.items()}
    assert tracker.kind == "tracker" and tracker.type == "kanayama"


def test_section_parameters_are_typed_like_fields():
    assert refused({"tracker": {"obstacle_brake": 1}}) == "tracker.obstacle_brake"
    assert refused({"safety": {"type": "barrier", "solver": "fast"}}) == "safety.solver"
    assert refused({"safety": {"type": "barrier", "boundary": [0, 0, 1]}}) == "safety.boundary"
    assert refused({"coordinator": {"type": "leader_follower", "leader": 1.5}}) == "coordinator.leader"
    safety = scenario_from_dict({"safety": {"type": "barrier", "solver": "osqp", "boundary": [0, 0, 1, 1]}}).safety
    assert safety.solver == "osqp" and safety.boundary == (0.0, 0.0, 1.0, 1.0)
    assert safety.sensing_radius is None


def _custom_tracker(gain: float = 1.0, *, needed: int, raw=None, anything: Any = None, table: dict | None = None,
                    weights: list[float] = [1, 2], pair: tuple = (0.0, 0.0), context=None):
    raise AssertionError("not built by the loader")


@pytest.fixture
def custom_tracker(monkeypatch):
    monkeypatch.setitem(registry._registered["tracker"], "custom_for_test", _custom_tracker)
    return "custom_for_test"


def test_a_plug_in_parameter_the_loader_does_not_check_is_kept_frozen(custom_tracker):
    tracker = scenario_from_dict({"tracker": {"type": custom_tracker, "needed": 2, "raw": {"a": [1, {"b": 2}]},
                                              "anything": [1, [2, 3]], "table": {"k": [4]},
                                              "weights": [3, 4, 5], "pair": [1, 2, 3]}}).tracker
    assert tracker.raw == (("a", (1, (("b", 2),))),)
    assert tracker.anything == (1, (2, 3))
    assert tracker.table == (("k", (4,)),)
    assert tracker.weights == (3.0, 4.0, 5.0) and type(tracker.weights[0]) is float   # list[float]: numbers
    assert tracker.pair == (1.0, 2.0, 3.0)      # a bare tuple: any length
    assert tracker.needed == 2 and tracker.gain == 1.0
    hash(tracker)
    defaults = scenario_from_dict({"tracker": {"type": custom_tracker, "needed": 1}}).tracker
    assert defaults.weights == (1, 2) and defaults.raw is None and defaults.table is None
    assert [name for name, _ in defaults.params] == ["gain", "needed", "raw", "anything", "table", "weights", "pair"]


def test_a_missing_required_plug_in_parameter_is_named(custom_tracker):
    assert refused({"tracker": {"type": custom_tracker}}) == "tracker.needed"
    assert refused({"tracker": {"type": custom_tracker, "needed": 1, "weights": ["x"]}}) == "tracker.weights.0"
    assert refused({"tracker": {"type": custom_tracker, "needed": 1, "context": 1}}) == "tracker.context"


def test_a_section_reads_its_parameters_as_attributes_and_by_get():
    tracker = Scenario().tracker
    assert tracker.gamma == 2.0 and tracker.get("gamma") == 2.0
    assert tracker.get("nope") is None and tracker.get("nope", 7) == 7
    with pytest.raises(AttributeError):
        tracker.nope
    with pytest.raises(AttributeError) as caught:
        tracker.__wrapped__
    assert caught.value.args == ("__wrapped__",)
    assert copy.deepcopy(tracker) == tracker
    assert tracker.to_dict() == {"type": "paper", **{name: p.default for name, p in registry.schema(
        registry.factory_for("tracker", "paper")).parameters.items()}}
    barrier = scenario_from_dict({"safety": {"type": "barrier", "boundary": [0, 0, 2, 2]}}).safety
    assert barrier.to_dict()["boundary"] == [0.0, 0.0, 2.0, 2.0]


# -- checks across fields (validate) --------------------------------------------------------------


@pytest.mark.parametrize("name", ["", "a/b", ".", "..", "a b", "x" * 101, "ä", "a\nb"],
                         ids=["empty", "slash", "dot", "dot_dot", "space", "too_long", "non_ascii", "newline"])
def test_a_name_that_is_not_a_plain_name_is_refused(name):
    assert field_of(validate, Scenario(name=name)) == "name"


@pytest.mark.parametrize("name", ["x" * 100, "...", "a.b_c-1", "A", "9"])
def test_a_plain_name_is_accepted(name):
    validate(Scenario(name=name))


def test_the_control_rate_divides_the_physics_rate():
    assert refused({"rates": {"physics_hz": 240, "control_hz": 50}}) == "rates.control_hz"
    assert refused({"rates": {"physics_hz": 48, "control_hz": 240}}) == "rates.control_hz"
    for control in (1, 48, 120, 240):
        assert scenario_from_dict({"rates": {"physics_hz": 240, "control_hz": control}}).rates.control_hz == control


def test_the_robot_count_is_at_most_max_robots():
    validate(Scenario(robots=Robots(count=MAX_ROBOTS)))
    assert field_of(validate, Scenario(robots=Robots(count=MAX_ROBOTS + 1))) == "robots.count"


def test_start_poses_are_one_per_robot():
    pose = [0, 0, 0]
    assert refused({"robots": {"count": 3, "start": [pose, pose]}}) == "robots.start"
    assert refused({"robots": {"count": 1, "start": [pose, pose]}}) == "robots.start"
    assert refused({"robots": {"count": 2, "start": []}}) == "robots.start"
    assert len(scenario_from_dict({"robots": {"count": 2, "start": [pose, pose]}}).robots.start) == 2


def test_a_fixed_camera_needs_its_eye_and_target():
    eye, target = [1, 2, 3], [0, 0, 0]
    assert refused({"recorder": {"camera": "fixed"}}) == "recorder.eye"
    assert refused({"recorder": {"camera": "fixed", "target": target}}) == "recorder.eye"
    assert refused({"recorder": {"camera": "fixed", "eye": eye}}) == "recorder.target"
    recorder = scenario_from_dict({"recorder": {"camera": "fixed", "eye": eye, "target": target}}).recorder
    assert recorder.eye == (1.0, 2.0, 3.0)
    scenario_from_dict({"recorder": {"camera": "follow"}})


def test_video_frames_have_even_sides_and_any_sides_without_video():
    assert refused({"recorder": {"width": 641}}) == "recorder.width"
    assert refused({"recorder": {"height": 481}}) == "recorder.height"
    assert refused({"recorder": {"width": 641, "height": 481}}) == "recorder.width"
    assert scenario_from_dict({"recorder": {"width": 642, "height": 2}}).recorder.height == 2
    assert scenario_from_dict({"recorder": {"video": False, "width": 641, "height": 481}}).recorder.width == 641


def test_snapshot_times_are_not_negative():
    assert scenario_from_dict({"recorder": {"snapshots": [0, 1.5]}}).recorder.snapshots == (0.0, 1.5)
    assert refused({"recorder": {"snapshots": [1, -1e-9]}}) == "recorder.snapshots"
    assert refused({"recorder": {"snapshots": [-2]}}) == "recorder.snapshots"


def test_an_obstacle_is_round_or_a_box_and_a_box_has_positive_sides():
    box = {"center": [1, 1], "size": [1, 1]}
    assert refused({"obstacles": [{"at": [0, 0]}, {"radius": 1}]}) == "obstacles.1.at"
    assert refused({"obstacles": [{"at": [0, 0]}, {"at": [2, 2], "box": box}]}) == "obstacles.1.box"
    assert refused({"obstacles": [{"box": {"center": [1, 1], "size": [1, 0]}}]}) == "obstacles.0.box.size"
    assert refused({"obstacles": [{"at": [0, 0]}, {"box": {"center": [1, 1], "size": [-1, 2]}}]}) \
        == "obstacles.1.box.size"
    s = scenario_from_dict({"obstacles": [{"box": {"center": [1, 1], "size": [1e-9, 2]}}]})
    assert s.obstacles[0].box.size == (1e-9, 2.0)


def test_a_planned_path_needs_start_and_goal_and_bounds_with_min_below_max():
    pose = [0, 0, 0]
    assert refused({"path": {"type": "planned", "goal": pose}}) == "path.start"
    assert refused({"path": {"type": "planned", "start": pose}}) == "path.goal"
    planned = {"type": "planned", "start": pose, "goal": [3, 0, 0]}
    for bounds in ([0, 0, 0, 1], [0, 0, 1, 0], [1, 0, 0, 1], [0, 1, 1, 0], [0, 0, -1, -1]):
        assert refused({"path": {**planned, "bounds": bounds}}) == "path.bounds", bounds
    assert scenario_from_dict({"path": {**planned, "bounds": [0, 0, 1e-9, 1e-9]}}).path.bounds[2] == 1e-9
    assert scenario_from_dict({"path": planned}).path.bounds is None
    scenario_from_dict({"path": {"type": "line", "bounds": [0, 0, 0, 0]}})   # only a planned path uses them


def test_ekf_fixes_come_at_most_at_the_control_rate():
    ekf = {"estimator": "ekf", "fix_rate": 48}
    assert scenario_from_dict({"sensing": ekf}).sensing.fix_rate == 48.0
    assert refused({"sensing": {**ekf, "fix_rate": 48.000001}}) == "sensing.fix_rate"
    assert refused({"rates": {"physics_hz": 240, "control_hz": 24}, "sensing": {**ekf, "fix_rate": 30}}) \
        == "sensing.fix_rate"
    scenario_from_dict({"sensing": {"estimator": "noisy", "fix_rate": 1000}})   # no fixes without the EKF


def test_loss_probabilities_are_below_one_and_a_burst_is_at_least_one_message():
    assert scenario_from_dict({"sensing": {"fix_loss": 0.999}}).sensing.fix_loss == 0.999
    assert refused({"sensing": {"fix_loss": 1}}) == "sensing.fix_loss"
    assert scenario_from_dict({"communication": {"loss": 0.999}}).communication.loss == 0.999
    assert refused({"communication": {"loss": 1}}) == "communication.loss"
    assert refused({"communication": {"loss": 2}}) == "communication.loss"
    assert scenario_from_dict({"communication": {"burst": 1}}).communication.burst == 1.0
    assert refused({"communication": {"burst": 0.999}}) == "communication.burst"


def test_a_fault_names_a_robot_of_the_team():
    ok = {"type": "stall", "robot": 0}
    assert scenario_from_dict({"robots": {"count": 3}, "faults": [ok, {"type": "stall", "robot": 2}]}).faults[1].robot == 2
    assert refused({"robots": {"count": 3}, "faults": [ok, {"type": "stall", "robot": 3}]}) == "faults.1.robot"
    assert refused({"robots": {"count": 1}, "faults": [{"type": "stall", "robot": 1}]}) == "faults.0.robot"


@pytest.mark.parametrize("fault_type", ROBOT_FAULTS)
def test_a_robot_fault_needs_its_robot(fault_type):
    assert refused({"faults": [{"type": "stall", "robot": 0}, {"type": fault_type}]}) == "faults.1.robot"
    assert scenario_from_dict({"faults": [{"type": fault_type, "robot": 1}]}).faults[0].type == fault_type


def test_a_failed_robot_stays_failed():
    assert refused({"faults": [{"type": "stall", "robot": 0}, {"type": "fail", "robot": 0, "duration": 1}]}) \
        == "faults.1.duration"
    assert scenario_from_dict({"faults": [{"type": "stall", "robot": 0, "duration": 1}]}).faults[0].duration == 1.0


@pytest.mark.parametrize("backend", ["kinematic", "ideal"])
@pytest.mark.parametrize("fault_type", BULLET_ONLY_FAULTS)
def test_wheel_contact_and_force_faults_need_the_pybullet_backend(backend, fault_type):
    fault = {"type": fault_type, "robot": 0}
    assert refused({"backend": backend, "faults": [{"type": "stall", "robot": 0}, fault]}) == "faults.1.type"
    assert scenario_from_dict({"backend": "pybullet", "faults": [fault]}).faults[0].type == fault_type


def test_stall_noise_dropout_and_fail_faults_run_on_every_backend():
    for backend in ("kinematic", "ideal"):
        faults = [{"type": t, "robot": 0} for t in ROBOT_FAULTS if t not in BULLET_ONLY_FAULTS]
        assert len(scenario_from_dict({"backend": backend, "faults": faults}).faults) == 4


def test_a_push_without_a_robot_acts_on_a_payload_that_must_be_there():
    push = {"type": "push", "force": [1, 0, 0]}
    assert refused({"faults": [{"type": "stall", "robot": 0}, push]}) == "faults.1.robot"
    for mode in ("carry", "push"):
        assert scenario_from_dict({"payload": {"mode": mode}, "faults": [push]}).faults[0].robot is None
    assert scenario_from_dict({"faults": [{**push, "robot": 1}]}).faults[0].force == (1.0, 0.0, 0.0)


# -- overrides -----------------------------------------------------------------------------------


def test_parse_overrides_takes_a_mapping_as_it_is_and_set_strings_as_yaml():
    assert parse_overrides(None) == {}
    given = {"seed": 3}
    parsed = parse_overrides(given)
    assert parsed == given and parsed is not given
    assert parse_overrides(["seed=3", " tracker.gamma = 4.5", "name=a=b", "description=", "path.center=[1, 2]"]) \
        == {"seed": 3, "tracker.gamma": 4.5, "name": "a=b", "description": None, "path.center": [1, 2]}
    assert field_of(parse_overrides, ["seed=1", "seed"]) == "--set seed"
    assert field_of(parse_overrides, ["seed=[1,"]) == "seed"
    assert field_of(parse_overrides, [" path.center =2024-13-01"]) == "path.center"   # no such date


def test_a_set_value_that_is_an_alias_bomb_is_refused_quickly_naming_its_key():
    start = time.perf_counter()
    assert field_of(parse_overrides, [f"name={BOMB}"]) == "name"
    assert field_of(parse_overrides, ["name=" + "[" * 40 + "]" * 40]) == "name"
    assert time.perf_counter() - start < 1


def test_the_type_of_a_section_is_set_before_its_parameters():
    """--set tracker.gamma=4 --set tracker.type=paper keeps γ = 4 on a kanayama scenario."""
    kanayama = {"tracker": {"type": "kanayama"}}
    for overrides in (["tracker.gamma=4", "tracker.type=paper"], {"tracker.gamma": 4, "tracker.type": "paper"}):
        tracker = scenario_from_dict(kanayama, overrides).tracker
        assert tracker.type == "paper" and tracker.gamma == 4.0
    tracker = scenario_from_dict({}, ["tracker.k_x=1", "tracker.type=kanayama"]).tracker
    assert tracker.type == "kanayama" and tracker.k_x == 1.0
    assert scenario_from_dict({}, ["tracker.type=kanayama", "tracker.type=proportional"]).tracker.type == "proportional"


def test_types_first_moves_only_the_type_of_a_plug_in_section_and_keeps_the_order_otherwise():
    items = {"tracker.gamma": 1, "path.type": "line", "safety.type": "barrier", "faults.0.type": "stall",
             "tracker.type": "paper", "tracker.type.x": 2, "type": 3, "coordinator.type": "paper", "seed": 4}
    assert [k for k, _ in _types_first(items)] == [
        "safety.type", "tracker.type", "coordinator.type",
        "tracker.gamma", "path.type", "faults.0.type", "tracker.type.x", "type", "seed"]
    assert dict(_types_first(items)) == items


def test_setting_the_same_type_keeps_the_parameters_and_a_new_type_starts_from_its_defaults():
    paper = {"tracker": {"type": "paper", "gamma": 3}}
    assert scenario_from_dict(paper, {"tracker.type": "paper"}).tracker.gamma == 3.0
    assert scenario_from_dict({"tracker": {"gamma": 3}}, {"tracker.type": "paper"}).tracker.gamma == 3.0   # default type
    assert scenario_from_dict(paper, {"tracker.type": "kanayama"}).tracker == scenario_from_dict(
        {"tracker": {"type": "kanayama"}}).tracker
    assert scenario_from_dict({"safety": None}, {"safety.type": "barrier"}).safety.type == "barrier"


def test_overrides_of_section_parameters_name_what_is_wrong():
    assert refused({}, overrides={"tracker.gama": 1}) == "tracker.gama"
    assert refused({"tracker": {"type": "kanayama"}}, overrides={"tracker.gamma": 1}) == "tracker.gamma"
    assert refused({"tracker": {"type": "nope"}}, overrides={"tracker.gamma": 1}) == "tracker.type"
    assert refused({}, overrides={"tracker.gamma.x": 1}) == "tracker.gamma"
    assert refused({"tracker": {"gamma": 2}}, overrides={"tracker.gamma.x": 1}) == "tracker.gamma"
    assert refused({}, overrides={"safety.gamma": 1}) == "safety.gamma"
    e = _error(lambda: scenario_from_dict({}, {"tracker.type.x": 1}))
    assert e.field_path == "tracker.type" and e.message.startswith("has no items")   # not an unknown field
    barrier = {"safety": {"type": "barrier", "boundary": [0, 0, 1, 1]}}
    assert scenario_from_dict(barrier, {"safety.boundary.2": 5}).safety.boundary == (0.0, 0.0, 5.0, 1.0)


def test_overrides_address_list_items_by_index_from_either_end():
    two = {"obstacles": [{"at": [0, 0]}, {"at": [5, 5]}]}
    s = scenario_from_dict(two, {"obstacles.-1.radius": 0.4, "obstacles.-2.radius": 0.3})
    assert [o.radius for o in s.obstacles] == [0.3, 0.4]
    assert scenario_from_dict(two, {"obstacles.1.radius": 0.5}).obstacles[1].radius == 0.5
    assert scenario_from_dict(two, {"obstacles.1": {"at": [7, 7]}}).obstacles[1].at == (7.0, 7.0)
    for index in ("2", "-3", "10"):
        assert refused(two, overrides={f"obstacles.{index}.radius": 1}) == f"obstacles.{index}"
    for index in ("x", "", "1.0", "+1", "--1", "²", "1e0"):
        assert refused(two, overrides={f"obstacles.{index}.radius": 1}) == f"obstacles.{index}", index
    assert refused({}, overrides={"obstacles.0.radius": 1}) == "obstacles.0"   # no obstacles yet


def test_an_override_fills_a_null_or_scalar_list_item_as_a_mapping():
    for item in (None, 5, "x"):
        assert scenario_from_dict({"obstacles": [item]}, {"obstacles.0.at": [1, 2]}).obstacles[0].at == (1.0, 2.0)


def test_overrides_of_number_lists_set_rows_and_items():
    s = scenario_from_dict({}, {"path.points.0.1": 3, "path.center.0": 5})
    assert s.path.points == ((0.0, 3.0), (4.0, 0.0))     # the default points, created then changed
    assert s.path.center == (5.0, 0.0)
    s = scenario_from_dict({"path": {"points": [[0, 0], [1, 1], [2, 2]]}}, {"path.points.-1": [9, 9]})
    assert s.path.points[2] == (9.0, 9.0) and s.path.points[1] == (1.0, 1.0)
    assert scenario_from_dict({"path": {}}, {"path.points.1.0": 5}).path.points == ((0.0, 0.0), (5.0, 0.0))
    assert refused({}, overrides={"recorder.snapshots.0": 1}) == "recorder.snapshots.0"   # () has no items
    assert refused({}, overrides={"robots.start.0": [0, 0, 0]}) == "robots.start"       # not set: no items
    assert refused({}, overrides={"payload.goal.0": 1}) == "payload.goal"


def test_an_override_below_a_value_that_has_no_fields_is_refused():
    assert refused({"duration": 5}, overrides={"duration.x": 1}) == "duration.x"
    assert refused({"robots": {"count": 3}}, overrides={"robots.count.x": 1}) == "robots.count.x"
    assert refused({}, overrides={"duration.x": 1}) == "duration"   # made a mapping, which is no number
    assert refused({}, overrides={"sed": 1}) == "sed"
    assert refused({}, overrides={"robots.joints.dek": "x"}) == "robots.joints.dek"
    assert refused({"faults": [{"robot": 0}]}, overrides={"faults.0.type.x": 1}) == "faults.0.type"
    assert scenario_from_dict({}, {"robots.joints.deck": None}).robots.joints.deck is None


def test_apply_override_creates_a_missing_section_from_its_defaults():
    data = {}
    apply_override(data, "payload.goal", [1, 2])
    defaults = {f.name: list(f.default) if isinstance(f.default, tuple) else f.default
                for f in dataclasses.fields(Payload)}
    assert data == {"payload": {**defaults, "goal": [1, 2]}}
    data = {}
    apply_override(data, "tracker.type", "kanayama")
    assert data == {"tracker": {"type": "kanayama"}}
    data = {"seed": 1}
    apply_override(data, "seed", 2)
    assert data == {"seed": 2}


def test_apply_override_sets_an_item_of_a_list_given_as_a_tuple():
    data = {"path": {"points": ((0, 0), (4, 0))}}
    apply_override(data, "path.points.1", [5, 0])
    assert data == {"path": {"points": [(0, 0), [5, 0]]}} and isinstance(data["path"]["points"], list)


def test_scenario_from_dict_leaves_its_input_alone_and_applies_changes_after_overrides():
    data = {"robots": {"count": 2}, "path": {"points": [[0, 0], [1, 0]]}}
    before = copy.deepcopy(data)
    s = scenario_from_dict(data, {"robots.count": 4, "path.points.1.0": 2, "seed": 1}, seed=2, backend=None)
    assert data == before
    assert s.robots.count == 4 and s.path.points[1] == (2.0, 0.0) and s.seed == 2 and s.backend == "pybullet"
    assert scenario_from_dict({"seed": 4}, seed=None).seed == 4
    assert scenario_from_dict({}, backend="kinematic").backend == "kinematic"
    # Python tuples where YAML gives lists (a list of items, a list of numbers) are taken alike
    s = scenario_from_dict({"obstacles": ({"at": (1, 2)},), "path": {"points": ((0, 0), (4, 0))}},
                           {"path.points.1": [5, 0]})
    assert s.obstacles[0].at == (1.0, 2.0) and s.path.points == ((0.0, 0.0), (5.0, 0.0))


# -- YAML limits ---------------------------------------------------------------------------------

def _billion_laughs() -> str:
    """Nine levels of ten aliases each, in flow style (one line): 10⁹ strings expanded."""
    levels = ["&a [" + ", ".join(["lol"] * 10) + "]"]
    levels += [f"&{c} [" + ", ".join([f"*{p}"] * 10) + "]" for p, c in zip("abcdefgh", "bcdefghi")]
    return "[" + ", ".join(levels) + "]"


BOMB = _billion_laughs()


def test_yaml_of_nothing_is_none_and_plain_yaml_loads():
    assert safe_load_yaml("") is None and safe_load_yaml("# a comment\n") is None
    assert safe_load_yaml("a: [1, 2.5, x]\nb: {c: null}") == {"a": [1, 2.5, "x"], "b": {"c": None}}
    assert safe_load_yaml("a: &x [1, 2]\nb: *x") == {"a": [1, 2], "b": [1, 2]}


def test_a_billion_laughs_is_refused_before_it_is_built():
    start = time.perf_counter()
    with pytest.raises(YAMLLimitError):
        safe_load_yaml(BOMB)
    assert time.perf_counter() - start < 1


def _aliases(k: int, r: int, one_more: bool = False) -> str:
    """A list of k numbers, then r aliases of it: the aliases add r (k + 1) nodes; one_more: and
    an alias of an anchored number, which adds one node."""
    return ("a: &x [" + ", ".join(["1"] * k) + "]\nb: [" + ", ".join(["*x"] * r) + "]\n"
            + ("c: &n 1\nd: *n\n" if one_more else ""))


def test_aliases_may_add_max_nodes_and_not_one_more():
    k = 99
    r = MAX_YAML_ALIAS_NODES // (k + 1)
    assert r * (k + 1) == MAX_YAML_ALIAS_NODES
    assert len(safe_load_yaml(_aliases(k, r))["b"]) == r
    assert safe_load_yaml(_aliases(k, r - 1, one_more=True))["d"] == 1
    with pytest.raises(YAMLLimitError):
        safe_load_yaml(_aliases(k, r, one_more=True))
    with pytest.raises(YAMLLimitError):
        safe_load_yaml(_aliases(k, r + 1))


def _chain(levels: int) -> str:
    """A document `levels` deep: nested lists around a number (the number is a level)."""
    return "[" * (levels - 1) + "1" + "]" * (levels - 1)


def test_a_document_may_nest_max_depth_levels_and_not_one_more():
    assert safe_load_yaml(_chain(MAX_YAML_DEPTH)) is not None
    with pytest.raises(YAMLLimitError):
        safe_load_yaml(_chain(MAX_YAML_DEPTH + 1))


def test_depth_counts_the_nesting_reached_through_an_anchor_already_counted():
    """The anchored list, inner levels deep, is counted first through its alias `b` (shallow);
    `a` holds it `outer` levels deeper. Depth: the mapping, outer lists, inner lists, the number."""
    def doc(outer, inner):
        return "a: " + "[" * outer + "&x " + "[" * inner + "1" + "]" * inner + "]" * outer + "\nb: *x\n"
    inner = 20
    outer = MAX_YAML_DEPTH - 2 - inner
    assert safe_load_yaml(doc(outer, inner))["b"] is not None
    with pytest.raises(YAMLLimitError):
        safe_load_yaml(doc(outer + 1, inner))


def test_a_recursive_alias_is_refused():
    with pytest.raises(YAMLLimitError):
        safe_load_yaml("a: &a [1, *a]")
    with pytest.raises(YAMLLimitError):
        safe_load_yaml("&a {b: *a}")


def test_nesting_thousands_deep_is_refused_quickly():
    start = time.perf_counter()
    for levels in (1000, 100_000):
        with pytest.raises(yaml.YAMLError):
            safe_load_yaml("[" * levels + "]" * levels)
    assert time.perf_counter() - start < 1


def test_without_libyaml_a_nesting_that_exhausts_the_stack_is_a_limit_error(monkeypatch):
    """The pure-Python composer recurses: a RecursionError becomes YAMLLimitError."""
    monkeypatch.delattr(yaml, "CSafeLoader", raising=False)
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(len(traceback.extract_stack()) + 120)
    try:
        with pytest.raises(YAMLLimitError):
            safe_load_yaml("[" * 200 + "]" * 200)
    finally:
        sys.setrecursionlimit(limit)
    assert safe_load_yaml("a: [1, {b: 2}]") == {"a": [1, {"b": 2}]}   # the pure-Python loader works otherwise


@pytest.mark.parametrize("text", ["seed: 1" + "0" * 5000, "seed: 2024-13-01"])
def test_a_yaml_value_python_cannot_build_is_a_yaml_error(text, tmp_path):
    with pytest.raises(yaml.YAMLError):
        safe_load_yaml(text)
    path = tmp_path / "s.yaml"
    path.write_text(text)
    assert field_of(load_scenario, path) == "(yaml)"


# -- files and names ------------------------------------------------------------------------------


def test_the_library_is_the_yaml_files_of_the_scenarios_package():
    library = scenario_library()
    assert library == {p.stem: p for p in LIBRARY_DIR.glob("*.yaml")}
    assert DEFAULT_SCENARIO in library and "__init__" not in library


def test_resolve_source_finds_library_names_and_files():
    library = scenario_library()
    assert resolve_source(None) == library[DEFAULT_SCENARIO]
    assert resolve_source("swarm") == library["swarm"]
    assert resolve_source(library["swarm"]) == library["swarm"]
    assert source_label("swarm") == "swarm" and source_label(None) == DEFAULT_SCENARIO
    assert source_label(str(library["swarm"])) == "swarm"   # a library file given by its path


def test_resolve_source_takes_a_file_under_any_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("plain", "a.txt", "swarm"):   # a file shadows a library name
        Path(name).write_text("name: x\n")
        assert resolve_source(name) == Path(name)
        assert source_label(name) == name
    assert load_scenario("swarm").name == "x"
    copy_ = tmp_path / "copy.yaml"
    copy_.write_text((LIBRARY_DIR / "swarm.yaml").read_text())
    assert source_label(copy_) == str(copy_)


def _error(call, *args):
    with pytest.raises(ScenarioError) as caught:
        call(*args)
    return caught.value


def _labelled(path) -> str:
    """How resolve_source names a path in its errors: the path up to 80 characters, else its first 59 and its
    length (a tmp_path under pytest-xdist is longer; test_a_label_of_80_characters_is_kept_and_one_of_81_is_shortened)."""
    text = str(path)
    return text if len(text) <= 80 else f"{text[:59]}…({len(text)} characters)"


def test_a_missing_file_or_unknown_name_is_refused_as_such(tmp_path):
    for missing in (tmp_path / "nope.yaml", tmp_path / "nope.yml", tmp_path / "nope"):
        e = _error(resolve_source, missing)
        assert (e.field_path, e.source) == ("(file)", _labelled(missing)) and e.message.startswith("no such file")
    e = _error(resolve_source, "swarn")
    assert (e.field_path, e.source) == ("(scenario)", "swarn") and "'swarm'" in e.message
    e = _error(resolve_source, "zzzzzzzzzz")
    assert e.field_path == "(scenario)" and e.message.endswith(", ".join(sorted(scenario_library())))
    plain = tmp_path / "plain"
    plain.write_text("x")
    e = _error(resolve_source, plain / "below.yaml")          # NotADirectoryError: simply not there
    assert e.field_path == "(file)" and e.message.startswith("no such file")


def test_a_missing_yaml_file_is_a_file_even_without_a_directory_in_its_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("swarm.yaml", "nope.yml"):   # not looked up in the library
        e = _error(resolve_source, name)
        assert (e.field_path, e.source) == ("(file)", name)
    assert _error(resolve_source, "nope.txt").field_path == "(scenario)"
    assert _error(resolve_source, f"sub{os.sep}nope").field_path == "(file)"


def test_a_path_that_is_not_a_regular_file_is_named_by_its_kind(tmp_path):
    """The kind of the file is the point of the message."""
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    sock_path = tmp_path / "s.yaml"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    try:
        for path, kind in ((tmp_path, "a directory"), (fifo, "a FIFO (named pipe)"), (Path("/dev/null"),
                           "a character device"), (sock_path, "a socket")):
            e = _error(resolve_source, path)
            assert (e.field_path, e.source) == ("(file)", _labelled(path))
            assert e.message == f"is {kind}, not a scenario file"
    finally:
        sock.close()


def test_a_path_the_file_system_cannot_use_is_refused_with_a_short_label(tmp_path):
    long_name = "a" * 5000 + ".yaml"
    e = _error(resolve_source, long_name)
    assert e.field_path == "(file)" and e.message.startswith("cannot use this path")
    assert e.source == "a" * 59 + "…(5005 characters)"
    loop_a, loop_b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    loop_a.symlink_to(loop_b)
    loop_b.symlink_to(loop_a)
    e = _error(resolve_source, loop_a)
    assert e.field_path == "(file)" and e.message.startswith("cannot use this path")


def test_a_label_of_80_characters_is_kept_and_one_of_81_is_shortened():
    e = _error(resolve_source, "q" * 80)
    assert e.source == "q" * 80
    e = _error(resolve_source, "q" * 81)
    assert e.source == "q" * 59 + "…(81 characters)" and len(e.source) <= 80


def test_load_scenario_names_the_file_in_each_error(tmp_path):
    def write(text, name="s.yaml", mode="w"):
        path = tmp_path / name
        path.write_bytes(text) if mode == "wb" else path.write_text(text)
        return path

    for text in ("", "# nothing\n", "---\n"):
        e = _error(load_scenario, write(text))
        assert (e.field_path, e.source) == ("(file)", str(tmp_path / "s.yaml")) and "empty" in e.message
    e = _error(load_scenario, write(b"name: \xff\xfe\n", mode="wb"))
    assert (e.field_path, e.source) == ("(file)", str(tmp_path / "s.yaml"))
    e = _error(load_scenario, write("- 1\n- 2\n"))
    assert e.field_path == "(top level)" and e.source == str(tmp_path / "s.yaml")
    e = _error(load_scenario, write("robots: {count: 0}\n"))
    assert e.field_path == "robots.count" and e.source == str(tmp_path / "s.yaml")
    e = _error(load_scenario, write(f"name: {BOMB}\n"))
    assert e.field_path == "(yaml)" and e.source == str(tmp_path / "s.yaml")
    with pytest.raises(YAMLLimitError) as limit:
        safe_load_yaml(f"name: {BOMB}\n")
    assert e.message == str(limit.value)           # no mark: the limit's own line
    e = _error(load_scenario, write("name: x\nseed: a: 1\n"))
    # the mark is 0-based in PyYAML: the second ':' of line 2 is its 8th character
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)("name: x\nseed: a: 1\n")   # scenario.py's safe loader
    with pytest.raises(yaml.YAMLError) as syntax:
        loader.get_single_data()
    loader.dispose()
    assert e.field_path == "(yaml)" and e.message == f"line 2, column 8: {syntax.value.problem}"
    e = _error(lambda: load_scenario("paper_fig2", {"tracker.k": -3}))
    assert (e.field_path, e.source) == ("tracker.k", "paper_fig2")


@pytest.mark.skipif(not Path("/proc/self/mem").exists(), reason="Linux /proc")
def test_a_regular_file_that_cannot_be_read_is_refused_as_a_file():
    e = _error(load_scenario, "/proc/self/mem")     # a regular file whose reading fails (EIO)
    assert (e.field_path, e.source) == ("(file)", "/proc/self/mem") and e.message.startswith("cannot read")


def test_load_scenario_applies_overrides_then_changes(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: mine\nseed: 5\nrobots: {count: 2}\n")
    s = load_scenario(path, ["seed=3", "robots.count=4"], backend="kinematic")
    assert (s.name, s.seed, s.robots.count, s.backend) == ("mine", 3, 4, "kinematic")
    assert load_scenario(path, {"seed": 3}, seed=7).seed == 7
    assert load_scenario(path, seed=None).seed == 5
    assert load_scenario(path) == scenario_from_dict({"name": "mine", "seed": 5, "robots": {"count": 2}})


# -- writing it out ---------------------------------------------------------------------------------


def _rich():
    return scenario_from_dict({
        "name": "rich", "description": "ρ_i and ω", "seed": 7, "backend": "kinematic",
        "robots": {"count": 2, "start": [[0, 0, 90], [1, 0, 0]]},
        "formation": {"shape": "offsets", "offsets": [[0, 0.5], [0, -0.5]]},
        "path": {"type": "planned", "start": [0, 0, 0], "goal": [4, 0, 0], "bounds": [-1, -1, 5, 1]},
        "obstacles": [{"at": [2, 0.8], "radius": 0.2}, {"box": {"center": [3, -1], "size": [1, 0.2], "yaw": 10}}],
        "faults": [{"type": "stall", "robot": 1, "at": 2, "duration": 1}],
        "tracker": {"type": "kanayama", "k_x": 1.5},
        "safety": {"type": "barrier", "boundary": [-2, -2, 6, 2]},
        "recorder": {"camera": "fixed", "eye": [0, 0, 5], "target": [2, 0, 0], "snapshots": [1, 2]},
    })


def test_to_yaml_loads_back_to_the_same_scenario_in_field_order():
    s = _rich()
    text = s.to_yaml()
    assert scenario_from_dict(yaml.safe_load(text)) == s
    assert scenario_from_dict(safe_load_yaml(text)) == s
    assert list(yaml.safe_load(text)) == [f.name for f in dataclasses.fields(Scenario)]   # not sorted
    assert "ρ_i and ω" in text                          # unicode as it is, not escaped
    assert "  center: [0.0, 0.0]\n" in text             # lists of numbers in flow style


def test_to_dict_is_plain_yaml_data_with_every_field():
    d = _rich().to_dict()

    def plain(value):
        if isinstance(value, dict):
            return all(isinstance(k, str) and plain(v) for k, v in value.items())
        if isinstance(value, list):
            return all(plain(v) for v in value)
        return value is None or isinstance(value, (bool, int, float, str))

    assert plain(d)
    assert d["obstacles"][1] == {"at": None, "radius": 0.25, "box": {"center": [3.0, -1.0], "size": [1.0, 0.2],
                                                                        "yaw": 10.0}}
    assert d["tracker"]["type"] == "kanayama" and d["tracker"]["k_x"] == 1.5
    assert d["safety"]["boundary"] == [-2.0, -2.0, 6.0, 2.0]
    assert d["robots"]["start"] == [[0.0, 0.0, 90.0], [1.0, 0.0, 0.0]]
    assert set(d["robots"]["joints"]) == {f.name for f in dataclasses.fields(Robots().joints)}
    assert Scenario().to_dict()["faults"] == [] and Scenario().to_dict()["obstacles"] == []


def test_replace_changes_only_the_given_fields():
    s = _rich()
    t = s.replace(seed=8, name="other")
    assert (t.seed, t.name) == (8, "other")
    assert dataclasses.replace(t, seed=7, name="rich") == s


def _description_lines(description: str) -> list[str]:
    text = Scenario(description=description).to_yaml()
    assert yaml.safe_load(text)["description"] == description        # folding never changes the value
    lines = text.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("description: "))
    end = next(i for i in range(start + 1, len(lines)) if not lines[i].startswith("  "))
    return lines[start:end]


def test_to_yaml_folds_lines_at_100_columns():
    """yaml breaks a plain scalar at a space once the column is past the width: a first word
    ending at column 100 stays on the line, one ending at column 101 sends the rest on."""
    prefix = len("description: ")
    at_100 = "x" * (100 - prefix) + " tail"
    assert _description_lines(at_100) == ["description: " + at_100]               # 105 characters, one line
    at_101 = "x" * (101 - prefix) + " tail"
    assert _description_lines(at_101) == ["description: " + "x" * (101 - prefix), "  tail"]


# -- the field reference (docs/scenario-fields.md) ---------------------------------------------


def expected_rows():
    """(path, unit, default, doc, type) of each row, from the dataclass specs and factory schemas."""
    rows = []

    def walk(cls, prefix):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            path = f"{prefix}{f.name}"
            hint = hints[f.name]
            if hint is Section:
                kind = f.metadata["kind"]
                rows.append((f"{path}.type", "", registry.DEFAULT_TYPES[kind], f.metadata["doc"], None))
                for type_name in registry.builtin_names(kind):
                    for p in registry.schema(registry.factory_for(kind, type_name)).parameters.values():
                        rows.append((f"{path}.{p.name}", p.meta.unit, p.default, p.meta.doc, type_name))
            elif dataclasses.is_dataclass(hint):
                walk(hint, path + ".")
            elif dataclasses.is_dataclass(_base(hint)):
                rows.append((path, "", None, f.metadata["doc"], None))
                walk(_base(hint), path + ".")
            elif (cls, f.name) in ELEMENT_TYPES:
                rows.append((path, "", [], f.metadata["doc"], None))
                walk(ELEMENT_TYPES[(cls, f.name)], path + ".N.")
            else:
                if f.default is not dataclasses.MISSING:
                    default = f.default
                elif f.default_factory is not dataclasses.MISSING:
                    default = f.default_factory()
                else:
                    default = "(required)"
                rows.append((path, f.metadata["unit"], default, f.metadata["doc"], None))

    walk(Scenario, "")
    return rows


def _as_lists(value):
    return [_as_lists(v) for v in value] if isinstance(value, (list, tuple)) else value


def test_the_field_table_has_a_row_for_each_field_in_order_with_unit_default_and_doc():
    lines = field_reference().split("\n")
    assert lines[:2] == ["| field | unit | default | description |", "|---|---|---|---|"]
    expected = expected_rows()
    assert len(lines) - 2 == len(expected)
    for line, (path, unit, default, doc, type_name) in zip(lines[2:], expected):
        assert line.startswith("| `") and line.endswith(" |"), line
        cells = [c.strip() for c in line[1:-1].split("|")]
        assert len(cells) == 4, line    # a | inside a description would split the row
        name, unit_shown, default_shown, doc_shown = cells
        assert name == f"`{path}`" and unit_shown == unit
        assert default_shown.startswith("`") and default_shown.endswith("`")
        shown = default_shown[1:-1]
        if default == "(required)":
            assert shown == "(required)"
        else:
            assert yaml.safe_load(shown) == _as_lists(default), (path, shown)
        prefix = f"type {type_name}: " if type_name else ""
        assert doc_shown == prefix + doc.replace("|", "/").strip(), path


def test_the_field_table_names_the_nested_list_and_plug_in_fields():
    paths = [line.split("|")[1].strip().strip("`") for line in field_reference().split("\n")[2:]]
    for path in ("rates.physics_hz", "robots.joints.deck", "obstacles", "obstacles.N.at", "obstacles.N.box",
                 "obstacles.N.box.center", "faults.N.type", "tracker.type", "tracker.gamma", "tracker.k_x",
                 "safety.boundary", "coordinator.c0", "completion.tolerance"):
        assert path in paths, path
    assert paths.count("tracker.obstacle_distance") == 3     # paper, kanayama, proportional
    table = field_reference()
    assert "| `faults.N.type` |  | `(required)` |" in table
    assert "| `obstacles.N.box` | | `null` |" in table
    assert "| `duration` | s | `60.0` |" in table
