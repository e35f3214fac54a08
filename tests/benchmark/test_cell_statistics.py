"""A cell's numbers from its trials' sweep rows, reading and merging results files, a board's
incomplete rows: what docs/benchmark.md and ``testbed.benchmark.results`` say, on rows written
here by hand (so each number's expected value is known without running a trial)."""

import json
import math

import pytest

from testbed.benchmark.results import BenchmarkError, cell_of, leaderboard, merge, read_results, standings
from testbed.campaign import wilson_interval

KEY = ("line", "nominal", "paper", "kanayama")


def _row(**fields):
    row = {"status": "ok", "completed": True, "sim_time": 10.0, "end_reason": "completed"}
    row.update(fields)
    return row


def test_a_cell_counts_only_the_trials_that_succeeded_and_a_failed_run_as_a_failure():
    rows = [_row(sim_time=10.0, **{"payload.final_position_error": 0.02, "min_robot_separation": 0.5,
                                   "safety_active_fraction": 0.25}),
            _row(sim_time=14.0, **{"payload.final_position_error": 0.04, "min_robot_separation": 0.3,
                                   "safety_active_fraction": 0.75}),
            _row(completed=False, end_reason="duration", sim_time=40.0,
                 **{"payload.final_position_error": 0.6, "min_robot_separation": 0.2, "safety_active_fraction": 0.5}),
            {"status": "failed", "error": "boom"}]
    cell = cell_of(KEY, rows)
    assert (cell["task"], cell["condition"], cell["coordinator"], cell["tracker"]) == KEY
    assert cell["draws"] == 4 and cell["successes"] == 2 and cell["errors"] == 1
    assert (cell["wilson_low"], cell["wilson_high"]) == wilson_interval(2, 4)   # over every draw, the error too
    # the time to goal is the successful trials' only (the one that ran to its limit would give 21.3)
    assert cell["time_to_goal_mean"] == pytest.approx(12.0, abs=1e-12)
    # the rest over every trial that ran (the failed run has no metrics)
    assert cell["payload_error_mean"] == pytest.approx(0.22, abs=1e-12)
    assert cell["min_separation"] == 0.2
    assert cell["safety_active_fraction"] == pytest.approx(0.5, abs=1e-12)
    assert cell["end_reasons"] == {"completed": 2, "duration": 1, "error": 1}
    assert list(cell["end_reasons"]) == sorted(cell["end_reasons"])   # the same order in every results.json


def test_a_metric_missing_not_finite_or_boolean_is_left_out_and_none_left_is_null():
    rows = [_row(**{"payload.final_position_error": None, "min_robot_separation": math.inf,
                    "safety_active_fraction": True}),
            _row(**{"payload.final_position_error": math.nan, "min_robot_separation": 1,
                    "safety_active_fraction": None})]
    cell = cell_of(KEY, rows)
    assert cell["payload_error_mean"] is None and cell["safety_active_fraction"] is None   # True is not 1.0
    assert cell["min_separation"] == 1.0 and isinstance(cell["min_separation"], float)   # an int counts, as float
    nobody = cell_of(KEY, [_row(completed=False, end_reason="duration")])
    assert nobody["successes"] == 0 and nobody["time_to_goal_mean"] is None and nobody["min_separation"] is None
    assert nobody["end_reasons"] == {"duration": 1}


def test_a_rows_own_success_decides_over_completed():
    # trial_success: a row's "success" (the sweep's verdict with the payload's goal) wins over completed
    cell = cell_of(KEY, [_row(success=False), _row(completed=False, success=True, sim_time=20.0)])
    assert cell["successes"] == 1 and cell["time_to_goal_mean"] == 20.0


def _results(hash_, cells, source=None):
    out = {"suite": "s", "suite_hash": hash_, "cells": cells}
    if source:
        out["_source"] = source
    return out


def _cell(task, condition, successes, draws=2, tracker="kanayama"):
    low, high = wilson_interval(successes, draws)
    return {"task": task, "condition": condition, "coordinator": "paper", "tracker": tracker, "draws": draws,
            "successes": successes, "wilson_low": low, "wilson_high": high}


def test_merging_keeps_one_cell_per_key_the_later_results_winning():
    a = [_cell("t", "nominal", 0), _cell("t", "faulty", 1)]
    b = [_cell("t", "faulty", 2), _cell("u", "nominal", 2)]
    merged = merge([_results("h", a), _results("h", b)])
    assert [(c["task"], c["condition"], c["successes"]) for c in merged] == [("t", "nominal", 0), ("t", "faulty", 2),
                                                                           ("u", "nominal", 2)]
    assert merge([]) == []


def test_merging_another_suites_results_is_refused_in_one_line_naming_both_and_their_files():
    with pytest.raises(BenchmarkError) as refused:
        merge([_results("aaaa", [], "a/results.json"), _results("aaaa", []), _results("bbbb", [], "b/results.json")])
    line = str(refused.value)
    assert "\n" not in line and "aaaa" in line and "bbbb" in line
    assert "a/results.json (suite s)" in line and "b/results.json (suite s)" in line
    with pytest.raises(BenchmarkError) as refused:   # results not read from a file (this run's own cells)
        merge([_results("aaaa", [], "a/results.json"), _results("bbbb", [])])
    assert "this benchmark (suite s) has suite_hash bbbb" in str(refused.value)


def test_results_are_read_from_the_file_or_its_directory_and_anything_else_is_refused(tmp_path):
    data = _results("0123456789abcdef", [_cell("t", "nominal", 1)])
    (tmp_path / "results.json").write_text(json.dumps(data))
    for given in (tmp_path, tmp_path / "results.json", str(tmp_path)):
        read = read_results(given)
        assert read["cells"] == data["cells"] and read["_source"] == str(tmp_path / "results.json")
    for name, text in (("list.json", "[]"), ("nohash.json", '{"cells": []}'), ("nocells.json", '{"suite_hash": "x"}'),
                       ("cellsdict.json", '{"suite_hash": "x", "cells": {}}'), ("broken.json", "{")):
        (tmp_path / name).write_text(text)
        with pytest.raises(BenchmarkError) as refused:
            read_results(tmp_path / name)
        assert str(refused.value).startswith(f"{tmp_path / name}: ") and "\n" not in str(refused.value), name
    with pytest.raises(BenchmarkError) as refused:   # the OS's reason, once, after the path
        read_results(tmp_path / "missing" / "results.json")
    assert str(refused.value) == f"{tmp_path / 'missing' / 'results.json'}: cannot read a benchmark's results: " \
        "No such file or directory"
    with pytest.raises(BenchmarkError) as refused:   # JSON's reason, where the file is no JSON
        read_results(tmp_path / "broken.json")
    assert str(refused.value).startswith(f"{tmp_path / 'broken.json'}: cannot read a benchmark's results: Expecting")


def test_the_score_ranks_before_the_wilson_bound_and_a_controller_without_cells_last_among_the_incomplete():
    tasks, conditions = ["t"], ["nominal"]
    # always: 1/1 (score 100, Wilson lower bound 21 %); nearly: 19/20 (score 95, lower bound 76 %)
    always, nearly = [_cell("t", "nominal", 1, 1, tracker="always")], [_cell("t", "nominal", 19, 20, tracker="nearly")]
    assert [s["tracker"] for s in standings(nearly + always, tasks, conditions)] == ["always", "nearly"]
    # any success ranks above none: 1/200 (score 0.5) before 0/200
    rare, never = [_cell("t", "nominal", 1, 200, tracker="rare")], [_cell("t", "nominal", 0, 200, tracker="a_never")]
    assert [s["tracker"] for s in standings(never + rare, tasks, conditions)] == ["rare", "a_never"]
    # incomplete: one with a score of 0 (0/2 in its one cell of two) and one with no cell of the suite, whose
    # missing score sorts as 0 too: then by name
    two_tasks = ["t", "u"]
    zero, stray = [_cell("t", "nominal", 0, tracker="zero")], [_cell("x", "nominal", 1, tracker="zz")]
    table = standings(stray + zero, two_tasks, conditions)
    assert [(s["tracker"], s["score"]) for s in table] == [("zero", 0.0), ("zz", None)]


def test_an_incomplete_controller_is_listed_after_the_ranked_ones_with_its_count_of_cells():
    tasks, conditions = ["t", "u"], ["nominal"]
    full = [_cell("t", "nominal", 1, tracker="full"), _cell("u", "nominal", 1, tracker="full")]
    part = [_cell("t", "nominal", 2, tracker="part"), _cell("x", "nominal", 2, tracker="part")]   # x: not the suite's
    other = [_cell("t", "nominal", 0, tracker="other"), _cell("u", "nominal", 0, tracker="other")]
    table = standings(part + other + full, tasks, conditions)
    assert [(s["tracker"], s["complete"]) for s in table] == [("full", True), ("other", True), ("part", False)]
    assert [c["task"] for c in table[2]["cells"]] == ["t"]   # a cell outside the suite is not the controller's
    board = leaderboard({"suite": "s", "suite_hash": "h", "cells": part + other + full,
                         "machine": {"cpu": "cpu", "cores": 2}, "versions": {"formation-testbed": "0"}},
                        tasks, conditions).splitlines()
    rows = [line for line in board if line.startswith("| ") and " paper / " in line]
    assert rows[0].startswith("| 1 | paper / full | 2/4 (50 %") and rows[1].startswith("| 2 | paper / other | 0/4 (0 %")
    assert rows[2] == "| — | paper / part | 2/2 (100 %, 34–100) | incomplete (1 of 2 cells) |"
    # the per-task table: a task the controller has no cell of shows a dash
    assert "| paper / part | 2/2 (100 %, 34–100) | — |" in board
    assert "2 tasks × 1 conditions; 2 draws per cell" in board[2]
    # a controller with no cell of the suite at all: listed last, with no score
    stray = [_cell("x", "nominal", 1, tracker="stray")]
    last = standings(part + stray + full, tasks, conditions)[-1]
    assert (last["tracker"], last["cells"], last["score"], last["score_wilson_low"]) == ("stray", [], None, None)
    board = leaderboard({"suite": "s", "suite_hash": "h", "cells": stray + full, "machine": {"cpu": "cpu", "cores": 2},
                         "versions": {"formation-testbed": "0"}}, tasks, conditions)
    assert "| — | paper / stray | — | incomplete (0 of 2 cells) |" in board
