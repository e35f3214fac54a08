"""Campaign logic in-process, with the trials' runs replaced by a scripted executor: success
counting, the summary and its tables, who broke a failed trial (the rerun without each fault, and
the suspect of the failures not rerun), the trials' draws, the ``campaign`` command's files. What
mutation testing judges ``testbed/campaign.py`` by (``tests/sweep/test_campaign.py`` runs real
trials, in subprocesses too, and is left out of it)."""

import argparse
import json
import math
import sys

import numpy as np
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
    assert campaign.wilson_interval(1, 1)[0] == pytest.approx(1 / (1 + z * z))   # one trial is a draw too


def test_wilson_interval_matches_its_closed_forms():
    z2 = campaign.Z_95 ** 2
    low, high = campaign.wilson_interval(50, 50)
    assert high == 1.0 and low == pytest.approx(50 / (50 + z2))         # all successes: n / (n + z²)
    low, high = campaign.wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(z2 / (10 + z2))
    low, high = campaign.wilson_interval(7, 20)
    assert low < 7 / 20 < high and 0 < low and high < 1


def test_the_wilson_interval_holds_the_rate_at_every_count():
    """Also in floating point: at k = n, centre + half lands below 1 for n = 10 or 25, and a sweep's
    plot (error bars p − low, high − p) refused the negative bar after every trial had run."""
    for n in range(1, 101):
        for k in range(n + 1):
            low, high = campaign.wilson_interval(k, n)
            assert 0.0 <= low <= k / n <= high <= 1.0, (k, n)
        assert campaign.wilson_interval(n, n)[1] == 1.0 and campaign.wilson_interval(0, n)[0] == 0.0


def test_a_sweep_figure_draws_points_of_full_and_no_success(tmp_path):
    rows = [{"scenario": "s", "extra": {"fault_set.push.force": f}, "draws": 10, "successes": k, "success_rate": k / 10,
             "wilson_95": list(campaign.wilson_interval(k, 10)), "fault_set": "standard"} for f, k in ((0, 10), (30, 0))]
    rows += [{**rows[0], "scenario": "t", "success_rate": 0.5, "wilson_95": [0.2, 0.8]}]
    fig = campaign.sweep_figure(rows, "fault_set.push.force", {"μ m g": 15.7})
    (ax,) = fig.axes
    s_bars, t_bars = ax.containers                        # one errorbar series per scenario, in order
    assert s_bars.lines[0].get_xydata().tolist() == [[0, 100], [30, 0]]
    assert t_bars.lines[0].get_xydata().tolist() == [[0, 50]]
    (segments,) = [c.get_segments() for c in t_bars.lines[2]]
    assert [list(map(list, seg)) for seg in segments] == [[[0, 20], [0, 80]]]     # p − low below, high − p above
    low0 = 100 * campaign.wilson_interval(10, 10)[0]
    assert np.allclose([seg[:, 1] for seg in s_bars.lines[2][0].get_segments()], [[low0, 100], [0, 100 - low0]])
    assert len(s_bars.lines[1]) == 2                      # the caps, both ends
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["95 % success", "s", "t"]
    line95 = [ln for ln in ax.get_lines() if ln.get_label() == "95 % success"][0]
    assert list(line95.get_ydata()) == [95, 95] and line95.get_linestyle() == "--"
    (mark,) = [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [15.7, 15.7]]
    assert [t.get_text() for t in ax.texts] == ["μ m g"] and ax.texts[0].get_position() == (15.7, 50)
    assert ax.get_xlabel() == "fault_set.push.force (N)" and ax.get_ylabel() == "success rate, % (95 % Wilson)"
    assert ax.get_ylim() == (-2, 102)
    assert ax.get_title() == "success vs fault_set.push.force, 10 draws of 'standard' each"
    assert list(fig.get_size_inches()) == [6, 4]
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    assert isinstance(fig.canvas, FigureCanvasAgg)        # drawn without pyplot, in any thread
    data = s_bars.lines[0]
    assert data.get_marker() == "o" and s_bars.lines[1][0].get_markersize() == 6   # caps 2 × capsize
    assert (line95.get_color(), line95.get_linewidth()) == ("grey", 0.8)           # a thin grey reference
    assert (mark.get_color(), mark.get_linewidth(), mark.get_linestyle()) == ("firebrick", 1.0, ":")
    text = ax.texts[0]
    assert (text.get_rotation(), text.get_ha(), text.get_va(), text.get_fontsize(), text.get_color()) == \
        (90, "right", "center", 8, "firebrick")
    assert len(campaign.sweep_figure(rows[:1], "fault_set.push.force").axes[0].texts) == 0
    path = campaign.plot_sweep(rows, "fault_set.push.force", tmp_path / "p.png", {"μ m g": 15.7})
    import matplotlib.image
    assert path == tmp_path / "p.png" and matplotlib.image.imread(path).shape[:2] == (480, 720)   # 6 × 4 in at 120 dpi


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
    assert success({"completed": True, "payload": {"final_position_error": 0.1, "in_goal": False}}) is True   # no mode: none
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


def test_blame_zero_names_suspects_only(scripted):
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=0)
    assert len(scripted.scenarios) == 2
    assert summary["failures"] == [{"seed": 1, "why": "not completed (duration, leader at 50%)",
                                    "broken_by": ["suspect: stall r1 at 4.0 s"]}]


def test_a_failure_no_single_removal_cures_is_combined_or_not_the_faults_by_a_run_without_any(monkeypatch):
    """Found from outside: a campaign too short for the scenario (it fails fault-free) blamed
    "combined" faults. The uncured trial is run once more with every fault left out."""
    seen = []

    def execute(task):   # succeeds only with no fault, no noise and perfect links
        s = task["scenario"]
        seen.append(s)
        clean = (not s.faults and s.sensing.position_noise == 0 and s.sensing.heading_noise == 0
                 and s.communication.delay == 0 and s.communication.loss == 0)
        return {"status": "ok", "metrics": _metrics(clean), "error": None}

    monkeypatch.setattr(pools, "execute", execute)
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="standard", blame=5)
    parts = [len(campaign._fault_parts(t["overrides"])) for t in summary["trials"]]
    assert len(seen) == 2 + sum(parts) + 2 and min(parts) >= 3     # trials, each part left out, all left out
    assert [f["broken_by"] for f in summary["failures"]] == [["combined"], ["combined"]]
    assert [s.seed for s in seen[-2:]] == [0, 1]                   # each trial's own seed, faults all out
    assert all(not s.faults and s.communication.loss == 0 for s in seen[-2:])

    monkeypatch.setattr(pools, "execute", lambda task: {"status": "ok", "metrics": _metrics(False), "error": None})
    failed = campaign.run_campaign(scenario, draws=2, fault_set="standard", blame=5)
    assert [f["broken_by"] for f in failed["failures"]] == [[campaign.NOT_THE_FAULTS]] * 2
    assert failed["time_to_goal_mean"] is None and failed["time_to_goal_max"] is None


def test_without_faults_leaves_every_part_out_at_once():
    faults = [{"type": "stall", "robot": 1, "at": 4.0}]
    assert campaign._without_faults({"faults": faults, "sensing.position_noise": 0.005, "communication.delay": 0.05,
                                     "communication.loss": 0.05, "duration": 30.0}) == {
        "faults": [], "sensing.position_noise": 0.0, "sensing.heading_noise": 0.0, "communication.delay": 0.0,
        "communication.loss": 0.0}
    assert campaign._without_faults({"faults": []}) == {"faults": []} and campaign._without_faults({}) == {}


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


def test_the_command_refuses_an_out_holding_files_and_keeps_them(scripted, tmp_path):
    """A campaign does not resume: an --out with anything in it is refused before a trial runs."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "campaign.json").write_text("an earlier campaign")
    with pytest.raises(ScenarioError, match="already exists and is not empty") as refused:
        campaign.main_campaign(_args(tmp_path, out=str(out)))
    assert refused.value.field_path == "--out"
    assert [p.name for p in out.iterdir()] == ["campaign.json"]
    assert (out / "campaign.json").read_text() == "an earlier campaign"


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
    assert plotted["key"] == "fault_set.push.force" and plotted["path"].name == "success_vs_fault_set_push_force.png"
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


# --- a fault set's keys, and a trial its draw makes invalid (refused before anything runs or is written)

def _refusal(fault_set, parameters=None, **kwargs):
    with pytest.raises(ScenarioError) as bad:
        campaign.fault_set_spec(fault_set, parameters, **kwargs)
    return str(bad.value)


def test_fault_set_keys_name_fields_of_the_scenario(tmp_path):
    fields = campaign.set_fields("faults")
    assert {"type", "robot", "at", "duration", "force", "wheel", "std", "bias", "direction"} <= set(fields)
    assert campaign.set_fields("communication") == ["delay", "loss", "model", "burst", "range"]
    assert "position_noise" in campaign.set_fields("sensing") and "delay" not in campaign.set_fields("sensing")
    for name, text, line in [
        ("entry", "faults: [{type: push, at: 3, forse: 2}]\n", "faults.0.forse: unknown field (did you mean 'force'?)"),
        ("second", "faults: [{type: stall}, {type: stall, qqq: 1}]\n", "faults.1.qqq: unknown field; fields here: "
         + ", ".join(fields)),
        ("type", "faults: [{type: stal}]\n", "faults.0.type: must be one of " + " | ".join(campaign_types())
         + ", got 'stal' (did you mean 'stall'?)"),
        ("type_far", "faults: [{type: 3}]\n", "faults.0.type: must be one of " + " | ".join(campaign_types())
         + ", got 3"),
        ("section", "sensing: {position_nois: 0.1}\n", "sensing.position_nois: unknown field (did you mean "
         "'position_noise'?)"),
        ("section_far", "communication: {qqq: 0.1}\n", "communication.qqq: unknown field; fields here: delay, loss, "
         "model, burst, range"),
    ]:
        path = tmp_path / f"{name}.yaml"
        path.write_text(text)
        assert _refusal(str(path)) == f"{path}: {line}", name
    good = tmp_path / "good.yaml"
    good.write_text("faults: [{type: push, at: 3, force: 2, direction: along}]\nsensing: {position_noise: 0.1}\n")
    assert campaign.fault_set_spec(str(good)) == {"faults": [{"type": "push", "at": 3, "force": 2, "direction": "along"}],
                                                  "sensing": {"position_noise": 0.1}}


def campaign_types():
    from testbed.scenario import FAULT_TYPES
    return FAULT_TYPES


def test_a_fault_set_parameter_names_a_field_of_its_entry_or_section():
    assert _refusal("standard", {"fault_set.push.forse": 3}) == \
        "standard: fault_set.push.forse: unknown field (did you mean 'force'?)"
    assert _refusal("standard", {"fault_set.sensing.position_nois": 0.1}) == \
        "standard: fault_set.sensing.position_nois: unknown field (did you mean 'position_noise'?)"
    assert _refusal("standard", {"fault_set.communication.position_noise": 0.1}).startswith(
        "standard: fault_set.communication.position_noise: unknown field")   # a sensing field, not a link's
    # other shapes are with_parameters' to refuse, saying what it expects
    for key in ("fault_set.push.force.x", "fault_sex.push.forse", "fault_set.push"):
        assert _refusal("standard", {key: 3}).startswith(f"standard: {key}: expected fault_set.TYPE.FIELD"), key
    assert _refusal("robot_fails", {"fault_set.fail.at": 3}) == \
        "robot_fails: fault_set.fail.at: the fault set 'robot_fails' takes no parameters"
    assert _refusal("standart") == ("--faults: unknown fault set 'standart'; known: standard, none, robot_fails, "
                                    "or a YAML file of one")
    spec = campaign.fault_set_spec("standard", {"fault_set.push.force": 3, "fault_set.sensing.position_noise": 0.2})
    assert [e["force"] for e in spec["faults"] if e["type"] == "push"] == [3]
    assert spec["sensing"]["position_noise"] == 0.2 and campaign.fault_set_spec("robot_fails") is None
    assert campaign.fault_set_spec("standard") == campaign.STANDARD


def test_each_fault_of_a_trial_is_traced_to_the_set_entry_that_drew_it():
    pybullet = load_scenario("carry_triangle")                      # 3 wheel_noise (each), stall, push
    ideal = load_scenario("carry_triangle", {"backend": "ideal"})   # the push is pybullet only
    assert [campaign._entry_of(campaign.STANDARD, pybullet, k) for k in range(6)] == [0, 0, 0, 1, 2, None]
    assert [campaign._entry_of(campaign.STANDARD, ideal, k) for k in range(5)] == [0, 0, 0, 1, None]


def _plan_refusal(scenario, fault_set, extra, **kwargs):
    with pytest.raises(ScenarioError) as bad:
        campaign.plan_trials(scenario, 3, fault_set, extra, **kwargs)
    return str(bad.value)


def test_a_trial_its_draw_makes_invalid_is_refused_naming_the_set_and_the_trial(tmp_path):
    scenario = load_scenario("carry_triangle", {"backend": "ideal"})
    late = tmp_path / "late.yaml"
    late.write_text("faults:\n- {type: wheel_noise, robot: each, std: 0.05}\n- {type: stall, robot: any, at: [100, 200]}\n")
    line = _plan_refusal(scenario, str(late), {})
    assert line.startswith(f"{late}: faults.1.at: must be before the end of the run (duration 90 s), got ")
    assert line.endswith(" s: the fault would never act (trial 0 of carry_triangle)")
    noisy = tmp_path / "noisy.yaml"
    noisy.write_text("sensing: {position_noise: [-1, -0.5]}\n")
    assert _plan_refusal(scenario, str(noisy), {}).startswith(f"{noisy}: sensing.position_noise: must be ≥ 0, got -0.")
    assert _plan_refusal(scenario, "standard", {"fault_set.stall.duration": -1}) == \
        ("standard: fault_set.stall.duration: must be > 0, got -1 (trial 0 of carry_triangle + "
         "fault_set.stall.duration=-1)")
    assert _plan_refusal(scenario, "standard", {"fault_set.sensing.position_noise": -1}) == \
        ("standard: fault_set.sensing.position_noise: must be ≥ 0, got -1 (trial 0 of carry_triangle + "
         "fault_set.sensing.position_noise=-1)")
    # the stall starts at 14.4, 13.9, 11.4 s in trials 0, 1, 2: the first trial it falls past the end of is named
    assert _plan_refusal(scenario, "standard", {"duration": 14}).endswith("(trial 0 of carry_triangle + duration=14)")
    with pytest.raises(ScenarioError) as bad:
        campaign.plan_trials(scenario, 3, "standard", {"duration": 12}, source="x")   # trial order: 0 first
    assert str(bad.value).endswith("(trial 0 of carry_triangle + duration=12)")
    late_first = tmp_path / "late_first.yaml"
    late_first.write_text("faults:\n- {type: stall, robot: 0, at: [3, 150]}\n")   # 67.8 s in trial 0, 124 s in trial 1
    line = _plan_refusal(scenario, str(late_first), {})
    trial = int(line.rsplit("(trial ", 1)[1].split(" ")[0])
    drawn = [t.overrides["faults"][0]["at"] for t in campaign.plan_trials(scenario, trial, str(late_first), {})]
    assert all(at < 90 for at in drawn) and trial == len(drawn) > 0   # the trials before it are valid
    # robot_fails (a function, no spec): the trial's own fault list is the set's
    assert _plan_refusal(scenario, "robot_fails", {"duration": 5}).startswith(
        "robot_fails: faults.0.at: must be before the end of the run (duration 5 s)")


def test_a_refusal_of_the_campaign_s_own_overrides_names_the_scenario_not_the_set(tmp_path):
    scenario = load_scenario("carry_triangle", {"backend": "ideal"})
    stalls = tmp_path / "stalls.yaml"
    stalls.write_text("faults: [{type: stall, robot: 0, at: 5}]\n")   # no sensing section
    assert _plan_refusal(scenario, str(stalls), {"sensing.position_noise": -1}) == \
        "carry_triangle: sensing.position_noise: must be ≥ 0, got -1"
    assert _plan_refusal(scenario, "standard", {"sensing.position_noise": -1}, source="mine.yaml") == \
        "mine.yaml: sensing.position_noise: must be ≥ 0, got -1"   # every trial's: no trial named
    assert _plan_refusal(scenario, "standard", {"sensing.position_noise": -1}) == \
        "carry_triangle: sensing.position_noise: must be ≥ 0, got -1"
    assert _plan_refusal(scenario, "standard", {"faults": [{"type": "stall", "robot": 0, "at": 99}]}).startswith(
        "carry_triangle: faults.0.at: must be before the end of the run")
    own = load_scenario("carry_triangle", {"backend": "ideal", "faults": [{"type": "stall", "robot": 0, "at": 50}]})
    quiet = tmp_path / "quiet.yaml"
    quiet.write_text("sensing: {position_noise: 0.01}\n")   # draws no faults: the scenario's own stay
    assert _plan_refusal(own, str(quiet), {"duration": 40}).startswith(
        "carry_triangle: faults.0.at: must be before the end of the run (duration 40 s)")


def test_a_trial_error_keeps_a_source_it_has_and_an_entry_without_a_field():
    scenario = load_scenario("carry_triangle", {"backend": "ideal"})
    error = campaign._trial_error(ScenarioError("faults.3", "bad"), 2, scenario, "standard", campaign.STANDARD, {}, None)
    assert str(error) == "standard: faults.1: bad (trial 2 of carry_triangle)"
    error = campaign._trial_error(ScenarioError("tracker.x", "bad", "base.yaml"), 2, scenario, "standard",
                                  campaign.STANDARD, {}, "mine.yaml")
    assert str(error) == "base.yaml: tracker.x: bad"
    error = campaign._trial_error(ScenarioError("faults.x.at", "bad"), 0, scenario, "standard", campaign.STANDARD,
                                  {}, None)
    assert str(error) == "standard: faults.x.at: bad (trial 0 of carry_triangle)"


def test_the_command_plans_every_trial_before_it_writes(scripted, tmp_path):
    late = tmp_path / "late.yaml"
    late.write_text("faults:\n- {type: stall, robot: 1, at: [20, 200]}\n")   # trial 0 valid, a later one not
    for changes in ({"faults": str(late), "draws": 5}, {"blame": -1}, {"workers": 0},
                    {"overrides": ["backend=kinematic", "fault_set.push.forse=1"], "faults": "standard"}):
        with pytest.raises(ScenarioError):
            campaign.main_campaign(_args(tmp_path, **changes))
        assert scripted.scenarios == [] and not (tmp_path / "out").exists()
    with pytest.raises(ScenarioError) as bad:
        campaign.main_campaign(_args(tmp_path, blame=-1))
    assert str(bad.value) == "--blame: must be at least 0, got -1"
    with pytest.raises(ScenarioError) as bad:
        campaign.main_campaign(_args(tmp_path, scenario=[str(tmp_path / "mine.yaml")]))
    (tmp_path / "mine.yaml").write_text("base: carry_triangle\n")
    with pytest.raises(ScenarioError) as bad:
        campaign.main_campaign(_args(tmp_path, scenario=[str(tmp_path / "mine.yaml")], sweep="tracker.gama=1"))
    assert str(bad.value).startswith(f"{tmp_path / 'mine.yaml'}: tracker.gama: unknown field")
    (tmp_path / "file").write_text("x")
    campaign_seed[0] = 0   # the scripted set's trial 2 pushes, which the kinematic backend refuses
    with pytest.raises(ScenarioError) as bad:
        campaign.main_campaign(_args(tmp_path, out=str(tmp_path / "file")))
    assert str(bad.value) == f"--out: {tmp_path / 'file'}: cannot create the directory: File exists"


class FakePool:
    """Stands in for the sweep's pools: runs a task when it is waited for, the latest submitted
    first (replies come back out of order), and records what it was given."""
    made = []

    def __init__(self, *args, **kwargs):
        self.args, self.capacity, self.running, self.submitted, self.closed = args, 2, [], [], []
        self.most = 0
        FakePool.made.append(self)

    @property
    def busy(self):
        return len(self.running)

    def submit(self, key, payload):
        self.submitted.append((key, payload))
        self.running.append((key, payload))
        self.most = max(self.most, len(self.running))

    def wait(self, timeout):
        self.timeout = timeout
        key, payload = self.running.pop()
        return [(key, {"status": "ok", "metrics": {"sim_time": payload["scenario"]}, "error": None})]

    def close(self, abandon=False):
        self.closed.append(abandon)


@pytest.fixture
def fake_pools(monkeypatch):
    FakePool.made = []
    monkeypatch.setattr(pools, "LocalPool", FakePool)
    monkeypatch.setattr(pools, "RayPool", FakePool)
    return FakePool.made


def test_execute_all_on_a_pool_keeps_the_order_and_the_capacity(fake_pools):
    seen, given = [], {}
    replies = campaign._execute_all([10, 11, 12, 13, 14], workers=3, ray=None,
                                    done=lambda i, r: seen.append(i) or given.update({i: r}))
    assert [r["metrics"]["sim_time"] for r in replies] == [10, 11, 12, 13, 14]
    assert [given[i] for i in range(5)] == replies
    (pool,) = fake_pools
    assert pool.args == (3,) and pool.most == 2 and pool.closed == [False] and pool.timeout == pools.POLL_S
    assert [k for k, _ in pool.submitted] == [0, 1, 2, 3, 4] and sorted(seen) == [0, 1, 2, 3, 4] and seen != sorted(seen)
    assert all(p == {"scenario": 10 + k, "plots": False} for k, p in pool.submitted)
    campaign._execute_all([1, 2], workers=2, ray=None)            # two workers: a pool, of at most the tasks
    campaign._execute_all([1], workers=8, ray=None)
    assert [p.args for p in fake_pools[1:]] == [(2,), (1,)]
    campaign._execute_all([1], workers=1, ray=True)                # Ray: a local instance, or an address
    campaign._execute_all([1], workers=4, ray="10.0.0.1:6379")
    assert [p.args for p in fake_pools[3:]] == [(1, None), (4, "10.0.0.1:6379")]


def test_execute_all_abandons_the_pool_when_interrupted(fake_pools):
    def stop(i, reply):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        campaign._execute_all([1, 2, 3], workers=2, ray=None, done=stop)
    assert fake_pools[0].closed == [True]
    assert campaign._execute_all([1, 2], workers=2, ray=None)[1]["metrics"]["sim_time"] == 2   # no done: fine


def test_a_campaign_on_ray_runs_its_trials_and_reruns_there(scripted, fake_pools, monkeypatch):
    monkeypatch.setattr(FakePool, "wait", lambda self, timeout: [
        (key, scripted(payload)) for key, payload in [self.running.pop()]])
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=1, workers=1, ray="addr:1")
    assert [p.args for p in fake_pools] == [(1, "addr:1"), (1, "addr:1")]     # the trials, then the blame reruns
    assert summary["failures"][0]["broken_by"] == ["stall r1"]


class Flushes:
    """A stream that records the text written before each flush."""

    def __init__(self):
        self.text, self.flushed = "", []

    def write(self, text):
        self.text += text

    def flush(self):
        self.flushed.append(self.text)


def test_progress_lines_are_flushed_as_each_trial_ends(scripted, capsys):
    stream = Flushes()
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=0, progress=stream)
    assert capsys.readouterr().out == ""
    assert stream.flushed == ["carry_triangle: trial 0 ok (success)\n", stream.text] and stream.text.count("\n") == 2
    assert 0 <= summary["elapsed_s"] < 60


def test_the_first_ten_failures_are_rerun_by_default(scripted, monkeypatch):
    monkeypatch.setitem(campaign.FAULT_SETS, "stalls", lambda scenario, rng: {
        "faults": [{"type": "stall", "robot": 1, "at": 4.0, "duration": 2.0}]})
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=11, fault_set="stalls")
    assert [f["broken_by"] for f in summary["failures"]] == [["stall r1"]] * 10 + [["suspect: stall r1 at 4.0 s"]]


def test_the_summary_rows_of_trials(scripted):
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="scripted", blame=0)
    ok = summary["trials"][0]
    assert ok == {"seed": 0, "success": True, "overrides": ok["overrides"], "end_reason": "completed", "sim_time": 20.0,
                  "payload_error": 0.01, "estimation_error_mean": 0.001, "error": None}
    empty = campaign.summarize(scenario, [], "none", {}, 0.0)
    assert empty["success_rate"] is None and empty["draws"] == 0 and empty["wilson_95"] == [0.0, 1.0]


def test_the_tables_show_time_to_goal_max():
    summary = {"scenario": "s", "fault_set": "f", "extra": {}, "draws": 1, "successes": 1, "success_rate": 1.0,
               "wilson_95": [0.2, 1.0], "time_to_goal_mean": 1.5, "time_to_goal_max": 2.25,
               "payload_error_mean": None, "payload_error_max": None, "failures": []}
    assert "| 1.50 s / 2.25 s | n/a / n/a |" in campaign.table(summary)
    assert "| 1.50 s / 2.25 s | n/a / n/a | 0 |" in campaign.summary_table([summary])


def test_parse_sweep_says_what_is_wrong():
    for text, message in (("a", "expected KEY.PATH=V1,V2,..., got 'a'"), ("a=[1", "cannot parse the values '[1'"),
                          ("a= , ", "needs at least one value")):
        with pytest.raises(ScenarioError) as bad:
            campaign.parse_sweep(text)
        assert str(bad.value) == f"--sweep: {message}"
    with pytest.raises(TypeError, match="^object$"):
        campaign._json_default(object())


def test_robot_fails_needs_a_leader_speed():
    from types import SimpleNamespace

    scenario = SimpleNamespace(coordinator=SimpleNamespace(type="my_lab.laws:make", get=lambda name: None))   # a plug-in's
    with pytest.raises(ScenarioError) as bad:
        campaign.robot_fails(scenario, None)
    assert str(bad.value) == ("coordinator.c0: robot_fails times the failure by the leader's speed c0; coordinator "
                              "type 'my_lab.laws:make' has none")


def test_the_command_prints_progress_makes_nested_out_and_writes_readable_json(scripted, tmp_path, capsys, monkeypatch):
    stdout = Flushes()
    monkeypatch.setattr(sys, "stdout", stdout)
    out = tmp_path / "a" / "b"
    assert campaign.main_campaign(_args(tmp_path, out=str(out), quiet=False, blame=0, workers=1)) == 0
    err = capsys.readouterr().err
    assert err.splitlines() == ["carry_triangle: trial 0 ok (success)",
                                "carry_triangle: trial 1 FAILED (not completed (duration, leader at 50%))"]
    assert stdout.flushed and stdout.flushed[0].startswith("| scenario |")   # the table, flushed as it ends
    text = (out / "campaign.json").read_text()
    assert text == json.dumps(json.loads(text), indent=2) + "\n"
    (summary,) = json.loads(text)
    assert summary["draws"] == 2 and summary["failures"][0]["broken_by"] == ["suspect: stall r1 at 4.0 s"]
    campaign_seed[0] = 0
    empty = tmp_path / "empty"
    empty.mkdir()
    assert campaign.main_campaign(_args(tmp_path, out=str(empty), blame=0)) == 0   # an existing empty directory: used
    assert (empty / "campaign.json").is_file()
    assert capsys.readouterr().err == ""                                          # --quiet
    campaign_seed[0] = 0
    monkeypatch.setattr(sys, "stdout", Flushes())
    assert campaign.main_campaign(_args(tmp_path, out=None, blame=0)) == 0
    assert "results:" not in sys.stdout.text


def test_the_command_gives_each_trial_its_overrides_backend_and_pools(scripted, fake_pools, tmp_path, monkeypatch):
    monkeypatch.setattr(FakePool, "wait", lambda self, timeout: [
        (key, scripted(payload)) for key, payload in [self.running.pop()]])
    args = _args(tmp_path, scenario=["push_line"], overrides=["duration=30"], backend="kinematic", workers=3,
                 ray="addr:1", blame=0)
    assert campaign.main_campaign(args) == 0
    assert {(s.name, s.backend, s.duration) for s in scripted.scenarios} == {("push_line", "kinematic", 30.0)}
    assert [p.args for p in fake_pools] == [(3, "addr:1")]
    FakePool.made.clear()
    campaign_seed[0] = 0
    assert campaign.main_campaign(_args(tmp_path, out=str(tmp_path / "o2"), workers=3, blame=0)) == 0
    assert [p.args for p in fake_pools] == [(2,)]   # 3 workers for 2 trials


def test_the_command_keeps_each_scenario_s_results_as_it_goes(scripted, tmp_path, monkeypatch):
    """campaign.json after each scenario: a campaign stopped in its second scenario keeps the first's."""
    monkeypatch.setitem(campaign.FAULT_SETS, "numpy", lambda scenario, rng: {"duration": np.float64(30.0)})

    def execute(task):   # a worker's metrics may hold numpy scalars
        if task["scenario"].name == "push_line":
            raise KeyboardInterrupt
        reply = scripted(task)
        return {**reply, "metrics": {**reply["metrics"], "sim_time": np.float32(reply["metrics"]["sim_time"])}}

    monkeypatch.setattr(pools, "execute", execute)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        campaign.main_campaign(_args(tmp_path, scenario=["carry_triangle", "push_line"], faults="numpy", blame=0))
    text = (out / "campaign.json").read_text()
    assert text == json.dumps(json.loads(text), indent=2) + "\n"
    (first,) = json.loads(text)
    assert first["scenario"] == "carry_triangle" and first["trials"][0]["overrides"] == {"duration": 30.0}
    assert first["trials"][0]["sim_time"] == 20.0
    stdout = Flushes()
    monkeypatch.setattr(sys, "stdout", stdout)
    monkeypatch.setattr(pools, "execute", lambda task: execute(task) if task["scenario"].name != "push_line"
                        else scripted(task))
    assert campaign.main_campaign(_args(tmp_path, scenario=["carry_triangle", "push_line"], faults="numpy", blame=0,
                                        out=str(tmp_path / "both"))) == 0
    both = json.loads((tmp_path / "both" / "campaign.json").read_text())
    assert [s["scenario"] for s in both] == ["carry_triangle", "push_line"]
    assert stdout.flushed[-1] == stdout.text.split("plot:")[0].split("results:")[0] and "all campaigns:" in stdout.flushed[-1]


def test_plot_sweep_writes_the_figure_with_its_marks_at_120_dpi(tmp_path, monkeypatch):
    made = {}

    class Figure:
        def savefig(self, path, dpi):
            made.update(path=path, dpi=dpi)

    monkeypatch.setattr(campaign, "sweep_figure", lambda summaries, key, marks: made.update(
        summaries=summaries, key=key, marks=marks) or Figure())
    assert campaign.plot_sweep(["s"], "k", tmp_path / "p.png", {"m": 1.0}) == tmp_path / "p.png"
    assert made == {"summaries": ["s"], "key": "k", "marks": {"m": 1.0}, "path": tmp_path / "p.png", "dpi": 120}
