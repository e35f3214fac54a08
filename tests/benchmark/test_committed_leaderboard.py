"""The baselines' v1 leaderboard committed under benchmarks/leaderboard/ is what its results.json
says: every v1 cell for each baseline, the board and the docs' copy of its table made from those
cells, the draws stated beside the frozen suite's."""

import json
from pathlib import Path

import pytest

from testbed.benchmark import load_suite
from testbed.benchmark.results import leaderboard
from testbed.campaign import wilson_interval

ROOT = Path(__file__).parents[2]
BOARD = ROOT / "benchmarks" / "leaderboard"
BASELINES = {("paper", "paper"), ("paper", "kanayama"), ("paper", "proportional"), ("leader_follower", "paper")}


@pytest.fixture(scope="module")
def results():
    return json.loads((BOARD / "results.json").read_text())


def test_it_holds_every_v1_cell_of_each_baseline_at_the_stated_draws(results):
    v1 = load_suite("v1")
    assert results["suite"] == "v1" and results["complete"] and results["max_duration"] is None
    assert list(results["tasks"]) == list(v1.tasks) and list(results["conditions"]) == list(v1.conditions)
    assert results["suite_draws"] == {c: v1.draws_of(c) for c in v1.conditions}
    keys = [(c["task"], c["condition"], c["coordinator"], c["tracker"]) for c in results["cells"]]
    assert len(keys) == len(set(keys))
    assert set(keys) == {(t, c, *k) for t in v1.tasks for c in v1.conditions for k in BASELINES}
    for cell in results["cells"]:
        assert cell["draws"] == results["draws"][cell["condition"]] and cell["errors"] == 0
        assert (cell["wilson_low"], cell["wilson_high"]) == pytest.approx(wilson_interval(cell["successes"],
                                                                                          cell["draws"]))
    for coordinator, tracker in BASELINES:
        assert (BOARD / f"success_{coordinator}_{tracker}.png").stat().st_size > 0


def test_the_board_and_the_docs_table_are_made_from_the_results(results):
    board = (BOARD / "leaderboard.md").read_text()
    assert board == leaderboard(results, results["tasks"], results["conditions"])
    assert results["suite_hash"] in board.splitlines()[0]
    if results["draws"] != results["suite_draws"]:
        assert "not the frozen v1's" in board
    docs = (ROOT / "docs" / "benchmark.md").read_text()
    rows = [line for line in board.splitlines() if line.startswith("|")]
    assert rows and all(row in docs for row in rows[:2 + len(BASELINES)])   # the ranking table, copied
    assert results["suite_hash"] in docs
