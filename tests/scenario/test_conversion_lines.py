"""Every refusal of the typed conversion (``testbed.scenario.fields``: ``_build``, ``_build_section``,
``_convert``, ``_numbers``, ``_check_number``) as its whole line: the field path, what was expected
and what was given, by its kind (``_kind``: an integer, a number, text, true/false, nothing, a list,
a mapping), with the closest name when one is close and the list of names when none is; and the
values that convert (an integral float for an integer, a YAML-1.1 ``1e1`` text for a number)."""

import pytest

from testbed.errors import ScenarioError
from testbed.scenario import scenario_from_dict

FIELDS = ("name, description, seed, backend, duration, rates, robots, formation, coordinator, path, tracker, "
          "obstacles, payload, sensing, communication, faults, recorder, completion, paper_figure, safety")

CASES = {
    "top_not_mapping": ([1, 2], "(top level)", "must be a mapping of fields, got list"),
    "section_not_mapping": ({"robots": 3}, "robots", "must be a mapping, got an integer"),
    "item_not_mapping": ({"faults": [3.5]}, "faults.0", "must be a mapping, got a number"),
    "plugin_not_mapping": ({"tracker": [1]}, "tracker", "must be a mapping with a type and its parameters, got a list"),
    "unknown_close": ({"durashun": 1}, "durashun", "unknown field (did you mean 'duration'?)"),
    "unknown_far": ({"zzzzzz": 1}, "zzzzzz", "unknown field; fields here: " + FIELDS),
    "required_item": ({"faults": [{"robot": 0}]}, "faults.0.type", "required field is missing"),
    "items_not_list": ({"faults": {"type": "stall"}}, "faults", "must be a list, got a mapping"),
    "bool": ({"recorder": {"video": 1}}, "recorder.video", "must be true or false, got an integer 1"),
    "int_fraction": ({"robots": {"count": 2.5}}, "robots.count", "must be an integer, got a number 2.5"),
    "int_bool": ({"robots": {"count": True}}, "robots.count", "must be an integer, got true/false True"),
    "int_text": ({"robots": {"count": "3"}}, "robots.count", "must be an integer, got text '3'"),
    "float_text": ({"duration": "long"}, "duration", "must be a number, got text 'long'"),
    "float_bool": ({"duration": False}, "duration", "must be a number, got true/false False"),
    "float_null": ({"duration": None}, "duration", "must be a number, got nothing (null) None"),
    "float_huge": ({"duration": 10 ** 400}, "duration", "must be finite, got an integer of 401 digits"),
    "text": ({"name": 5}, "name", "must be text, got an integer 5"),
    "choice_close": ({"backend": "kinematc"}, "backend",
                     "must be one of pybullet | kinematic | ideal, got 'kinematc' (did you mean 'kinematic'?)"),
    "choice_far": ({"backend": "zzzz"}, "backend", "must be one of pybullet | kinematic | ideal, got 'zzzz'"),
    "plugin_parameter": ({"tracker": {"type": "paper", "gamma": "x"}}, "tracker.gamma", "must be a number, got text 'x'"),
    "row_length": ({"robots": {"count": 1, "start": [[0, 0]]}}, "robots.start.0", "must have 3 numbers, got 2"),
    "row_not_list": ({"robots": {"count": 1, "start": [5]}}, "robots.start.0", "must be a list, got an integer 5"),
    "nonnegative": ({"seed": -1}, "seed", "must be ≥ 0, got -1"),
    "positive_zero": ({"duration": -0.0}, "duration", "must be > 0, got -0"),
    "huge_count": ({"robots": {"count": -10 ** 400}}, "robots.count", "must be an integer ≥ 1, got an integer of 401 digits"),
    "huge_weight": ({"formation": {"pair_weight": -10 ** 400}}, "formation.pair_weight",
                    "must be finite, got an integer of 401 digits"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_conversion_refusal_is_its_whole_line(name):
    fields, field, message = CASES[name]
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(fields)
    assert (caught.value.field_path, caught.value.message) == (field, message)


def test_values_that_convert_and_the_boundaries_the_checks_leave_open():
    s = scenario_from_dict({"robots": {"count": 3.0}, "duration": "1e1", "seed": 0, "formation": {"pair_weight": 0}})
    assert (s.robots.count, type(s.robots.count)) == (3, int)
    assert (s.duration, type(s.duration)) == (10.0, float)
    assert s.seed == 0 and s.formation.pair_weight == 0.0
    assert scenario_from_dict({"robots": {"count": 1}}).robots.count == 1
    assert scenario_from_dict({"payload": {"goal": None}}).payload.goal is None
    assert scenario_from_dict({"formation": {"offsets": []}}).formation.offsets == ()     # an empty 2-D list
