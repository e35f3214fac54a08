"""The leaderboard's header says what ran it: the package version and commit (marked when the tree
was modified), the machine, the draws per cell, and the times of one run or of several invocations
into one directory (their wall and CPU time summed, the commits that ran trials, the load range of
the invocations that ran trials). results.json written by hand, so each line's expected text is
known; benchmarks/leaderboard/ (test_committed_leaderboard.py) checks the several-invocations form
on a real board."""

from testbed.benchmark.results import leaderboard
from testbed.campaign import wilson_interval

TASKS, CONDITIONS = ["t"], ["nominal"]


def _results(times=None, versions=None, draws=1):
    low, high = wilson_interval(1, draws)
    cell = {"task": "t", "condition": "nominal", "coordinator": "paper", "tracker": "paper", "draws": draws,
            "successes": 1, "wilson_low": low, "wilson_high": high}
    out = {"suite": "s", "suite_hash": "0123456789abcdef", "cells": [cell], "machine": {"cpu": "cpu", "cores": 2},
           "versions": versions or {"formation-testbed": "0.1"}}
    if times is not None:
        out["times"] = times
    return out


def _header(results) -> str:
    return leaderboard(results, TASKS, CONDITIONS).splitlines()[2]


def test_one_run_says_its_wall_time_workers_and_load_without_counting_invocations():
    times = {"elapsed_s_total": 90.0, "cpu_s_total": 30.0, "workers": 2, "trials_run": 4, "load_start": 1.5,
             "load_end": 2.25, "commit": "abcdef1234567890"}
    assert _header(_results(times)) == (
        "1 tasks × 1 conditions; 1 draw per cell; formation-testbed 0.1, cpu, 2 cores. Wall time 1.5 min, "
        "CPU 0.5 min, workers 2; load average 1.5–2.2 (1 min, at the invocations' start and end).")


def test_several_invocations_are_counted_with_the_commits_and_the_load_of_those_that_ran_trials():
    invocations = [{"trials_run": 3, "commit": "aaaaaaaaaaaaaaaa", "load_start": 4.0, "load_end": 9.0},
                   {"trials_run": 0, "commit": "bbbbbbbbbbbbbbbb", "load_start": 30.0, "load_end": 0.1},   # resumed, ran nothing
                   {"trials_run": 2, "commit": "aaaaaaaaaaaaaaaa", "load_start": None},   # no load read: left out
                   {"trials_run": 1, "commit": "cccccccccccccccc", "load_end": 6.0}]
    times = {"elapsed_s_total": 600.0, "workers": 1, "invocations": invocations}
    assert _header(_results(times, draws=2)).endswith(
        "2 draws per cell; formation-testbed 0.1, cpu, 2 cores. Wall time 10.0 min in 4 invocations, workers 1; "
        "trials run by commit aaaaaaaaaa, cccccccccc; load average 4.0–9.0 (1 min, at the invocations' start and end).")


def test_the_commits_are_named_only_when_more_than_one_invocation_ran():
    one = {"trials_run": 3, "commit": "aaaaaaaaaaaaaaaa"}
    alone = _header(_results({"elapsed_s_total": 60.0, "workers": 1, "invocations": [one]}))
    assert alone.endswith("Wall time 1.0 min, workers 1.")   # its commit is the version's, said already
    two = _header(_results({"elapsed_s_total": 60.0, "workers": 1,
                            "invocations": [one, {"trials_run": 1, "commit": "cccccccccccccccc"}]}))
    assert two.endswith("Wall time 1.0 min in 2 invocations, workers 1; trials run by commit aaaaaaaaaa, cccccccccc.")


def test_no_times_or_no_load_say_nothing_of_them_and_a_modified_tree_is_marked():
    plain = _header(_results(versions={"formation-testbed": "0.1", "commit": "abcdef1234567890", "dirty": True}))
    assert plain == "1 tasks × 1 conditions; 1 draw per cell; formation-testbed 0.1 (abcdef1234, modified), cpu, 2 cores."
    assert _header(_results({"elapsed_s_total": None})).endswith("2 cores.")
    clean = _header(_results({"elapsed_s_total": 60.0, "workers": 2},
                             versions={"formation-testbed": "0.1", "commit": "abcdef1234567890", "dirty": False}))
    assert clean.endswith("(abcdef1234), cpu, 2 cores. Wall time 1.0 min, workers 2.")


def test_the_draws_note_counts_only_the_frozen_suites_conditions():
    results = _results(draws=2)
    results["suite_draws"] = {"other": 5}   # the cells' condition is not among the frozen ones: no note
    assert "not the frozen" not in leaderboard(results, TASKS, CONDITIONS)
    results["suite_draws"] = {"nominal": 2}
    assert "not the frozen" not in leaderboard(results, TASKS, CONDITIONS)
    results["suite_draws"] = {"nominal": 5}
    board = leaderboard(results, TASKS, CONDITIONS)
    assert "**s cells at 2 draws per cell, not the frozen s's (nominal 5)**" in board
    results = _results(draws=1)
    results["suite_draws"] = {"nominal": 5}
    assert "**s cells at 1 draw per cell, not the frozen s's (nominal 5)**" in leaderboard(results, TASKS, CONDITIONS)
