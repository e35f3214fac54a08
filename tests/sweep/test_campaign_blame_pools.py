"""A campaign's blame reruns go where its trials went: on Ray, or on local workers (at most one per
rerun), also the last rerun of a failure no single removal cures, with every fault left out."""

from testbed import campaign
from testbed.scenario import load_scenario
from testbed.sweep import pools
from tests.sweep.test_campaign_logic import FakePool, _metrics, fake_pools  # noqa: F401 (a fixture)


def _clean_only(monkeypatch):
    """Runs succeed only with no fault, no noise and perfect links; each pool runs what it is given."""
    seen = []

    def execute(task):
        s = task["scenario"]
        seen.append(s)
        clean = (not s.faults and s.sensing.position_noise == 0 and s.sensing.heading_noise == 0
                 and s.communication.delay == 0 and s.communication.loss == 0)
        return {"status": "ok", "metrics": _metrics(clean), "error": None}

    monkeypatch.setattr(pools, "execute", execute)
    monkeypatch.setattr(FakePool, "wait", lambda self, timeout: [(key, execute(payload))
                                                                 for key, payload in [self.running.pop()]])
    return seen


def test_the_rerun_with_every_fault_out_runs_on_the_campaign_s_ray(fake_pools, monkeypatch):  # noqa: F811
    seen = _clean_only(monkeypatch)
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="standard", blame=5, workers=2, ray="addr:1")
    assert [f["broken_by"] for f in summary["failures"]] == [["combined"], ["combined"]]
    # the trials, each fault left out of each, then the two left without any: three pools, Ray's each
    assert [p.args for p in fake_pools] == [(2, "addr:1")] * 3
    last = [payload["scenario"] for _, payload in fake_pools[2].submitted]
    assert [s.seed for s in last] == [0, 1] and all(not s.faults for s in last)
    assert sorted(s.seed for s in seen[-2:]) == [0, 1] and not any(s.faults for s in seen[-2:])   # and they ran
    assert all(p.closed == [False] for p in fake_pools)


def test_on_local_workers_the_last_rerun_has_one_worker_per_trial(fake_pools, monkeypatch):  # noqa: F811
    _clean_only(monkeypatch)
    scenario = load_scenario("carry_triangle", {"backend": "kinematic"})
    summary = campaign.run_campaign(scenario, draws=2, fault_set="standard", blame=1, workers=4)
    assert summary["failures"][0]["broken_by"] == ["combined"] and summary["failures"][1]["broken_by"][0].startswith(
        "suspect: ")                                          # blame 1: the second failure is not rerun
    parts = len(campaign._fault_parts(summary["trials"][0]["overrides"]))
    # trials (2 workers for 2), trial 0's parts (4 workers: it has more), trial 0 without any fault (1)
    assert parts > 4 and [p.args for p in fake_pools] == [(2,), (4,), (1,)]
    assert [len(p.submitted) for p in fake_pools] == [2, parts, 1]
