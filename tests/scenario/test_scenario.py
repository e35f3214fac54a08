"""Scenario loading: defaults, overrides of nested fields and list items, show round trip, library."""

import pytest
import yaml

from testbed.scenario import Scenario, ScenarioError, Section, load_scenario, scenario_from_dict, scenario_library

LIBRARY = ["paper_fig1", "paper_fig2", "carry_triangle", "carry_square_obstacles", "push_line", "push_turn", "swarm"]


def test_the_library_holds_the_promised_scenarios_and_each_validates():
    assert set(LIBRARY) <= set(scenario_library())
    for name in LIBRARY:
        scenario = load_scenario(name)
        assert scenario.name == name and scenario.description


def test_the_shipped_carry_and_push_scenarios_set_the_waiting_rule_and_the_papers_run_its_law_unchanged():
    """The README's sentence: hold_error is opt-in (the default is the paper's law), set by every
    shipped carry_* and push_* scenario; paper_fig1 and paper_fig2 leave it unset."""
    from testbed.scenario import Scenario as Default

    assert Default(name="x").coordinator.hold_error is None
    transport = [n for n in scenario_library() if n.startswith(("carry_", "push_"))]
    assert len(transport) >= 6
    for name in transport:
        hold = load_scenario(name).coordinator.hold_error
        assert hold is not None and hold > 0, name
    for name in ("paper_fig1", "paper_fig2"):
        scenario = load_scenario(name)
        assert scenario.coordinator.type == "paper" and scenario.coordinator.hold_error is None, name


def test_defaults_fill_every_missing_field():
    scenario = scenario_from_dict({"name": "x"})
    assert scenario == Scenario(name="x")


@pytest.mark.parametrize("name", LIBRARY)
def test_show_yaml_loads_back_to_the_same_scenario(name):
    scenario = load_scenario(name)
    assert scenario_from_dict(yaml.safe_load(scenario.to_yaml())) == scenario


def test_overrides_of_nested_fields_and_list_items():
    scenario = load_scenario("carry_square_obstacles", [
        "tracker.gamma=4", "obstacles.1.radius=0.3", "path.points.1=[5.5, 0]", "path.points.2.1=3.5",
        "formation.offsets.0=[0.6, 0.5]", "payload.goal=[9, 3]",
    ])
    assert scenario.tracker.gamma == 4.0
    assert scenario.obstacles[1].radius == 0.3 and scenario.obstacles[0].radius == 0.25
    assert scenario.path.points[1] == (5.5, 0.0) and scenario.path.points[2] == (9.0, 3.5)
    assert scenario.formation.offsets[0] == (0.6, 0.5)
    assert scenario.payload.goal == (9.0, 3.0)


def test_overrides_create_missing_sections_from_defaults():
    scenario = load_scenario("paper_fig2", {"sensing.position_noise": 0.01, "recorder.snapshots": [1.0, 2.0]})
    assert scenario.sensing.position_noise == 0.01 and scenario.recorder.snapshots == (1.0, 2.0)


@pytest.mark.parametrize("override,field", [
    ({"tracker.gama": 1}, "tracker.gama"),
    ({"obstacles.5.radius": 1}, "obstacles.5"),
    ({"obstacles.0.radious": 1}, "obstacles.0.radious"),
    ({"path.points.x": 1}, "path.points.x"),
    ({"tracker.gamma": "fast"}, "tracker.gamma"),
])
def test_bad_overrides_name_the_field(override, field):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_fig2", override)
    assert info.value.field_path == field


def test_unknown_field_suggests_the_close_name():
    with pytest.raises(ScenarioError, match="did you mean 'obstacle_distance'"):
        scenario_from_dict({"tracker": {"obstacle_distanse": 0.5}})


def test_unknown_scenario_name_suggests_the_close_name():
    with pytest.raises(ScenarioError, match="did you mean 'push_line'"):
        load_scenario("push_lin")


def test_a_missing_section_parameter_is_named_with_the_kind_and_type():
    tracker = Scenario().tracker
    with pytest.raises(AttributeError, match=r"^tracker type 'paper' has no parameter 'bogus'$"):
        tracker.bogus
    safety = scenario_from_dict({"safety": {"type": "barrier", "boundary": [0, 0, 2, 2]}}).safety
    with pytest.raises(AttributeError, match=r"^safety type 'barrier' has no parameter 'epsilon'$"):
        safety.epsilon
    assert getattr(safety, "epsilon", 7) == 7 and not hasattr(tracker, "bogus")


def test_a_section_whose_fields_are_not_set_yet_still_answers_a_probe_with_attribute_error():
    """Made by ``__new__`` (as unpickling does before it sets the state) a Section has no
    ``kind``, ``type`` or ``params`` yet: a probe of a parameter must still be an AttributeError
    (hasattr / getattr with a default rely on it), with stand-ins for the kind and the type."""
    blank = Section.__new__(Section)
    with pytest.raises(AttributeError, match=r"^section type None has no parameter 'gamma'$"):
        blank.gamma
    assert not hasattr(blank, "gamma") and getattr(blank, "k", 3) == 3
