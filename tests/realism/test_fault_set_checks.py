"""A fault set's shape is checked before any trial is drawn (``testbed.realism.fault_sets``):
each refusal names the field a user has to change, each accepted form is the set as written.
What mutation testing judges ``check_fault_set``, ``load_fault_set`` and ``with_parameters`` by
(the CLI's refusals in tests/realism/test_fault_sets.py cover five of them end to end)."""

import copy

import pytest

from testbed.errors import ScenarioError
from testbed.realism.fault_sets import STANDARD, check_fault_set, load_fault_set, with_parameters


def _file(directory, name, content):
    """directory / name holding content (bytes or text); None: no file there."""
    path = directory / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    return path

@pytest.mark.parametrize("data, line", [
    ([{"type": "stall"}],
     "(top level): a fault set is a mapping (faults, sensing, communication), got list"),
    ("faults",
     "(top level): a fault set is a mapping (faults, sensing, communication), got str"),
    ({"sensing": {}, "zzz": 1, "fualts": []},
     "fualts: unknown key; a fault set has faults, sensing, communication"),   # the first unknown key, sorted
    ({"faults": {"type": "stall"}},
     "faults: must be a list of fault entries, got dict"),   # a mapping, not a list of entries
    ({"faults": [{"type": "stall"}, "stall"]},
     "faults.1: each entry is a mapping with a type (stall, push, ...)"),
    ({"faults": [{"type": "stall"}, {"robot": 0}]},
     "faults.1: each entry is a mapping with a type (stall, push, ...)"),   # an entry without a type
    ({"faults": [{"type": "stall", "robot": "some"}]},
     "faults.0.robot: an index, any or each, got 'some'"),
    ({"faults": [{"type": "stall", "robot": True}]},
     "faults.0.robot: an index, any or each, got True"),   # a bool is no index
    ({"faults": [{"type": "stall", "robot": 1.0}]},
     "faults.0.robot: an index, any or each, got 1.0"),
    ({"faults": [{"type": "stall", "direction": "along"}]},
     "faults.0.direction: only a push has a direction"),   # only a push has one
    ({"faults": [{"type": "push", "direction": "up"}]},
     "faults.0.direction: across, along or [x, y, z], got 'up'"),
    ({"faults": [{"type": "push", "direction": [0, 1]}]},
     "faults.0.direction: across, along or [x, y, z], got [0, 1]"),
    ({"faults": [{"type": "push", "direction": [0, float("nan"), 0]}]},
     "faults.0.direction: across, along or [x, y, z], got [0, nan, 0]"),
    ({"faults": [{"type": "push", "direction": [0, True, 0]}]},
     "faults.0.direction: across, along or [x, y, z], got [0, True, 0]"),
    ({"faults": [{"type": "push", "force": [1, 2, 3], "direction": "along"}]},
     "faults.0.force: a force [fx, fy, fz] has its direction; drop direction"),
    ({"faults": [{"type": "stall", "force": [1, 2, 3]}]},
     "faults.0.force: a finite number or a range [low, high], got [1, 2, 3]"),   # a vector only for a push
    ({"faults": [{"type": "stall", "at": True}]},
     "faults.0.at: a finite number or a range [low, high], got True"),
    ({"faults": [{"type": "stall", "at": float("inf")}]},
     "faults.0.at: a finite number or a range [low, high], got inf"),
    ({"faults": [{"type": "stall", "at": "3"}]},
     "faults.0.at: a finite number or a range [low, high], got '3'"),
    ({"faults": [{"type": "stall", "at": [4, 3]}]},
     "faults.0.at: a range is [low, high] with low ≤ high, got [4, 3]"),
    ({"faults": [{"type": "stall", "at": [3, 4, 5]}]},
     "faults.0.at: a finite number or a range [low, high], got [3, 4, 5]"),
    ({"faults": [{"type": "stall", "at": [3, float("nan")]}]},
     "faults.0.at: a finite number or a range [low, high], got [3, nan]"),
    ({"faults": [{"type": "stall"}, {"type": "stall", "duration": [2, 1]}]},
     "faults.1.duration: a range is [low, high] with low ≤ high, got [2, 1]"),
    ({"sensing": [0.1]},
     "sensing: must be a mapping of sensing fields, got list"),
    ({"communication": 0.05},
     "communication: must be a mapping of communication fields, got float"),
    ({"sensing": {"position_noise": 0.1}, "communication": {"delay": [0.2, 0.1]}},
     "communication.delay: a range is [low, high] with low ≤ high, got [0.2, 0.1]"),
    ({"sensing": {"heading_noise": None}},
     "sensing.heading_noise: a finite number or a range [low, high], got None"),
], ids=["list", "text", "unknown_key", "faults_mapping", "entry_text", "entry_no_type", "robot_word",
        "robot_bool", "robot_float", "direction_not_push", "direction_word", "direction_short", "direction_nan",
        "direction_bool", "vector_force_and_direction", "vector_force_not_push", "at_bool", "at_inf", "at_text",
        "range_reversed", "range_three", "range_nan", "second_entry", "sensing_list", "communication_number",
        "section_range", "section_none"])
def test_a_malformed_set_is_refused_naming_its_field(data, line):
    with pytest.raises(ScenarioError) as bad:
        check_fault_set(data)
    assert str(bad.value) == line


def test_every_accepted_form_is_the_set_as_written():
    data = {"faults": [
        {"type": "stall", "robot": "any", "at": [3, 3], "duration": 2},          # low = high is a range
        {"type": "wheel_noise", "robot": "each", "std": 0.05, "bias": [-0.02, 0.02]},
        {"type": "stall", "robot": 0, "at": 1.5},
        {"type": "push", "at": 4, "force": [5, 15], "direction": [1, 1, 0]},
        {"type": "push", "at": 4, "force": [1.0, -2.0, 0.0]},                   # a vector force, no direction
        {"type": "push", "at": 4, "force": 3, "direction": "along"},
        {"type": "push", "at": 4, "force": 3, "direction": "across"},
        {"type": "wheel_slip", "robot": 1, "wheel": "left"},                     # the wheel is a name
    ], "sensing": {"position_noise": [0, 0.01]}, "communication": {"delay": 0.05, "loss": 0}}
    kept = copy.deepcopy(data)
    assert check_fault_set(data) is data and data == kept
    assert check_fault_set({}) == {} and check_fault_set({"faults": []}) == {"faults": []}


def test_a_fault_set_file_is_read_checked_and_named_in_its_errors(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing drawn\n")
    assert load_fault_set(empty) == {}
    good = tmp_path / "good.yaml"
    good.write_text("faults: [{type: stall, robot: any, at: [3, 20]}]\ncommunication: {loss: 0.05}\n")
    assert load_fault_set(good) == {"faults": [{"type": "stall", "robot": "any", "at": [3, 20]}],
                                    "communication": {"loss": 0.05}}
    cases = {"missing.yaml": None, "binary.yaml": b"\xff\xfe\x00faults", "broken.yaml": "faults:\n  - {type: [\n",
             "shape.yaml": "faults:\n  - {type: stall, at: [5, 1]}\n", "top.yaml": "- stall\n"}
    fields = {}
    for name, content in cases.items():
        path = _file(tmp_path, name, content)
        with pytest.raises(ScenarioError) as bad:
            load_fault_set(path)
        assert bad.value.source == str(path), name          # every error names the file
        fields[name] = bad.value.field_path
    assert fields == {"missing.yaml": "(file)", "binary.yaml": "(file)", "broken.yaml": "(yaml)",
                      "shape.yaml": "faults.0.at", "top.yaml": "(top level)"}
    with pytest.raises(ScenarioError) as bad:
        load_fault_set(tmp_path / "broken.yaml")
    assert bad.value.message.startswith("line 3, column 1: ")   # where the parser stopped, counted from 1


def test_a_parameter_changes_every_entry_of_its_type_and_leaves_the_set_given_alone():
    spec = {"faults": [{"type": "stall", "robot": 0, "at": 3.0}, {"type": "wheel_noise", "robot": "each"},
                       {"type": "stall", "robot": 1, "at": [4.0, 6.0]}]}
    kept = copy.deepcopy(spec)
    changed = with_parameters(spec, {"fault_set.stall.at": [8.0, 9.0], "fault_set.communication.loss": 0.1,
                                     "fault_set.sensing.position_noise": 0.01})
    assert spec == kept                                      # a copy is changed, not the caller's set
    assert [e.get("at") for e in changed["faults"]] == [[8.0, 9.0], None, [8.0, 9.0]]
    assert changed["communication"] == {"loss": 0.1} and changed["sensing"] == {"position_noise": 0.01}
    assert with_parameters(spec, {}) == spec
    standard = with_parameters(STANDARD, {"fault_set.communication.delay": 0.2})
    assert standard["communication"] == {"delay": 0.2, "loss": 0.05} and STANDARD["communication"]["delay"] == 0.05


def test_a_push_force_parameter_keeps_or_drops_the_direction_as_its_form_needs():
    along = {"faults": [{"type": "push", "at": 3.0, "force": 5.0, "direction": "along"}]}
    bare = {"faults": [{"type": "push", "at": 3.0, "force": [1.0, 0.0, 0.0]}]}
    assert with_parameters(along, {"fault_set.push.force": 9.0})["faults"][0]["direction"] == "along"
    assert with_parameters(bare, {"fault_set.push.force": 9.0})["faults"][0] == {
        "type": "push", "at": 3.0, "force": 9.0, "direction": "across"}   # a magnitude needs a direction
    vector = with_parameters(along, {"fault_set.push.force": [0.0, 2.0, 0.0]})["faults"][0]
    assert vector == {"type": "push", "at": 3.0, "force": [0.0, 2.0, 0.0]}   # a vector has its own
    stall = {"faults": [{"type": "stall", "at": 3.0}]}
    assert with_parameters(stall, {"fault_set.stall.force": 9.0})["faults"][0] == {"type": "stall", "at": 3.0,
                                                                                    "force": 9.0}


def test_a_parameter_of_another_shape_or_of_no_entry_is_refused_naming_it():
    for key in ("fault_set.push", "fault_set.push.force.x", "push.force", "fault_sets.push.force"):
        with pytest.raises(ScenarioError) as bad:
            with_parameters(STANDARD, {key: 1.0})
        assert bad.value.field_path == key
    with pytest.raises(ScenarioError) as bad:
        with_parameters(STANDARD, {"fault_set.fail.at": 3.0})
    assert str(bad.value) == ("fault_set.fail.at: the fault set has no 'fail' entry; it has: communication, push, "
                              "sensing, stall, wheel_noise")
    with pytest.raises(ScenarioError) as bad:
        with_parameters({}, {"fault_set.fail.at": 3.0})
    assert bad.value.message.endswith("it has: communication, sensing")
    with pytest.raises(ScenarioError) as bad:
        with_parameters(STANDARD, {"fault_set.stall.at": [9.0, 1.0]})   # the changed set is checked again
    assert bad.value.field_path == "faults.1.at"


def test_a_fault_set_file_s_errors_say_what_is_wrong_in_one_line(tmp_path):
    """The message after the field: the OS's reason, the decoder's, the parser's problem at its line
    and column, the limit's (no line: refused before parsing), the type that is not a mapping or list."""
    files = {"missing.yaml": None, "binary.yaml": b"\xff\xfe\x00faults", "broken.yaml": "faults:\n  - {type: [\n",
             "deep.yaml": "faults: " + "[" * 40 + "]" * 40 + "\n", "top.yaml": "- stall\n",
             "faults.yaml": "faults: {type: stall}\n"}
    messages = {}
    for name, content in files.items():
        path = _file(tmp_path, name, content)
        with pytest.raises(ScenarioError) as bad:
            load_fault_set(path)
        messages[name] = bad.value.message
    assert messages == {
        "missing.yaml": "cannot read: No such file or directory",
        "binary.yaml": "cannot read: 'utf-8' codec can't decode byte 0xff in position 0: invalid start byte",
        "broken.yaml": "line 3, column 1: did not find expected node content",
        "deep.yaml": "nested more than 32 levels deep",
        "top.yaml": "a fault set is a mapping (faults, sensing, communication), got list",
        "faults.yaml": "must be a list of fault entries, got dict"}


def test_a_push_parameter_other_than_force_keeps_its_direction():
    along = {"faults": [{"type": "push", "at": 3.0, "force": 5.0, "direction": "along"}]}
    assert with_parameters(along, {"fault_set.push.at": 4.0})["faults"][0] == {
        "type": "push", "at": 4.0, "force": 5.0, "direction": "along"}
    bare = {"faults": [{"type": "push", "at": 3.0, "force": [1.0, 0.0, 0.0]}]}    # no direction to drop
    assert with_parameters(bare, {"fault_set.push.force": [0.0, 1.0, 0.0]})["faults"][0] == {
        "type": "push", "at": 3.0, "force": [0.0, 1.0, 0.0]}
