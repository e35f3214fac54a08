"""Campaigns: the Wilson interval, success counting and naming the fault that broke a trial."""

import json
import subprocess
import sys

import pytest

from testbed import campaign
from testbed.scenario import load_scenario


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


def test_a_sweep_figure_draws_points_of_full_and_no_success():
    rows = [{"scenario": "s", "extra": {"fault_set.push.force": f}, "draws": 10, "successes": k, "success_rate": k / 10,
             "wilson_95": list(campaign.wilson_interval(k, 10)), "fault_set": "standard"} for f, k in ((0, 10), (30, 0))]
    campaign.sweep_figure(rows, "fault_set.push.force", {"μ m g": 15.7})


@pytest.mark.slow
def test_a_campaign_names_the_fault_that_broke_each_failed_trial(monkeypatch):
    """Trial s stalls robot 1 for good only when s is odd: the odd trials fail, and removing the stall cures
    them (a stall for good, not a fail: the formation re-forms round a failed robot and completes)."""
    trials_seen = []

    def fault_set(scenario, rng):
        s = len(trials_seen)
        trials_seen.append(s)
        faults = [{"type": "wheel_noise", "robot": 0, "std": 0.0, "bias": 0.0}]
        if s % 2:
            faults.append({"type": "stall", "robot": 1, "at": 2.0})
        return {"faults": faults}

    monkeypatch.setitem(campaign.FAULT_SETS, "test", fault_set)
    scenario = load_scenario("push_line", {"backend": "kinematic", "duration": 40})
    summary = campaign.run_campaign(scenario, draws=3, fault_set="test", workers=1)
    assert [t["success"] for t in summary["trials"]] == [True, False, True]
    assert summary["successes"] == 2 and summary["success_rate"] == pytest.approx(2 / 3)
    assert summary["wilson_95"] == list(campaign.wilson_interval(2, 3))
    (failure,) = summary["failures"]
    assert failure["seed"] == 1 and failure["broken_by"] == ["stall r1"]
    assert "2/3" in campaign.table(summary) and "stall r1" in campaign.table(summary)


def test_standard_draws_are_the_same_trial_whatever_the_campaign_size():
    scenario = load_scenario("carry_triangle")
    small = campaign.plan_trials(scenario, 3, "standard", {})
    large = campaign.plan_trials(scenario, 5, "standard", {})
    assert [t.overrides for t in small] == [t.overrides for t in large[:3]]
    assert small[0].overrides != small[1].overrides
    kinds = [f["type"] for f in small[0].overrides["faults"]]
    assert kinds.count("stall") == 1 and kinds.count("push") == 1 and kinds.count("wheel_noise") == 3
    assert small[0].scenario.communication.delay == 0.05 and small[0].scenario.communication.loss == 0.05


@pytest.mark.slow
def test_campaign_cli_sweeps_a_field_writes_the_table_and_the_plot(tmp_path):
    out = tmp_path / "c"
    proc = subprocess.run([sys.executable, "-m", "testbed", "campaign", "push_line", "--backend", "kinematic",
                           "--draws", "2", "--workers", "1", "--set", "duration=40",
                           "--sweep", "communication.delay=0,0.1", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summaries = json.loads((out / "campaign.json").read_text())
    assert [s["extra"]["communication.delay"] for s in summaries] == [0, 0.1]
    assert (out / "success_vs_communication_delay.png").stat().st_size > 0
    # a table per campaign as it ends, then all of them in one table at the end
    assert proc.stdout.count("| push_line |") == 4
    final = proc.stdout.split("all campaigns:\n", 1)[1]
    assert final.count("| push_line |") == 2 and "communication.delay=0.1" in final


def test_campaign_refuses_a_swept_key_that_is_no_field(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "testbed", "campaign", "push_line", "--draws", "1",
                           "--sweep", "communication.dealy=0,0.1"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "communication.dealy" in proc.stderr and "Traceback" not in proc.stderr
