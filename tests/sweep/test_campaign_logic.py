"""Campaign logic in-process, with the trials' runs replaced by a scripted executor: success
counting, the summary and its tables, who broke a failed trial (the rerun without each fault, and
the suspect of the failures not rerun), the trials' draws, the ``campaign`` command's files. What
mutation testing judges ``testbed/campaign.py`` by (``tests/sweep/test_campaign.py`` runs real
trials, in subprocesses too, and is left out of it)."""

import argparse
import json
import math
import sys

import pytest

from testbed import campaign
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario
from testbed.sweep import pools


def _metrics(ok, *, sim_time=10.0, error=None, dropped=False, completed=None, end_reason=None):
    completed = ok if completed is None else completed
    return {"success": None, "completed": completed, "end_reason": end_reason or ("completed" if completed else "duration"),
            "sim_time": sim_time, "leader_progress": 0.5, "estimation_error_mean": 0.001,
            "payload": {"mode": "carry", "dropped": dropped, "in_goal": ok,
                        "final_position_error": 0.01 if error is None else error}}


class Executor:
    """Stands in for ``testbed.sweep.pools.execute``: a run fails while it has a stall fault, or
    both a push and link loss; it records the scenarios it was handed."""

    def __init__(self):
        self.scenarios = []

    def __call__(self, task):
        s = task["scenario"]
        assert task["plots"] is False and s.recorder.video is False
        self.scenarios.append(s)
        kinds = [f.type for f in s.faults]
        ok = "stall" not in kinds and not ("push" in kinds and s.communication.loss > 0)
        return {"status": "ok", "metrics": _metrics(ok, sim_time=20.0 + s.seed, error=0.01 * (s.seed + 1)),
                "error": None}


def _fault_set(scenario, rng):
    """Trial s (the draws are in seed order): stall robot 1 at 4 s if s is odd; a push and 5 % loss
    if s is 2; wheel noise always."""
    s = campaign_seed[0]
    campaign_seed[0] += 1
    faults = [{"type": "wheel_noise", "robot": 0, "std": 0.0, "bias": 0.0, "at": 1.0}]
    out = {"faults": faults}
    if s % 2:
        faults.append({"type": "stall", "robot": 1, "at": 4.0, "duration": 2.0})
    if s == 2:
        faults.append({"type": "push", "at": 3.0, "duration": 0.5, "force": [5.0, 0.0, 0.0]})
        out["communication.loss"] = 0.05
    return out


campaign_seed = [0]


@pytest.fixture
def scripted(monkeypatch):
    campaign_seed[0] = 0
    executor = Executor()
    monkeypatch.setattr(pools, "execute", executor)
    monkeypatch.setitem(campaign.FAULT_SETS, "scripted", _fault_set)
    return executor


def test_wilson_interval_edges():
    assert campaign.wilson_interval(0, 0) == (0.0, 1.0) and campaign.wilson_interval(3, -1) == (0.0, 1.0)
    low, high = campaign.wilson_interval(7, 20)
    z = campaign.Z_95
    p, n = 7 / 20, 20
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert (low, high) == (centre - half, centre + half)
    flip = campaign.wilson_interval(13, 20)
    assert flip[0] == pytest.approx(1 - high, abs=1e-15) and flip[1] == pytest.approx(1 - low, abs=1e-15)
    wide = campaign.wilson_interval(7, 20, z=3.0)
    assert wide[0] < low and wide[1] > high
    assert campaign.wilson_interval(1, 1)[1] == 1.0 and campaign.wilson_interval(0, 1)[0] == 0.0


def test_trial_success_reads_success_first_then_completion_and_the_payload():
    success = campaign.trial_success
    assert success({"success": True, "completed": False}) is True
    assert success({"success": False, "completed": True}) is False
    assert success({"success": 1}) is True and success({"success": 0, "completed": True}) is False
    assert success({"success": None, "completed": True}) is True                          # no payload
    assert success({"completed": True, "payload": None}) is True
    assert success({"completed": False}) is False and success({}) is False
    assert success({"completed": True, "payload": {"mode": "none", "dropped": True}}) is True
    assert success({"completed": True, "payload": {"mode": "carry", "final_position_error": None}}) is True
    assert success({"completed": True, "payload": {"final_position_error": 0.1, "in_goal": True}}) is True
    carry = {"mode": "carry", "final_position_error": 0.1, "in_goal": True, "dropped": False}
    assert success({"completed": True, "payload": carry}) is True
    assert success({"completed": True, "payload": {**carry, "dropped": True}}) is False
    assert success({"completed": True, "payload": {**carry, "in_goal": False}}) is False
    assert success({"completed": True, "payload": {**carry, "in_goal": None}}) is False
    assert success({"completed": False, "payload": carry}) is False
    trial = campaign.Trial(0, {}, None)
    assert trial.success is False and trial.broken_by == [] and trial.error is None
    trial.metrics = {"completed": True}
    assert trial.success is True


def test_resolve_fault_set():
    none = campaign.resolve_fault_set("none")
    scenario = load_scenario("carry_triangle")
    assert none(scenario, None) == {}
    assert campaign.resolve_fault_set("robot_fails") is campaign.robot_fails
    assert campaign.resolve_fault_set("robot_fails", {}) is campaign.robot_fails
    with pytest.raises(ScenarioError) as plain:
        campaign.resolve_fault_set("robot_fails", {"fault_set.fail.at": 3.0})
    assert plain.value.field_path == "fault_set.fail.at"
    with pytest.raises(ScenarioError) as unknown:
        campaign.resolve_fault_set("standart")
    assert unknown.value.field_path == "--faults"
    import numpy as np
    standard = campaign.resolve_fault_set("standard")
    assert standard(scenario, np.random.default_rng([campaign.DRAW_SEED, 0])) == campaign.standard_faults(
        scenario, np.random.default_rng([campaign.DRAW_SEED, 0]))
    pushed = campaign.resolve_fault_set("standard", {"fault_set.push.force": 3.0})
    (push,) = [f for f in pushed(scenario, np.random.default_rng(0))["faults"] if f["type"] == "push"]
    assert math.hypot(*push["force"][:2]) == pytest.approx(3.0)
    with pytest.raises(ScenarioError) as bad:
        campaign.resolve_fault_set("standard", {"fault_set.fail.at": 3.0})        # the set has no fail entry
    assert bad.value.source == "standard"


def test_a_fault_set_file_is_read_by_its_suffix_or_as_a_file(tmp_path):
    import numpy as np
    text = "faults: [{type: stall, robot: 1, at: 3.0, duration: 1.0}]\n"
    for name in ("set.yaml", "set.yml", "set.txt"):
        (tmp_path / name).write_text(text)
        draw = campaign.resolve_fault_set(str(tmp_path / name))
        assert draw(load_scenario("carry_triangle"), np.random.default_rng(0))["faults"][0]["type"] == "stall"
    with pytest.raises(ScenarioError):
        campaign.resolve_fault_set(str(tmp_path / "missing.txt"))


def test_robot_fails_draws_a_robot_and_a_time_in_the_middle_third_of_the_traverse():
    import numpy as np
    scenario = load_scenario("carry_triangle")
    traverse = campaign.task_path(scenario).length / scenario.coordinator.c0
    robots, times = set(), []
    for s in range(40):
        (fault,) = campaign.robot_fails(scenario, np.random.default_rng(s))["faults"]
        assert fault["type"] == "fail" and isinstance(fault["robot"], int) and isinstance(fault["at"], float)
        robots.add(fault["robot"])
        times.append(fault["at"])
    assert robots == set(range(scenario.robots.count))
    assert traverse / 3 <= min(times) and max(times) <= 2 * traverse / 3
    assert max(times) - min(times) > traverse / 6                  # drawn over the third, not at one point
    with pytest.raises(ScenarioError) as none:
        campaign.robot_fails(_without_c0(), np.random.default_rng(0))
    assert none.value.field_path == "coordinator.c0"


def _without_c0():
    """A scenario whose coordinator has no leader speed c0 (a lab's own coordinator)."""
    class NoC0:
        type = "lab"

        def get(self, key, default=None):
            return None

    class Wrapped:
        coordinator = NoC0()

    return Wrapped()


@pytest.mark.slow
def test_a_planned_path_is_the_path_its_own_seed_plans():
    scenario = load_scenario("carry_doorway")
    from testbed.build import prepare
    assert campaign.task_path(scenario).length == prepare(scenario).path.length


def test_plan_trials_seeds_the_trials_and_splits_the_fault_sets_parameters():
    scenario = load_scenario("carry_triangle")
    trials = campaign.plan_trials(scenario, 3, "standard", {"fault_set.push.force": 4.0, "duration": 30.0})
    assert [t.seed for t in trials] == [0, 1, 2] and [t.scenario.seed for t in trials] == [0, 1, 2]
    for t in trials:
        assert t.overrides["duration"] == 30.0 and "fault_set.push.force" not in t.overrides
        assert t.scenario.duration == 30.0 and t.scenario.recorder.video is False
        (push,) = [f for f in t.overrides["faults"] if f["type"] == "push"]
        assert math.hypot(*push["force"][:2]) == pytest.approx(4.0)
    assert campaign.plan_trials(scenario, 0, "none", {}) == []


def test_the_suspect_is_the_last_timed_fault_before_the_end():
    trial = campaign.Trial(0, {"faults": [{"type": "stall", "robot": 1, "at": 4.0, "duration": 1.0},
                                          {"type": "push", "at": 6.25, "duration": 0.5, "force": [1.0, 0.0, 0.0]},
                                          {"type": "wheel_noise", "robot": 0, "std": 0.1},
                                          {"type": "fail", "robot": 2, "at": 30.0}]}, None)
    trial.metrics = {"sim_time": 20.0}
    assert campaign._suspect(trial) == "push payload at 6.2 s"
    trial.metrics = {"sim_time": 6.25}
    assert campaign._suspect(trial) == "push payload at 6.2 s"          # at the end itself: it counts
    trial.metrics = {"sim_time": 5.0}
    assert campaign._suspect(trial) == "stall r1 at 4.0 s"
    trial.metrics = None                                                  # an error: every timed fault
    assert campaign._suspect(trial) == "fail r2 at 30.0 s"
    trial.metrics = {"sim_time": 1.0}
    assert campaign._suspect(trial) == "none timed"
    assert campaign._suspect(campaign.Trial(0, {}, None)) == "none timed"


def test_fault_parts_leave_out_one_fault_or_one_link_effect_each():
    faults = [{"type": "stall", "robot": 1, "at": 4.0}, {"type": "push", "at": 6.0, "force": [1.0, 0.0, 0.0]}]
    parts = campaign._fault_parts({"faults": faults, "sensing.position_noise": 0.005, "communication.delay": 0.05,
                                   "communication.loss": 0.05})
    assert parts == [("stall r1", {"faults": [faults[1]]}), ("push payload", {"faults": [faults[0]]}),
                     ("sensing noise", {"sensing.position_noise": 0.0, "sensing.heading_noise": 0.0}),
                     ("link delay", {"communication.delay": 0.0}), ("link loss", {"communication.loss": 0.0})]
    assert campaign._fault_parts({"sensing.heading_noise": 0.01})[0][0] == "sensing noise"
    assert campaign._fault_parts({"sensing.position_noise": 0.0, "sensing.heading_noise": 0.0,
                                  "communication.delay": 0.0, "communication.loss": 0.0}) == []
    assert campaign._fault_parts({}) == []


def test_a_campaign_reruns_the_first_failures_without_each_fault_and_names_a_suspect_for_the_rest(scripted):
    scenario = load_scenario("carry_triangle")
    summary = campaign.run_campaign(scenario, draws=6, fault_set="scripted", blame=2)
    assert [t["success"] for t in summary["trials"]] == [True, False, False, False, True, False]
    assert len(scripted.scenarios) == 6 + 2 + 3     # trials; trial 1's two parts; trial 2's three parts
    failures = {f["seed"]: f["broken_by"] for f in summary["failures"]}
    assert failures == {1: ["stall r1"], 2: ["push payload", "link loss"], 3: ["suspect: stall r1 at 4.0 s"],
                        5: ["suspect: stall r1 at 4.0 s"]}
    assert [s.seed for s in scripted.scenarios[6:]] == [1, 1, 2, 2, 2]
    assert summary["successes"] == 2 and summary["draws"] == 6 and summary["success_rate"] == 2 / 6
    assert summary["time_to_goal_mean"] == 22.0 and summary["time_to_goal_max"] == 24.0        # seeds 0 and 4
    assert summary["payload_error_mean"] == pytest.approx(0.035) and summary["payload_error_max"] == 0.06
    assert summary["fault_set"] == "scripted" and summary["extra"] == {} and summary["backend"] == "pybullet"


def test_blame_zero_names_suspects_only_and_a_failure_no_removal_cures_is_combined(scripted, monkeypatch):
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=0)
    assert len(scripted.scenarios) == 2
    assert summary["failures"] == [{"seed": 1, "why": "not completed (duration, leader at 50%)",
                                    "broken_by": ["suspect: stall r1 at 4.0 s"]}]
    monkeypatch.setattr(pools, "execute", lambda task: {"status": "ok", "metrics": _metrics(False), "error": None})
    campaign_seed[0] = 0
    failed = campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=5)
    assert [f["broken_by"] for f in failed["failures"]] == [["combined"], ["combined"]]
    assert failed["time_to_goal_mean"] is None and failed["time_to_goal_max"] is None


def test_a_trial_that_errors_is_a_failure_with_its_error(monkeypatch):
    monkeypatch.setattr(pools, "execute", lambda task: {"status": "failed", "metrics": None, "error": "Boom: x"})
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=1, fault_set="none", blame=0)
    (trial,) = summary["trials"]
    assert trial == {"seed": 0, "success": False, "overrides": {}, "end_reason": None, "sim_time": None,
                     "payload_error": None, "estimation_error_mean": None, "error": "Boom: x"}
    assert summary["failures"] == [{"seed": 0, "why": "error: Boom: x", "broken_by": ["suspect: none timed"]}]
    assert summary["payload_error_mean"] is None and summary["payload_error_max"] is None


def test_progress_prints_one_line_per_trial(scripted, capsys):
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=0, extra={"duration": 30.0},
                          progress=sys.stdout)
    assert capsys.readouterr().out.splitlines() == [
        "carry_triangle + duration=30.0: trial 0 ok (success)",
        "carry_triangle + duration=30.0: trial 1 FAILED (not completed (duration, leader at 50%))"]


def test_why_a_trial_failed():
    why = campaign._why
    trial = campaign.Trial(0, {}, None, error="E")
    assert why(trial) == "error: E"
    trial.metrics = _metrics(False, dropped=True)
    assert why(trial) == "payload dropped"
    trial.metrics = {"completed": False, "end_reason": "duration"}
    assert why(trial) == "not completed (duration, leader at 0%)"
    trial.metrics = _metrics(False, completed=True, error=0.4567)
    assert why(trial) == "payload 0.457 m from goal"


def test_the_tables():
    summary = {"scenario": "s", "fault_set": "f", "extra": {"a": 1}, "draws": 4, "successes": 3, "success_rate": 0.75,
               "wilson_95": [0.3, 0.95], "time_to_goal_mean": 12.345, "time_to_goal_max": None,
               "payload_error_mean": 0.01, "payload_error_max": 0.02, "failures": []}
    text = campaign.table(summary)
    assert text.splitlines()[2] == "| s | f + a=1 | 4 | 3/4 (75 %) | 30.0–95.0 % | 12.35 s / n/a | 0.01 m / 0.02 m |"
    assert len(text.splitlines()) == 3
    failed = {**summary, "failures": [{"seed": 2, "why": "w", "broken_by": ["x", "y"]}]}
    assert campaign.table(failed).splitlines()[3:] == ["", "| failed seed | what happened | broken by |", "|---|---|---|",
                                                       "| 2 | w | x, y |"]
    rows = campaign.summary_table([summary, failed]).splitlines()
    assert len(rows) == 4
    assert rows[2] == "| s | f + a=1 | 4 | 3/4 (75 %) | 30.0–95.0 % | 12.35 s / n/a | 0.01 m / 0.02 m | 0 |"
    assert rows[3].endswith("| 1 |")
    assert campaign._extra({}) == "" and campaign._extra({"a": 1, "b": "x"}) == " + a=1, b=x"


def test_parse_sweep():
    assert campaign.parse_sweep(" communication.delay =0, 0.05,,0.1") == ("communication.delay", [0, 0.05, 0.1])
    assert campaign.parse_sweep("a=x=1") == ("a", ["x=1"])
    for text in ("a", "a=", "a= , ", "a=[1"):
        with pytest.raises(ScenarioError) as bad:
            campaign.parse_sweep(text)
        assert bad.value.field_path == "--sweep"


def test_friction_limit():
    carry = load_scenario("carry_triangle")
    assert campaign.friction_limit_n(carry) == carry.payload.friction * carry.payload.mass * 9.81
    assert campaign.friction_limit_n(load_scenario("push_line")) is None


def test_execute_all_in_order_with_progress(scripted):
    scenarios = [load_scenario("carry_triangle", {"backend": "kinematic", "recorder.video": False}, seed=s)
                 for s in (3, 1)]
    seen = []
    replies = campaign._execute_all(scenarios, workers=1, ray=None, done=lambda i, r: seen.append((i, r)))
    assert [r["metrics"]["sim_time"] for r in replies] == [23.0, 21.0] and [i for i, _ in seen] == [0, 1]
    assert [r for _, r in seen] == replies
    assert campaign._execute_all([], workers=4, ray=None) == []
    assert campaign._execute_all(scenarios[:1], workers=0, ray=None)[0]["metrics"]["sim_time"] == 23.0


def _args(tmp_path, **changes):
    args = dict(scenario=["carry_triangle"], overrides=["backend=kinematic"], backend=None, faults="scripted",
                sweep=None, draws=2, out=str(tmp_path / "out"), quiet=True, workers=1, ray=None, blame=1)
    return argparse.Namespace(**{**args, **changes})


def test_the_campaign_command_prints_the_tables_and_writes_its_files(scripted, tmp_path, capsys):
    assert campaign.main_campaign(_args(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "| carry_triangle | scripted | 2 | 1/2 (50 %)" in out and "all campaigns" not in out
    assert out.strip().endswith(f"results: {tmp_path / 'out'}")
    (summary,) = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert summary["successes"] == 1 and summary["failures"][0]["broken_by"] == ["stall r1"]
    md = (tmp_path / "out" / "campaign.md").read_text()
    assert md.startswith("| scenario | fault set |") and md.count("| carry_triangle |") == 2


def test_the_campaign_command_sweeps_and_marks_the_friction_limit(scripted, tmp_path, capsys, monkeypatch):
    plotted = {}
    monkeypatch.setattr(campaign, "plot_sweep", lambda summaries, key, path, marks: plotted.update(
        key=key, path=path, marks=marks, n=len(summaries)) or path)
    campaign_args = _args(tmp_path, faults="standard", sweep="fault_set.push.force=2,4", draws=1, blame=0)
    monkeypatch.setattr(pools, "execute", lambda task: {"status": "ok", "metrics": _metrics(True), "error": None})
    assert campaign.main_campaign(campaign_args) == 0
    out = capsys.readouterr().out
    assert "all campaigns:" in out and f"plot: {tmp_path / 'out' / 'success_vs_fault_set_push_force.png'}" in out
    limit = campaign.friction_limit_n(load_scenario("carry_triangle"))
    assert plotted["marks"] == {f"carry_triangle: μ m g = {limit:.1f} N": limit} and plotted["n"] == 2
    summaries = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert [s["extra"] for s in summaries] == [{"fault_set.push.force": 2}, {"fault_set.push.force": 4}]


def test_the_campaign_command_refuses_before_any_trial(scripted, tmp_path):
    for changes in ({"draws": 0}, {"sweep": "tracker.gama=1,2"}, {"sweep": "fault_set.fail.at=1"},
                    {"faults": "nosuchset"}, {"overrides": ["fault_set.fail.at=1"], "faults": "standard"},
                    {"sweep": "tracker.gamma=-1", "faults": "none"}):
        with pytest.raises(ScenarioError):
            campaign.main_campaign(_args(tmp_path, **changes))
        assert scripted.scenarios == [] and not (tmp_path / "out").exists()


def test_json_default():
    import numpy as np
    assert campaign._json_default(np.float64(1.5)) == 1.5 and type(campaign._json_default(np.int64(2))) is int
    assert campaign._json_default(np.array([1, 2])) == [1, 2]
    with pytest.raises(TypeError):
        campaign._json_default(object())
