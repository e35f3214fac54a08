"""Gain study: how the tracking error falls as the tracker gain γ rises (Theorem III.1).

Runs one scenario for each γ, headless, and saves the mean and max tracking error against γ
as a plot and a CSV. Copy it and change SCENARIO / GAMMAS / the metric to study something else.

    python examples/gain_study.py                       # carry_triangle on the kinematic backend
    python examples/gain_study.py --backend pybullet --out gain_study
"""

import argparse
import csv
from pathlib import Path

from matplotlib.figure import Figure

from testbed import load_scenario, run

SCENARIO = "carry_triangle"
GAMMAS = [1.0, 2.0, 4.0, 8.0]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=SCENARIO)
    parser.add_argument("--backend", default="kinematic", choices=["kinematic", "pybullet", "ideal"])
    parser.add_argument("--gammas", type=float, nargs="+", default=GAMMAS)
    parser.add_argument("--duration", type=float, help="override the scenario's duration, s")
    parser.add_argument("--out", type=Path, default=Path("gain_study"))
    args = parser.parse_args(argv)

    rows = []
    for gamma in args.gammas:
        overrides = {"tracker.gamma": gamma, "recorder.video": False}
        if args.duration:
            overrides["duration"] = args.duration
        result = run(scenario=load_scenario(args.scenario, overrides, backend=args.backend))
        m = result.metrics
        rows.append({"gamma": gamma, "tracking_error_mean": m["tracking_error_mean"],
                     "tracking_error_max": m["tracking_error_max"], "completed": m["completed"]})
        print(f"gamma={gamma:g}: mean rho {m['tracking_error_mean']:.4f} m, max {m['tracking_error_max']:.4f} m")

    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "gain_study.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    fig = Figure(figsize=(6, 4), dpi=120)
    ax = fig.add_subplot()
    gammas = [r["gamma"] for r in rows]
    ax.loglog(gammas, [r["tracking_error_mean"] for r in rows], "o-", label="mean ρ")
    ax.loglog(gammas, [r["tracking_error_max"] for r in rows], "s--", label="max ρ")
    ax.set_xlabel("γ (1/s)")
    ax.set_ylabel("tracking error (m)")
    ax.set_title(f"{args.scenario} ({args.backend}): tracking error against γ")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "gain_study.png")
    print(f"wrote {args.out / 'gain_study.png'} and {args.out / 'gain_study.csv'}")
    return rows


if __name__ == "__main__":
    main()
