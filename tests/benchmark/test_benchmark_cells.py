"""A benchmark run gives every cell of the suite for every controller, each with the Wilson
interval of its counts, and the same results.json (apart from its times) when run again."""

import json
import math
import subprocess
import sys

import pytest

from testbed.benchmark import Controller, load_suite, run_benchmark
from testbed.campaign import Z_95

from tests.benchmark.conftest import write_suite

CONTROLLERS = [Controller("paper", "paper"), Controller("leader_follower", "kanayama")]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The tiny suite for two controllers twice: in-process on 2 workers, and by the CLI on 1."""
    root = tmp_path_factory.mktemp("bench")
    suite = write_suite(root)
    first = run_benchmark(suite, out=root / "a", controllers_=CONTROLLERS, workers=2)
    # the CLI scores each coordinator with each tracker: one invocation per controller, into one directory
    cli = [sys.executable, "-m", "testbed", "benchmark", "--suite", str(suite), "--workers", "1", "--out",
           str(root / "b"), "--quiet"]
    runs = []
    for controller in CONTROLLERS:
        runs.append(subprocess.run([*cli, "--coordinator", controller.coordinator, "--tracker", controller.tracker],
                                   capture_output=True, text=True, timeout=900))
    return root, suite, first, runs


def _without_times(results: dict) -> dict:
    return {k: v for k, v in results.items() if k != "times"}


@pytest.mark.slow
def test_every_cell_of_the_suite_is_there_for_each_controller_with_its_draws(two_runs):
    root, suite_path, first, _ = two_runs
    suite = load_suite(suite_path)
    results = json.loads((root / "a" / "results.json").read_text())
    assert results["suite"] == "tiny" and results["suite_hash"] == suite.hash and results["complete"]
    keys = [(c["task"], c["condition"], c["coordinator"], c["tracker"]) for c in results["cells"]]
    wanted = {(t, c, k.coordinator, k.tracker) for t in suite.tasks for c in suite.conditions for k in CONTROLLERS}
    assert len(keys) == len(set(keys)) and set(keys) == wanted
    for cell in results["cells"]:
        assert cell["draws"] == suite.draws_of(cell["condition"])
        assert cell["errors"] == 0 and sum(cell["end_reasons"].values()) == cell["draws"]
        assert cell["successes"] == cell["draws"] - len(cell["failed_draws"])
        assert set(cell) >= {"task", "condition", "coordinator", "tracker", "draws", "successes", "wilson_low",
                             "wilson_high", "time_to_goal_mean", "payload_error_mean", "min_separation",
                             "safety_active_fraction"}
        # swap is the task with a safety filter (and 12 robots); the kinematic triangle has no payload
        assert (cell["safety_active_fraction"] is not None) == (cell["task"] == "swap")
        assert cell["payload_error_mean"] is None
        assert (cell["time_to_goal_mean"] is None) == (cell["successes"] == 0)
    board = (root / "a" / "leaderboard.md").read_text()
    assert results["suite_hash"] in board
    for controller in CONTROLLERS:
        assert f"| {controller.coordinator} / {controller.tracker} |" in board
        assert (root / "a" / f"success_{controller.coordinator}_{controller.tracker}.png").stat().st_size > 0


@pytest.mark.slow
def test_the_intervals_are_wilsons_for_the_counts(two_runs):
    """Wilson's bounds are the p where the score statistic |k/n − p| / sqrt(p (1 − p) / n) equals
    z = 1.96: checked as that equation (not by calling the implementation), 0 and 1 at the ends."""
    root = two_runs[0]
    cells = json.loads((root / "a" / "results.json").read_text())["cells"]
    assert {c["successes"] for c in cells} >= {0}   # at least one failed cell (robot_fails on swap)
    assert any(0 < c["successes"] for c in cells)
    for cell in cells:
        k, n = cell["successes"], cell["draws"]
        for bound, end in ((cell["wilson_low"], 0.0), (cell["wilson_high"], 1.0)):
            if bound == end:
                assert k == n * end, cell   # only k = 0 (low) or k = n (high) reach the end
                continue
            assert 0 < bound < 1
            assert math.isclose((k / n - bound) ** 2, Z_95 ** 2 * bound * (1 - bound) / n, rel_tol=1e-9), cell
        assert cell["wilson_low"] <= k / n <= cell["wilson_high"]


@pytest.mark.slow
def test_two_runs_of_one_benchmark_give_the_same_results_apart_from_their_times(two_runs):
    root, _, first, runs = two_runs
    assert all(r.returncode == 0 for r in runs), [r.stderr for r in runs]
    a = json.loads((root / "a" / "results.json").read_text())
    b = json.loads((root / "b" / "results.json").read_text())   # two CLI runs into one directory: both controllers
    assert _without_times(a) == _without_times(b)
    assert a["times"] != b["times"]
