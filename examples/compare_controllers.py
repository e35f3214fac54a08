"""Compare controllers on the same scenarios, physics and metrics: the README's comparison table.

For each scenario, one sweep over the coordinator and tracker types (the same as
``formation-testbed sweep carry_triangle --grid coordinator.type=paper,leader_follower --grid
tracker.type=paper,kanayama,proportional``), each type at its defaults; the rows are collected
into one Markdown table (compare.md) and a CSV (compare.csv). A type switched in by the grid
starts from its own defaults: the scenario's gains for the paper's laws (push_turn's c0 = 0.12 m/s,
say) do not carry over to another type.

    python examples/compare_controllers.py                  # the README table (a few minutes)
    python examples/compare_controllers.py --scenarios paper_fig2 --trackers paper kanayama
"""

import argparse
import csv
from pathlib import Path

from testbed.sweep import sweep
from testbed.sweep.table import COLUMNS, cell  # the columns `formation-testbed sweep` prints

SCENARIOS = ["carry_triangle", "carry_square_obstacles", "push_turn", "paper_fig2"]
COORDINATORS = ["paper", "leader_follower"]
TRACKERS = ["paper", "kanayama", "proportional"]


def table(rows: list[dict]) -> str:
    head = ["scenario", "coordinator", "tracker", *(h for h, _, _ in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        if row["status"] != "ok":
            cells = [row["error"] or "failed"] + [""] * (len(COLUMNS) - 1)
        else:
            cells = [cell(row, key, fmt) for _, key, fmt in COLUMNS]
        lines.append("| " + " | ".join([row["scenario"], row["coordinator.type"], row["tracker.type"], *cells]) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=SCENARIOS)
    parser.add_argument("--coordinators", nargs="+", default=COORDINATORS)
    parser.add_argument("--trackers", nargs="+", default=TRACKERS)
    parser.add_argument("--backend", help="override every scenario's backend")
    parser.add_argument("--duration", type=float, help="override every scenario's duration, s")
    parser.add_argument("--workers", type=int, help="parallel runs (default: one per core)")
    parser.add_argument("--out", type=Path, default=Path("compare_controllers"))
    args = parser.parse_args(argv)

    rows = []
    for name in args.scenarios:
        result = sweep(name, grid={"coordinator.type": args.coordinators, "tracker.type": args.trackers},
                       overrides={"duration": args.duration} if args.duration else None, backend=args.backend,
                       out=args.out / name, workers=args.workers)
        rows += [{**row, "scenario": name} for row in result.rows]
    text = table(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compare.md").write_text(text)
    keys = ["scenario", "coordinator.type", "tracker.type", "status", "error", "end_reason",
            *(key for _, key, _ in COLUMNS)]
    with open(args.out / "compare.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    print(text, end="")
    print(f"wrote {args.out / 'compare.md'} and {args.out / 'compare.csv'}")
    return rows


if __name__ == "__main__":
    main()
