"""The one line a refused scenario shows (testbed.scenario): what is wrong, the value given and,
where one is close, the name meant. tests/scenario/test_scenario_validation.py checks which
field each refusal names; here the whole line is checked for a refusal of each kind."""

import pytest
import yaml

from testbed.errors import ScenarioError
from testbed.scenario import YAMLLimitError, load_scenario, parse_overrides, safe_load_yaml, scenario_from_dict


@pytest.mark.parametrize("overrides, line", [
    ({"duration": 0}, "duration: must be > 0, got 0"),
    ({"duration": -2.5}, "duration: must be > 0, got -2.5"),
    ({"formation": {"pair_weight": -1}}, "formation.pair_weight: must be ≥ 0, got -1"),
    ({"robots": {"count": 0}}, "robots.count: must be an integer ≥ 1, got 0"),
    ({"tracker": {"type": 3}}, "tracker.type: must be text (a built-in name or 'package.module:factory'), got an integer 3"),
    ({"obstacles": [{"box": {"center": [0.0, 0.0], "size": [0.0, 1.0]}}]},
     "obstacles.0.box.size: side lengths must be > 0, got [0.0, 1.0]"),
    ({"obstacles": [{"at": 3.0, "radius": 0.2}]}, "obstacles.0.at: must be a list, got a number 3.0"),
    ({"obstacles.first.radius": 0.5}, "obstacles.first: is a list item: expected an index, got 'first'"),
    ({"obstacles.5.radius": 0.5},
     "obstacles.5: index 5 is out of range: the list has 1 items (to add items, set the whole list: --set obstacles=[...])"),
    ({"duration.x": 1}, "duration.x: duration has no fields to set"),
    ({"tracker.gama": 1}, "tracker.gama: unknown field (did you mean 'gamma'?) (of tracker type 'paper')"),
    ({"robots.cont": 1}, "robots.cont: unknown field (did you mean 'count'?)"),
    ({"robots.start.0": [0.0, 0.0, 0.0]},
     "robots.start: is not set, so it has no items yet: give the whole list, --set robots.start=[...]"),
    ({"duration": float("inf")}, "duration: must be finite, got inf"),
    ({"path.center": [0]}, "path.center: must have 2 numbers, got 1"),
    ({"path.center": [0, "a"]}, "path.center.1: must be a number, got text 'a'"),
    ({"path.center": [0, float("nan")]}, "path.center.1: must be finite, got nan"),
    ({"path.points": 5}, "path.points: must be a list, got an integer 5"),
], ids=["zero_duration", "negative_duration", "negative_weight", "no_robots", "type_not_text", "zero_box_side",
        "number_for_a_list", "item_by_text", "index_out_of_range", "no_fields", "section_parameter", "field", "unset_list", "infinite", "length",
        "not_a_number", "nan", "not_a_list"])
def test_an_override_refused_says_what_is_wrong(overrides, line):
    with pytest.raises(ScenarioError) as caught:
        load_scenario("paper_fig2", overrides)
    assert str(caught.value) == "paper_fig2: " + line   # the source, then the field and its message


def test_an_override_that_is_not_yaml_is_refused_quoting_it():
    with pytest.raises(ScenarioError) as caught:
        parse_overrides(["duration=[1, 2"])
    assert str(caught.value) == "duration: cannot parse value '[1, 2' (--set takes YAML values)"


def test_a_parameter_under_an_unknown_type_names_the_type_field():
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict({"tracker": {"type": "nosuch"}}, ["tracker.k=1"])
    assert caught.value.field_path == "tracker.type" and "unknown tracker type 'nosuch'" in caught.value.message


def test_setting_a_section_to_its_own_type_keeps_its_parameters():
    """A new type starts afresh from its defaults; the type the section already has keeps what is set."""
    scenario = scenario_from_dict({"tracker": {"type": "kanayama", "k_x": 5.0}}, ["tracker.type=kanayama"])
    assert dict(scenario.tracker.params)["k_x"] == 5.0
    scenario = scenario_from_dict({"tracker": {"type": "kanayama", "k_x": 5.0}}, ["tracker.type=paper"])
    assert "k_x" not in dict(scenario.tracker.params)


def test_an_unknown_scenario_name_is_quoted_with_the_closest_one(tmp_path):
    with pytest.raises(ScenarioError) as caught:
        load_scenario("carry_triangel")
    assert str(caught.value) == "carry_triangel: (scenario): no scenario or file named 'carry_triangel' (did you mean 'carry_triangle'?)"


def test_a_yaml_syntax_error_gives_its_place_and_problem(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nduration: [1\n")
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    assert str(caught.value) == f"{path}: (yaml): line 3, column 1: did not find expected ',' or ']'"


@pytest.mark.parametrize("text, message", [
    ("a: " + "[" * 40 + "]" * 40, "nested more than 32 levels deep"),
    ("".join(f"a{i}: &a{i} [{'*a%d' % (i - 1) if i else 0}]\n" for i in range(40)), "nested more than 32 levels deep"),
    ("a: &a [1,1,1,1,1,1,1,1,1,1]\n" + "".join(f"{chr(98 + i)}: &{chr(98 + i)} [" + ",".join(["*" + chr(97 + i)] * 10)
                                               + "]\n" for i in range(4)),
     "aliases expand to 123,461 nodes from 21 written (at most 10,000 more allowed); write the values out instead"),
    ("a: 2020-99-99", "cannot read a value: month must be in 1..12"),
    ("a: &a [1, *a]", "an alias refers to the node that contains it (a recursive structure)"),
], ids=["deep", "deep_by_aliases", "alias_bomb", "impossible_date", "recursive_alias"])
def test_a_yaml_document_refused_before_it_is_built_says_why(text, message):
    with pytest.raises(yaml.YAMLError) as caught:
        safe_load_yaml(text)
    assert (str(caught.value) if isinstance(caught.value, YAMLLimitError) else caught.value.problem) == message


def test_without_libyaml_deep_nesting_is_refused_saying_how_deep_a_scenario_may_be(monkeypatch):
    monkeypatch.delattr(yaml, "CSafeLoader", raising=False)   # the pure-Python composer would recurse
    # the depth is counted on the parser's flat event stream before anything is composed (0bf05b8), so the
    # pure-Python loader is refused by the same line as libyaml, at level 33, long before a RecursionError
    with pytest.raises(YAMLLimitError, match=r"^nested more than 32 levels deep$"):
        safe_load_yaml("[" * 2000 + "]" * 2000)
