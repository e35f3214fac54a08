"""The sweep's comparison table and the sweep and campaign plots' axes: categories not joined,
units on the axes, the 95 % line named."""

from __future__ import annotations

import subprocess
import sys

import pytest

from testbed.campaign import summary_table, sweep_figure
from testbed.recording import plots
from testbed.sweep.run import field_unit, plot_metric
from testbed.sweep.table import comparison, markdown, text


def _row(tracker, seed, **metrics):
    return {"id": f"{tracker}-{seed}", "tracker.type": tracker, "seed": seed, "status": "ok", "error": None,
            "completed": True, "end_reason": "completed", **metrics}


ROWS = [_row("paper", 0, sim_time=10.0, tracking_error_mean=0.01, tracking_error_max=0.05),
        _row("paper", 1, sim_time=12.0, tracking_error_mean=0.03, tracking_error_max=0.07),
        _row("kanayama", 0, sim_time=20.0, tracking_error_mean=0.02, tracking_error_max=0.09),
        {**_row("kanayama", 1), "completed": False, "end_reason": "timeout", "sim_time": 60.0,
         "tracking_error_mean": 0.04, "tracking_error_max": 0.2}]


def test_one_line_per_grid_combination_with_its_seeds_combined():
    """Two trackers × two seeds: two lines; completed as a count; the mean and range over seeds;
    the time to goal only over the runs that reached it; no value gives "—"."""
    head, lines = comparison(ROWS, ["tracker.type"])
    assert head[:3] == ["tracker.type", "runs ok", "completed"]
    paper, kanayama = lines
    column = {h: i for i, h in enumerate(head)}
    assert paper[0] == "paper" and kanayama[0] == "kanayama"
    assert paper[column["completed"]] == "2/2" and kanayama[column["completed"]] == "1/2"
    assert paper[column["time to goal (s)"]] == "11.0 (10.0–12.0)"
    assert kanayama[column["time to goal (s)"]] == "20.0"          # the timed-out run has no time to goal
    assert paper[column["mean ρ (m)"]] == "0.0200 (0.0100–0.0300)"
    assert paper[column["payload error (m)"]] == "—"


def test_a_combination_whose_runs_all_failed_says_why():
    rows = [{"id": "x", "tracker.type": "bad", "seed": 0, "status": "failed", "error": "tracker: no such type"}]
    _, lines = comparison(rows, ["tracker.type"])
    assert lines[0][:2] == ["bad", "tracker: no such type"]


def test_text_aligns_columns_and_transposes_what_would_not_fit():
    head, lines = comparison(ROWS, ["tracker.type"])
    wide = text(head, lines).splitlines()
    assert len(wide) == 4 and len({line.index("completed") for line in wide[:1]}) == 1
    starts = [line.index("2/2") if "2/2" in line else line.index("1/2") for line in wide[2:]]
    assert len(set(starts)) == 1                                     # one column, one start
    narrow = text(head, lines, width=60)
    assert all(len(line) <= 60 for line in narrow.splitlines())
    assert narrow.count("tracker.type") == 2                         # a block per combination
    assert markdown(head, lines).splitlines()[1].count("---|") == len(head)


def _captured_figure(monkeypatch):
    figures = []
    monkeypatch.setattr(plots, "write_figure", lambda fig, path, size_px=None: figures.append(fig) or path)
    return figures


def test_sweep_plot_of_a_categorical_parameter_draws_no_line_between_categories(monkeypatch, tmp_path):
    """tracker.type: markers with min–max bars, no segment joining two trackers; the metric's
    unit on the y axis."""
    figures = _captured_figure(monkeypatch)
    plot_metric(ROWS, "tracking_error_max", "tracker.type", ["tracker.type"], tmp_path / "p.png")
    ax = figures[0].axes[0]
    joined = [line for line in ax.get_lines() if len(line.get_xdata()) > 1 and line.get_linestyle() not in ("None", "")]
    assert not joined
    assert ax.get_ylabel() == "tracking_error_max (m)"


def test_sweep_plot_of_a_numeric_field_carries_its_unit(monkeypatch, tmp_path):
    rows = [{**r, "communication.delay": d} for r, d in zip(ROWS, (0.0, 0.1, 0.0, 0.1))]
    figures = _captured_figure(monkeypatch)
    plot_metric(rows, "sim_time", "communication.delay", ["communication.delay"], tmp_path / "p.png")
    ax = figures[0].axes[0]
    assert ax.get_xlabel() == "communication.delay (s)" and ax.get_ylabel() == "sim_time (s)"
    assert field_unit("fault_set.push.force") == "N"


def _summary(delay, successes):
    return {"scenario": "carry_triangle", "fault_set": "standard", "extra": {"communication.delay": delay},
            "draws": 10, "successes": successes, "success_rate": successes / 10, "wilson_95": (0.5, 0.99),
            "time_to_goal_mean": 60.0, "time_to_goal_max": 61.0, "payload_error_mean": 0.1,
            "payload_error_max": 0.2, "failures": [{"seed": 1, "why": "dropped", "broken_by": ["stall r1"]}]}


def test_campaign_plot_names_its_95_percent_line_and_the_delay_unit():
    ax = sweep_figure([_summary(0.0, 9), _summary(0.2, 7)], "communication.delay").axes[0]
    assert ax.get_xlabel() == "communication.delay (s)"
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "95 % success" in legend
    dashed = [line for line in ax.get_lines() if line.get_label() == "95 % success"]
    assert dashed and set(dashed[0].get_ydata()) == {95}


def test_campaign_summary_table_has_a_line_per_campaign():
    table = summary_table([_summary(0.0, 9), _summary(0.2, 7)]).splitlines()
    assert len(table) == 4
    assert "communication.delay=0.0" in table[2] and "9/10 (90 %)" in table[2]
    assert "communication.delay=0.2" in table[3] and table[3].rstrip(" |").endswith("1")


@pytest.mark.slow
def test_the_sweep_command_prints_the_table_and_writes_table_md(tmp_path):
    """Two tracker types, one seed each, short kinematic runs: the table closes the output, a
    line per type under one heading line, and table.md holds the same lines as Markdown."""
    out = tmp_path / "sw"
    proc = subprocess.run([sys.executable, "-m", "testbed", "sweep", "carry_triangle", "--backend", "kinematic",
                           "--grid", "tracker.type=paper,kanayama", "--set", "duration=2", "--workers", "1",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.rstrip().splitlines()
    assert lines[-4].split()[:3] == ["tracker.type", "completed", "time"]
    assert [line.split()[0] for line in lines[-2:]] == ["paper", "kanayama"]
    table = (out / "table.md").read_text().splitlines()
    assert len(table) == 4 and table[2].startswith("| paper |") and table[3].startswith("| kanayama |")
