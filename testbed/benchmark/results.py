"""A benchmark's cells (one per task × condition × controller), merging results, the leaderboard.

A cell's numbers come from its trials' metrics (``testbed.metrics``):

* ``successes`` of ``draws``: trials that succeeded (``testbed.campaign.trial_success``: completed,
  payload not dropped and in its goal region); a trial that failed to run counts as a failure
  (``errors`` says how many did);
* ``wilson_low``, ``wilson_high``: the 95 % Wilson score interval of successes / draws;
* ``time_to_goal_mean``: mean simulated time of the successful trials, s (null: none succeeded);
* ``payload_error_mean``: mean distance of the payload's centre from its goal at the end, m, over
  the trials that had a payload (null: the task has none);
* ``min_separation``: the smallest distance between two robots' centres in any trial, m;
* ``safety_active_fraction``: mean over trials of the share of steps the safety filter changed a
  command (null: the task has no filter);
* ``end_reasons``: how many trials ended how (completed, payload_dropped, duration, ...).

The overall score of a controller is the mean of its cells' success rates over the suite's
task × condition cells, in per cent: every cell weighs the same whatever its draws, so every task
and every condition does too. Controllers are ranked by it, ties by the mean of the cells' Wilson
lower bounds; one that lacks a cell of the suite is listed, not ranked.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from testbed.campaign import trial_success, wilson_interval

FORMAT = 1
CELL_KEY = ("task", "condition", "coordinator", "tracker")


class BenchmarkError(ValueError):
    """Results that cannot be used together, or a directory the benchmark cannot use; ``str()`` is one line."""


def cell_of(key: tuple, rows: list[dict]) -> dict:
    """The cell of ``key`` (task, condition, coordinator, tracker) from its trials' sweep rows."""
    ok = [r for r in rows if r["status"] == "ok"]
    won = [r for r in ok if trial_success(r)]
    low, high = wilson_interval(len(won), len(rows))
    errors = [r.get("payload.final_position_error") for r in ok]
    separations = [r.get("min_robot_separation") for r in ok]
    safety = [r.get("safety_active_fraction") for r in ok]
    reasons: dict[str, int] = {}
    for r in rows:
        reason = r.get("end_reason") if r["status"] == "ok" else "error"
        reasons[reason] = reasons.get(reason, 0) + 1
    return {
        **dict(zip(CELL_KEY, key)),
        "draws": len(rows), "successes": len(won), "wilson_low": low, "wilson_high": high,
        "time_to_goal_mean": _mean([r["sim_time"] for r in won]),
        "payload_error_mean": _mean(errors),
        "min_separation": _min(separations),
        "safety_active_fraction": _mean(safety),
        "errors": len(rows) - len(ok),
        "end_reasons": dict(sorted(reasons.items())),
    }


def _finite(values) -> list[float]:
    return [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]


def _mean(values) -> float | None:
    values = _finite(values)
    return float(np.mean(values)) if values else None


def _min(values) -> float | None:
    values = _finite(values)
    return min(values) if values else None


def key_of(cell: dict) -> tuple:
    return tuple(cell[k] for k in CELL_KEY)


def read_results(path: str | Path) -> dict:
    """A benchmark's results.json (or the directory holding it)."""
    path = Path(path)
    path = path / "results.json" if path.is_dir() else path
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise BenchmarkError(f"{path}: cannot read a benchmark's results: {getattr(exc, 'strerror', None) or exc}") \
            from None
    if not isinstance(data, dict) or not isinstance(data.get("cells"), list) or "suite_hash" not in data:
        raise BenchmarkError(f"{path}: not a benchmark's results.json (no suite_hash and cells)")
    data["_source"] = str(path)
    return data


def merge(results: list[dict]) -> list[dict]:
    """The cells of several results of one suite, the later ones replacing the earlier ones'
    cells of the same key. Results of another suite_hash are refused (``BenchmarkError``, one line
    naming both hashes)."""
    if not results:
        return []
    first = results[0]
    cells: dict[tuple, dict] = {}
    for r in results:
        if r["suite_hash"] != first["suite_hash"]:
            raise BenchmarkError(f"cannot merge results of different suites: {_label(first)} has suite_hash "
                                 f"{first['suite_hash']}, {_label(r)} has suite_hash {r['suite_hash']}")
        for cell in r["cells"]:
            cells[key_of(cell)] = cell
    return list(cells.values())


def _label(results: dict) -> str:
    return f"{results.get('_source', 'this benchmark')} (suite {results.get('suite')})"


def pooled(cells: list[dict]) -> tuple[int, int, float, float]:
    """Successes and draws summed over cells, with the 95 % Wilson interval of the pooled rate."""
    k = sum(c["successes"] for c in cells)
    n = sum(c["draws"] for c in cells)
    low, high = wilson_interval(k, n)
    return k, n, low, high


def score(cells: list[dict]) -> tuple[float, float]:
    """(overall score, mean Wilson lower bound), both in per cent, over the given cells."""
    return (100.0 * float(np.mean([c["successes"] / c["draws"] for c in cells])),
            100.0 * float(np.mean([c["wilson_low"] for c in cells])))


def standings(cells: list[dict], tasks: list[str], conditions: list[str]) -> list[dict]:
    """One entry per controller: its cells, whether it has every cell of the suite, its score;
    ranked ones first (by score, then mean Wilson lower bound), then the incomplete."""
    by_controller: dict[tuple, list[dict]] = {}
    for cell in cells:
        by_controller.setdefault((cell["coordinator"], cell["tracker"]), []).append(cell)
    wanted = {(t, c) for t in tasks for c in conditions}
    out = []
    for (coordinator, tracker), own in by_controller.items():
        own = [c for c in own if (c["task"], c["condition"]) in wanted]
        complete = {(c["task"], c["condition"]) for c in own} == wanted
        overall, floor = score(own) if own else (None, None)
        out.append({"coordinator": coordinator, "tracker": tracker, "cells": own, "complete": complete,
                    "score": overall, "score_wilson_low": floor})
    out.sort(key=lambda s: (not s["complete"], -(s["score"] or 0.0), -(s["score_wilson_low"] or 0.0),
                            s["coordinator"], s["tracker"]))
    return out


def _rate(k: int, n: int, low: float, high: float) -> str:
    return f"{k}/{n} ({100 * k / n:.0f} %, {100 * low:.0f}–{100 * high:.0f})" if n else "—"


def _took(times: dict | None) -> str:
    if not times or times.get("elapsed_s_total") is None:
        return ""
    n = len(times.get("invocations") or [None])
    cpu = times.get("cpu_s_total")
    ran = list(dict.fromkeys(str(i.get("commit"))[:10] for i in times.get("invocations") or []
                             if i.get("trials_run") and i.get("commit")))
    return (f" Wall time {times['elapsed_s_total'] / 60:.1f} min" + (f" in {n} invocations" if n > 1 else "")
            + (f", CPU {cpu / 60:.1f} min" if cpu is not None else "") + f", workers {times.get('workers')}"
            + (f"; trials run by commit {', '.join(ran)}" if n > 1 and ran else "") + _load(times) + ".")


def _load(times: dict) -> str:
    """The machine's 1-minute load average at the start and end of the invocations that ran trials."""
    seen = [x for i in times.get("invocations") or [times] if i.get("trials_run")
            for x in (i.get("load_start"), i.get("load_end")) if isinstance(x, (int, float))]
    return f"; load average {min(seen):.1f}–{max(seen):.1f} (1 min, at the invocations' start and end)" if seen else ""


def _draws_note(results: dict) -> list[str]:
    """A line saying the cells' draws are not the suite's own (``--draws``), when they are not."""
    frozen = results.get("suite_draws") or {}
    other = sorted({c["draws"] for c in results["cells"] if c["condition"] in frozen
                    and c["draws"] != frozen[c["condition"]]})
    if not other:
        return []
    own = ", ".join(f"{name} {n}" for name, n in frozen.items())
    return ["", f"**{results['suite']} cells at {', '.join(map(str, other))} draw{'' if other == [1] else 's'} per cell, "
            f"not the frozen {results['suite']}'s ({own})**: each cell's first trials of the frozen suite (trial s "
            "is the same whatever the draws), so the suite_hash is the suite's, the intervals wider."]


def leaderboard(results: dict, tasks: list[str], conditions: list[str]) -> str:
    """leaderboard.md: one row per controller, success per condition (pooled over the tasks) with
    its 95 % Wilson interval, and the overall score; then success per task."""
    table = standings(results["cells"], tasks, conditions)
    m, v = results["machine"], results["versions"]
    draws = sorted({c["draws"] for c in results["cells"]})
    lines = [
        f"# Benchmark {results['suite']} — suite_hash {results['suite_hash']}",
        "",
        f"{len(tasks)} tasks × {len(conditions)} conditions; {', '.join(map(str, draws)) or 'no'} "
        f"draw{'' if draws == [1] else 's'} per cell; "
        f"formation-testbed {v.get('formation-testbed')}" + (f" ({v['commit'][:10]}{', modified' if v.get('dirty') else ''})"
                                                             if v.get("commit") else "")
        + f", {m['cpu']}, {m['cores']} cores." + _took(results.get("times")),
        *_draws_note(results),
        "",
        "Success per condition: successes/draws over the tasks (per cent, 95 % Wilson interval). Overall: the mean "
        "of the cells' success rates, per cent (docs/benchmark.md); in brackets the mean of their Wilson lower bounds.",
        "",
        "| rank | coordinator / tracker | " + " | ".join(conditions) + " | overall |",
        "|---|---|" + "---|" * len(conditions) + "---|",
    ]
    rank = 0
    for s in table:
        by_condition = [[c for c in s["cells"] if c["condition"] == name] for name in conditions]
        shown = [_rate(*pooled(cs)) if cs else "—" for cs in by_condition]
        if s["complete"]:
            rank += 1
            overall = f"**{s['score']:.1f}** ({s['score_wilson_low']:.1f})"
        else:
            overall = f"incomplete ({len(s['cells'])} of {len(tasks) * len(conditions)} cells)"
        lines.append(f"| {rank if s['complete'] else '—'} | {s['coordinator']} / {s['tracker']} | "
                     + " | ".join(shown) + f" | {overall} |")
    lines += ["", "Success per task, over the conditions:", "",
              "| coordinator / tracker | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
    for s in table:
        by_task = [[c for c in s["cells"] if c["task"] == name] for name in tasks]
        lines.append(f"| {s['coordinator']} / {s['tracker']} | "
                     + " | ".join(_rate(*pooled(cs)) if cs else "—" for cs in by_task) + " |")
    return "\n".join(lines) + "\n"
