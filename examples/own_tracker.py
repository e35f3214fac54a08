"""Bring your own tracker: a lab's module, named in YAML, run with video and metrics, swept against the paper's.

The tracker lives in ``examples/my_lab/trackers.py`` — outside the testbed, importable from
sys.path like any installed package — and the scenario ``examples/own_tracker.yaml`` names it in
its tagged section ``tracker: {type: "my_lab.trackers:make", gain: 1.5}``. Nothing in testbed/
changes. From the shell, the same::

    PYTHONPATH=examples formation-testbed run examples/own_tracker.yaml --set tracker.gain=2
    PYTHONPATH=examples formation-testbed sweep examples/own_tracker.yaml --grid tracker.type=paper,my_lab.trackers:make

    python examples/own_tracker.py                        # kinematic; --backend pybullet for physics
"""

import argparse
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# my_lab on the import path, for this process and for the sweep's worker processes
sys.path.insert(0, str(HERE))
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH")) if p)

from testbed import load_scenario, run  # noqa: E402  (after the path is set)
from testbed.sweep import sweep  # noqa: E402

SCENARIO = HERE / "own_tracker.yaml"
OWN = "my_lab.trackers:make"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="kinematic", choices=["kinematic", "pybullet", "ideal"])
    parser.add_argument("--duration", type=float, help="override the scenario's duration, s")
    parser.add_argument("--gain", type=float, default=1.5, help="the own tracker's gain K, 1/s")
    parser.add_argument("--out", type=Path, default=Path("own_tracker"))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="any other scenario override, e.g. recorder.speed=4 (repeatable)")
    args = parser.parse_args(argv)
    common = ([f"duration={args.duration}"] if args.duration else []) + args.set

    # one run of the own tracker: video, plots, log and metrics.json in out/run
    scenario = load_scenario(SCENARIO, [f"tracker.gain={args.gain}", *common], backend=args.backend)
    result = run(scenario=scenario, out=args.out / "run")
    m = result.metrics
    print(f"{OWN} (gain {args.gain:g}): {m['end_reason']} at {m['sim_time']:.1f} s, "
          f"mean ρ {m['tracking_error_mean']:.4f} m, max ρ {m['tracking_error_max']:.4f} m; files in {result.directory}")

    # the same scenario with the paper's tracker and with the own one, side by side (a type the
    # grid switches in starts from its own defaults: the own tracker's gain is its default here)
    table = sweep(SCENARIO, grid={"tracker.type": ["paper", OWN]}, overrides=common, backend=args.backend,
                  out=args.out / "sweep", workers=1)
    for row in table.rows:
        print(f"  {row['tracker.type']:22s} {row['status']:6s} completed={row.get('completed')} "
              f"mean ρ {row.get('tracking_error_mean')} m, max ρ {row.get('tracking_error_max')} m")
    print(f"table: {table.directory / 'results.csv'}")
    return result, table


if __name__ == "__main__":
    main()
