"""The benchmark's figures: success per task × condition for each controller, with the Wilson intervals."""

from __future__ import annotations

import re
from pathlib import Path

from testbed.files import atomic_file

SIZE_PX = (1400, 700)


def plot_name(coordinator: str, tracker: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "-", f"success_{coordinator}_{tracker}") + ".png"


def plot_controller(cells: list[dict], tasks: list[str], conditions: list[str], title: str, path: Path) -> Path:
    """One PNG: per task a group of points, one per condition, at the success rate (per cent)
    with its 95 % Wilson interval as the error bar; a missing cell is left out."""
    from testbed.recording.plots import new_figure, write_figure

    fig, axes = new_figure(SIZE_PX)
    ax = axes[0, 0]
    by_key = {(c["task"], c["condition"]): c for c in cells}
    width = 0.8 / max(len(conditions), 1)
    for j, condition in enumerate(conditions):
        xs, ys, below, above = [], [], [], []
        for i, task in enumerate(tasks):
            cell = by_key.get((task, condition))
            if cell is None:
                continue
            rate = 100.0 * cell["successes"] / cell["draws"]
            xs.append(i - 0.4 + width * (j + 0.5))
            ys.append(rate)
            below.append(rate - 100.0 * cell["wilson_low"])
            above.append(100.0 * cell["wilson_high"] - rate)
        ax.errorbar(xs, ys, yerr=[below, above], fmt="o", capsize=3, label=condition)
    ax.set_xticks(range(len(tasks)), tasks, rotation=20, ha="right")
    ax.set_xlim(-0.6, len(tasks) - 0.4)
    ax.set_ylim(-3, 103)
    ax.set_ylabel("success, % (95 % Wilson interval)")
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(title="condition", fontsize="small", loc="lower left")
    path = Path(path)
    with atomic_file(path) as fh:
        write_figure(fig, fh, SIZE_PX)
    return path
