"""What a refused scenario says (testbed/scenario.py): the user sees one line, ``field: message``,
and the message must say what is wrong and show the value given — not only name the field, which
tests/test_scenario_validation.py checks for every branch."""

import pytest

from testbed.errors import ScenarioError
from testbed.scenario import YAMLLimitError, load_scenario, parse_overrides, safe_load_yaml


@pytest.mark.parametrize("overrides, line", [
    ({"duration": 0}, "duration: must be > 0, got 0"),
    ({"duration": -2.5}, "duration: must be > 0, got -2.5"),
    ({"formation": {"pair_weight": -1}}, "formation.pair_weight: must be ≥ 0, got -1"),
    ({"robots": {"count": 0}}, "robots.count: must be an integer ≥ 1, got 0"),
    ({"tracker": {"type": 3}}, "tracker.type: must be text (a built-in name or 'package.module:factory'), got an integer 3"),
    ({"obstacles": [{"box": {"center": [0.0, 0.0], "size": [0.0, 1.0]}}]},
     "obstacles.0.box.size: side lengths must be > 0, got [0.0, 1.0]"),
], ids=["zero_duration", "negative_duration", "negative_weight", "no_robots", "type_not_text", "zero_box_side"])
def test_a_refused_value_is_shown_with_what_is_wrong(overrides, line):
    with pytest.raises(ScenarioError) as caught:
        load_scenario("paper_fig2", overrides)
    assert str(caught.value) == "paper_fig2: " + line   # the source, then the field and its message


def test_a_number_where_a_list_belongs_is_refused_showing_it():
    with pytest.raises(ScenarioError) as caught:
        load_scenario("paper_fig2", {"obstacles": [{"at": 3.0, "radius": 0.2}]})
    assert caught.value.field_path == "obstacles.0.at"
    assert caught.value.message.startswith("must be a list, got ") and caught.value.message.endswith(" 3.0")


def test_an_override_that_is_not_yaml_is_refused_quoting_it():
    with pytest.raises(ScenarioError) as caught:
        parse_overrides(["duration=[1, 2"])
    assert str(caught.value) == "duration: cannot parse value '[1, 2' (--set takes YAML values)"


def test_a_recursive_alias_is_refused_saying_so():
    with pytest.raises(YAMLLimitError, match="an alias refers to the node that contains it"):
        safe_load_yaml("a: &a [1, *a]")
