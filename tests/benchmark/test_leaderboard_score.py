"""The leaderboard's overall score and ranking, as docs/benchmark.md defines them."""

import pytest

from testbed.benchmark.results import leaderboard, pooled, standings
from testbed.campaign import wilson_interval

TASKS, CONDITIONS = ["a", "b"], ["nominal", "faulty"]


def _cell(coordinator, tracker, task, condition, k, n):
    low, high = wilson_interval(k, n)
    return {"task": task, "condition": condition, "coordinator": coordinator, "tracker": tracker, "draws": n,
            "successes": k, "wilson_low": low, "wilson_high": high}


def _controller(name, counts):
    return [_cell("paper", name, t, c, *kn) for (t, c), kn in zip([(t, c) for t in TASKS for c in CONDITIONS], counts)]


def test_the_score_is_the_mean_cell_success_rate_and_ranks_the_complete_controllers():
    # x: 1/1 in a cell of one draw weighs as much as the cells of 20 (mean of rates, not pooled)
    x = _controller("x", [(1, 1), (10, 20), (20, 20), (0, 20)])
    y = _controller("y", [(20, 20), (20, 20), (20, 20), (19, 20)])
    z = _controller("z", [(20, 20), (20, 20), (20, 20)])            # a cell missing: listed, not ranked
    table = standings(x + y + z, TASKS, CONDITIONS)
    assert [s["tracker"] for s in table] == ["y", "x", "z"]
    assert table[1]["score"] == pytest.approx(100 * (1 + 0.5 + 1 + 0) / 4)
    assert table[0]["score"] == pytest.approx(100 * (3 + 19 / 20) / 4)
    assert not table[2]["complete"] and table[0]["complete"] and table[1]["complete"]
    assert table[0]["score_wilson_low"] == pytest.approx(100 * sum(c["wilson_low"] for c in y) / 4)


def test_equal_scores_rank_by_the_mean_wilson_lower_bound():
    few = _controller("few", [(1, 1)] * 4)
    many = _controller("many", [(20, 20)] * 4)
    assert [s["tracker"] for s in standings(few + many, TASKS, CONDITIONS)] == ["many", "few"]


def test_the_board_shows_each_condition_pooled_over_the_tasks_with_its_interval():
    cells = _controller("x", [(1, 1), (10, 20), (20, 20), (0, 20)])
    results = {"suite": "s", "suite_hash": "0123456789abcdef", "cells": cells,
               "machine": {"cpu": "cpu", "cores": 2}, "versions": {"formation-testbed": "0"}}
    board = leaderboard(results, TASKS, CONDITIONS)
    k, n, low, high = pooled([c for c in cells if c["condition"] == "faulty"])
    assert (k, n) == (10, 40)
    row = next(line for line in board.splitlines() if line.startswith("| 1 | paper / x |"))
    assert f"10/40 (25 %, {100 * low:.0f}–{100 * high:.0f})" in row and "**62.5**" in row
    assert "0123456789abcdef" in board.splitlines()[0]


def test_the_board_says_when_its_cells_have_other_draws_than_the_frozen_suites():
    frozen = {"nominal": 5, "faulty": 20}
    base = {"suite": "s", "suite_hash": "0123456789abcdef", "suite_draws": frozen,
            "machine": {"cpu": "cpu", "cores": 2}, "versions": {"formation-testbed": "0"}}
    fewer = [_cell("paper", "x", t, c, 1, 2) for t in TASKS for c in CONDITIONS]
    board = leaderboard({**base, "cells": fewer}, TASKS, CONDITIONS)
    assert "**s cells at 2 draws per cell, not the frozen s's (nominal 5, faulty 20)**" in board
    assert "0123456789abcdef" in board.splitlines()[0]
    full = [_cell("paper", "x", t, c, 1, frozen[c]) for t in TASKS for c in CONDITIONS]
    assert "not the frozen" not in leaderboard({**base, "cells": full}, TASKS, CONDITIONS)
