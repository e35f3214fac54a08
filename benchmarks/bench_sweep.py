"""Sweep throughput: runs per minute with 1 and 2 workers, kinematic and pybullet backends.

The same small sweep (carry_triangle, tracker.gamma × seeds, no video, no per-run plots) is
run for every configuration, the configurations interleaved trial by trial so that a machine
busy with something else slows them alike; each figure is the median over the trials. Each
sweep is timed whole, from ``sweep()`` to its return — worker start-up (spawn, imports) and
writing the run directories and the table included — into a fresh directory.

Printed per configuration: the sweep's wall time, runs per minute, the speed-up over one
worker, and the mean wall time of one run inside a worker (the runner's own ``wall_time``),
which shows what the pool costs on top of the runs.

Run:  python benchmarks/bench_sweep.py [--trials 3] [--duration 10] [--seeds 3] [--ray]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from testbed.sweep import sweep

GRID = {"tracker.gamma": [1.0, 2.0, 4.0]}


def one(backend: str, workers: int, args, root: Path, ray: bool = False) -> tuple[float, float, int]:
    out = Path(tempfile.mkdtemp(dir=root))
    start = time.perf_counter()
    result = sweep("carry_triangle", grid=GRID, seeds=args.seeds, out=out / "s", workers=workers, ray=ray or None,
                   backend=backend, overrides={"duration": args.duration})
    wall = time.perf_counter() - start
    assert not result.failed, result.failed
    run_walls = [row["wall_time"] for row in result.rows]
    return wall, statistics.mean(run_walls), len(result.rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--ray", action="store_true", help="also a local Ray instance (needs the [ray] extra)")
    args = parser.parse_args()

    configs = [(backend, workers, False) for backend in ("kinematic", "pybullet") for workers in (1, 2)]
    if args.ray:
        configs += [(backend, 2, True) for backend in ("kinematic", "pybullet")]
    walls: dict = {c: [] for c in configs}
    per_run: dict = {c: [] for c in configs}
    runs = 0
    with tempfile.TemporaryDirectory() as tmp:
        for trial in range(args.trials):
            order = configs if trial % 2 == 0 else configs[::-1]
            for config in order:
                wall, run_wall, runs = one(*config[:2], args, Path(tmp), ray=config[2])
                walls[config].append(wall)
                per_run[config].append(run_wall)

    print(f"carry_triangle, {runs} runs ({len(GRID['tracker.gamma'])} gamma × {args.seeds} seeds), "
          f"{args.duration:g} s simulated each, median of {args.trials} trials")
    print(f"{'backend':10s} {'pool':6s} {'workers':>7s} {'sweep s':>8s} {'runs/min':>9s} {'speed-up':>9s} "
          f"{'one run s':>10s}")
    for backend, workers, ray in configs:
        wall = statistics.median(walls[(backend, workers, ray)])
        base = statistics.median(walls[(backend, 1, False)])
        print(f"{backend:10s} {'ray' if ray else 'local':6s} {workers:7d} {wall:8.2f} {runs / wall * 60:9.1f} "
              f"{base / wall:8.2f}× {statistics.median(per_run[(backend, workers, ray)]):10.3f}")


if __name__ == "__main__":
    main()
