"""A suite file's fields, each refused naming its own field (the path a user must fix), the
defaults a field left out takes, and a smoke suite's cut trials: ``testbed.benchmark.suite``
read in-process (test_benchmark_refusals.py checks the command's one line for a few of these)."""

import math

import pytest

from testbed.benchmark import Controller, controllers, load_suite
from testbed.benchmark.suite import plan, resolve_suite, smoke, suite_library
from testbed.errors import ScenarioError
from tests.benchmark.conftest import TINY, write_suite

HEAD, CONDITIONS = TINY.split("conditions:")
TASKS = "tasks:\n  swap: {scenario: swap, set: {duration: 30}}\n"
ONE_TASK = HEAD.split("tasks:")[0] + TASKS   # name, description, draws, carry_over and the swap alone


def _refused(tmp_path, text) -> ScenarioError:
    with pytest.raises(ScenarioError) as refused:
        load_suite(write_suite(tmp_path, text))
    assert "\n" not in str(refused.value)
    return refused.value


@pytest.mark.parametrize("text, field", [
    ("[1, 2]\n", "(top level)"),
    (TINY + "extra: 1\n", "extra"),
    (TINY.replace("name: tiny", "name: two words"), "name"),
    (TINY.replace("name: tiny", "name: " + "n" * 61), "name"),
    (TINY.replace("draws: 2", "draws: true"), "draws"),
    (TINY.replace("draws: 2", "draws: 2.0"), "draws"),
    (TINY.replace("draws: 2", "draws: -3"), "draws"),
    (TINY.replace("carry_over: {coordinator: [c0], tracker: [obstacle_distance, obstacle_brake]}",
                  "carry_over: [c0]"), "carry_over"),
    (TINY.replace("coordinator: [c0]", "coordinatr: [c0]"), "carry_over"),
    (TINY.replace("coordinator: [c0]", "coordinator: c0"), "carry_over"),
    (TINY.replace("coordinator: [c0]", "coordinator: [1]"), "carry_over"),
    (ONE_TASK.split("tasks:")[0] + "tasks: {}\nconditions:" + CONDITIONS, "tasks"),
    (ONE_TASK.split("tasks:")[0] + "tasks: [swap]\nconditions:" + CONDITIONS, "tasks"),
    (ONE_TASK.replace("swap: {", "sw ap: {") + "conditions:" + CONDITIONS, "tasks.sw ap"),
    (ONE_TASK.replace("{scenario: swap, set: {duration: 30}}", "swap") + "conditions:" + CONDITIONS, "tasks.swap"),
    (ONE_TASK.replace("set: {", "sets: {") + "conditions:" + CONDITIONS, "tasks.swap.sets"),
    (ONE_TASK.replace("scenario: swap", "scenario: 3") + "conditions:" + CONDITIONS, "tasks.swap.scenario"),
    (ONE_TASK.replace("scenario: swap", "scenario: no_such_task") + "conditions:" + CONDITIONS,
     "tasks.swap.scenario"),
    (ONE_TASK.replace("set: {duration: 30}", "set: [duration]") + "conditions:" + CONDITIONS, "tasks.swap.set"),
    (ONE_TASK.replace("duration: 30", "durration: 30") + "conditions:" + CONDITIONS, "tasks.swap.set"),
    (ONE_TASK + "conditions: {}\n", "conditions"),
    (ONE_TASK + "conditions:\n  bad/name: {}\n", "conditions.bad/name"),
    (ONE_TASK + "conditions:\n  nominal: 3\n", "conditions.nominal"),
    (ONE_TASK + "conditions:\n  nominal: {fault: standard}\n", "conditions.nominal.fault"),
    (ONE_TASK + "conditions:\n  nominal: {draws: 0}\n", "conditions.nominal.draws"),
    (ONE_TASK + "conditions:\n  nominal: {faults: no_such_set}\n", "conditions.nominal.faults"),
    (ONE_TASK + "conditions:\n  nominal: {set: [1]}\n", "conditions.nominal.set"),
], ids=["not_a_mapping", "unknown_key", "name_space", "name_long", "draws_bool", "draws_float", "draws_negative",
        "carry_over_list", "carry_over_kind", "carry_over_not_list", "carry_over_not_names", "tasks_empty",
        "tasks_list", "task_name", "task_not_mapping", "task_unknown_key", "task_scenario_not_text",
        "task_scenario_unknown", "task_set_not_mapping", "task_set_unknown_key", "conditions_empty",
        "condition_name", "condition_not_mapping", "condition_unknown_key", "condition_draws",
        "condition_fault_set", "condition_set_not_mapping"])
def test_each_bad_field_is_refused_naming_that_field_and_the_file(tmp_path, text, field):
    error = _refused(tmp_path, text)
    assert error.field_path == field and error.source == str(tmp_path / "tiny.yaml"), str(error)
    # where the fix is not in the field's name alone, the line says what the field takes
    told = {"tasks.swap": "must be a mapping of scenario, set", "tasks": "must be a non-empty mapping",
            "tasks.swap.sets": "unknown field; fields here: scenario, set",
            "conditions.nominal.fault": "unknown field; fields here: draws, faults, set",
            "tasks.swap.set": None, "conditions.nominal.set": "must be a mapping, got [1]",
            "(top level)": "a suite is a mapping with name, draws, tasks and conditions",
            "extra": "unknown field; fields: carry_over, conditions, description, draws, name, tasks",
            "name": "must be a plain name of letters, digits", "tasks.sw ap": "must be a plain name",
            "draws": "must be an integer ≥ 1, got", "conditions.nominal.draws": "must be an integer ≥ 1, got 0",
            "carry_over": "a mapping of coordinator | tracker | safety to lists of parameter names",
            "conditions.nominal.faults": "unknown fault set 'no_such_set'; known: standard, none, robot_fails"}
    if "scenario: 3" in text:
        told[field] = "a library scenario name or a YAML file beside the suite"
    if "set: [duration]" in text:   # the task's own set, named as such inside the line
        told[field] = "tasks.swap.set: must be a mapping, got ['duration']"
    if told.get(field):
        assert error.message.startswith(told[field]), error.message


def test_fields_left_out_take_their_defaults(tmp_path):
    text = "name: bare\ndraws: 3\n" + TASKS + "conditions:\n  nominal:\n  faulty: {faults: standard, draws: 1}\n"
    suite = load_suite(write_suite(tmp_path, text))
    assert suite.description == "" and suite.carry_over == {} and suite.max_duration is None
    nominal, faulty = suite.conditions["nominal"], suite.conditions["faulty"]
    assert (nominal.faults, nominal.overrides, nominal.draws) == ("none", {}, None)
    assert (faulty.faults, faulty.draws) == ("standard", 1)
    assert suite.draws_of("nominal") == 3 and suite.draws_of("faulty") == 1 and suite.draws_of("faulty", 7) == 7
    assert suite.source == str(tmp_path / "tiny.yaml") and suite.name == "bare"
    assert suite.tasks["swap"].scenario.duration == 30


def test_a_task_file_beside_the_suite_is_used_before_a_library_scenario_of_that_name(tmp_path):
    (tmp_path / "swap").write_text("name: beside\nbackend: kinematic\npath: {type: line, points: [[0, 0], [1, 0]]}\n")
    suite = load_suite(write_suite(tmp_path, ONE_TASK + "conditions:\n  nominal: {}\n"))
    assert suite.tasks["swap"].scenario.name == "beside"
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "swap").write_text("name: beside\nbackend: kinematic\npath: {type: line, points: [[0, 0], [1, 0]]}\n"
                              "duration: -1\n")
    error = _refused(bad, ONE_TASK.replace("set: {duration: 30}", "set: {}") + "conditions:\n  nominal: {}\n")
    assert error.field_path == "tasks.swap.set"   # the file loads; its value is refused as the task's


def test_a_shipped_suite_is_found_by_name_and_named_by_it_a_file_by_its_path(tmp_path):
    library = suite_library()
    assert set(library) == {"v1", "v1-lite"} and all(p.is_file() and p.suffix == ".yaml" for p in library.values())
    assert resolve_suite(None) == resolve_suite("v1") == library["v1"]
    path = write_suite(tmp_path)
    assert resolve_suite(path) == resolve_suite(str(path)) == path
    assert load_suite("v1-lite").source == "v1-lite" and load_suite(path).source == str(path)
    with pytest.raises(ScenarioError) as refused:
        resolve_suite(tmp_path / "nothing.yaml")
    assert refused.value.field_path == "--suite"
    assert refused.value.message == f"no suite or file named {str(tmp_path / 'nothing.yaml')!r}; shipped: v1, v1-lite"


def test_the_hash_ignores_the_order_of_a_mappings_keys_but_not_the_order_of_its_cells(tmp_path):
    base = load_suite(write_suite(tmp_path / "a")).hash
    reordered = TINY.replace("draws: 2\ncarry_over: {coordinator: [c0], tracker: [obstacle_distance, obstacle_brake]}",
                             "carry_over: {tracker: [obstacle_distance, obstacle_brake], coordinator: [c0]}\ndraws: 2")
    assert reordered != TINY and load_suite(write_suite(tmp_path / "b", reordered)).hash == base
    assert all(c in "0123456789abcdef" for c in base) and len(base) == 16


@pytest.mark.parametrize("bad", [0, -1.0, math.inf, math.nan, True, "5"], ids=["zero", "negative", "inf", "nan",
                                                                              "bool", "text"])
def test_a_smoke_cut_must_be_a_finite_positive_number_of_seconds(tmp_path, bad):
    suite = load_suite(write_suite(tmp_path))
    with pytest.raises(ScenarioError) as refused:
        smoke(suite, bad)
    assert refused.value.field_path == "--max-duration"
    assert refused.value.message == f"must be a finite number of seconds > 0, got {bad!r}"


def test_a_smoke_suite_is_another_benchmark_whose_trials_stop_at_the_cut(tmp_path):
    suite = load_suite(write_suite(tmp_path))
    cut = smoke(suite, 12)
    assert cut.hash != suite.hash and len(cut.hash) == 16 and cut.max_duration == 12.0
    assert smoke(suite, 12.0).hash == cut.hash and smoke(suite, 13).hash != cut.hash   # seconds, not their spelling
    assert smoke(suite, 0.5).max_duration == 0.5   # any cut above zero: v1-lite's smoke test cuts at 0.5 s
    assert (cut.tasks, cut.conditions, cut.draws) == (suite.tasks, suite.conditions, suite.draws)
    one = [Controller("paper", "paper")]
    full = {t.run.id: t.run.scenario for t in plan(suite, one)}
    shortened = {t.run.id: t.run.scenario for t in plan(cut, one)}
    assert full.keys() == shortened.keys()
    dropped = 0
    for run_id, scenario in full.items():
        assert shortened[run_id].duration == min(scenario.duration, 12.0)
        # faults starting at or after the cut are left out (they would never happen), the others kept as drawn
        assert shortened[run_id].faults == tuple(f for f in scenario.faults if f.at < 12.0)
        dropped += len(scenario.faults) - len(shortened[run_id].faults)
    assert dropped > 0   # the standard set draws faults past 12 s on these 30-40 s tasks
    # a cut longer than a task leaves its trials as they are
    assert {t.run.id: t.run.scenario for t in plan(smoke(suite, 1000), one)} == full


def test_a_trial_is_named_by_its_cell_and_draw(tmp_path):
    suite = load_suite(write_suite(tmp_path))
    trials = plan(suite, [Controller("paper", "paper"), Controller("paper", "kanayama")], draws=2)
    assert len(trials) == 2 * 2 * 4 * 2 and len({t.run.id for t in trials}) == len(trials)   # the draw names it too
    assert all(t.run.seed == t.draw == t.run.scenario.seed for t in trials) and {t.draw for t in trials} == {0, 1}
    first = trials[0]
    assert first.cell == ("triangle", "nominal", "paper", "paper") and first.draw == 0
    assert first.run.point == {"task": "triangle", "condition": "nominal", "coordinator": "paper", "tracker": "paper"}
    for key in ("task=triangle", "condition=nominal", "coordinator=paper", "tracker=paper"):
        assert key in first.run.id
    assert [t.controller.tracker for t in trials[:16]] == ["paper"] * 16   # controller first, then task and condition
    assert [(t.task, t.condition) for t in trials[:10:2]] == [("triangle", c) for c in
                                                              ("nominal", "standard", "robot_fails", "degraded_links")] \
        + [("swap", "nominal")]


def test_a_condition_that_cannot_run_on_a_task_is_refused_naming_it_the_task_and_the_controller(tmp_path):
    suite = load_suite(write_suite(tmp_path, ONE_TASK + "conditions:\n  late: {set: {communication.delya: 1}}\n"))
    with pytest.raises(ScenarioError) as refused:
        plan(suite, [Controller("paper", "kanayama")])
    error = refused.value
    assert error.field_path == "conditions.late" and error.source == suite.source
    assert "on task swap, paper / kanayama:" in error.message and "\n" not in str(error)


def test_each_controller_asked_for_twice_is_scored_once():
    assert controllers(["paper", "paper"], ["kanayama", "paper", "kanayama"]) == [Controller("paper", "kanayama"),
                                                                                  Controller("paper", "paper")]
    assert Controller("paper", "kanayama").label == "paper / kanayama"


def test_a_carried_parameter_goes_only_to_a_law_that_takes_it_and_an_unknown_law_is_refused_naming_its_flag():
    from testbed.benchmark.suite import controller_overrides
    from testbed.scenario import load_scenario

    task = load_scenario("swap")   # paper tracker: gamma, k, epsilon, obstacle_distance, obstacle_brake
    carry = {"tracker": ["gamma", "obstacle_distance", "not_a_field"]}
    assert controller_overrides(task, Controller("paper", "kanayama"), carry) == {
        "tracker.type": "kanayama", "tracker.obstacle_distance": task.tracker.obstacle_distance}   # kanayama has no gamma
    for controller, flag in ((Controller("paper", "kanayma"), "--tracker"), (Controller("papr", "paper"), "--coordinator")):
        with pytest.raises(ScenarioError) as refused:
            controller_overrides(task, controller, carry)
        assert refused.value.field_path == flag


def test_a_fault_at_the_cut_is_left_out_as_one_after_it(tmp_path):
    fault = "{faults: [{type: stall, robot: 0, at: 5.0, duration: 1.0}]}"
    suite = load_suite(write_suite(tmp_path, ONE_TASK + f"conditions:\n  stall: {{set: {fault}}}\n"))
    (full,) = plan(suite, [Controller("paper", "paper")], draws=1)
    assert [f.at for f in full.run.scenario.faults] == [5.0]
    (cut,) = plan(smoke(suite, 5.0), [Controller("paper", "paper")], draws=1)
    assert cut.run.scenario.duration == 5.0 and cut.run.scenario.faults == ()


def test_a_date_in_a_suite_is_hashed_as_its_text(tmp_path):
    # YAML reads 2026-12-22 as a date, which JSON has no type for: the hash takes its text
    old = "description: two kinematic tasks under v1's four conditions"
    dated = load_suite(write_suite(tmp_path / "a", TINY.replace(old, "description: 2026-12-22")))
    later = load_suite(write_suite(tmp_path / "b", TINY.replace(old, "description: 2026-12-23")))
    assert dated.description == "2026-12-22" and later.hash != dated.hash


def test_a_suite_file_that_is_no_yaml_is_refused_naming_the_file(tmp_path):
    error = _refused(tmp_path, "name: [tiny\n")
    assert error.field_path == "(yaml)" and str(error).startswith(f"{tmp_path / 'tiny.yaml'}: (yaml): ")
