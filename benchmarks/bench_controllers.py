"""Per-step cost of the paper's coordinator + tracker, and of the whole kinematic control loop.

Prints, for the complete graph (m = 10, 100, 1000) and the triangulated-grid neighbour graph
(about 6 neighbours, m = 10 … 10 000), both with ``normalize_weights=True``:

1. one coordinator + tracker step — ``reference`` + ``Tracker.command`` + ``advance`` (the Euler
   substeps of the gradient flow, one ``FormationConstraint.evaluate`` each) — at 30 Hz, from
   one fixed snapshot (every robot about 2 cm off its place in the formation, robots about 8 cm behind their references),
   so every repeat times the same work; the substeps per step and the cost per substep per
   edge show the O(m²) against O(|E|) growth;
2. one ``testbed.loop.Simulation.step`` with the ``KinematicWorld`` at m = 10 000, 30 Hz, split
   into its parts, and the real-time factor;
3. the same loop step for 3 and 5 robots (regular polygons): what is left is per-call overhead.

Every figure is the median (and the best) of ≥ 5 repeats. Configurations are separate worker processes asked
in turn, repeat by repeat (interleaved), because the machine is shared and noisy:

* ``default``: this checkout, the process as it comes;
* ``tuned``: the same code with ``OPENBLAS_NUM_THREADS=1`` (a threaded BLAS call waits for a
  helper thread, milliseconds on a busy machine; only the complete graph's dense path still
  calls BLAS) and ``MALLOC_TRIM_THRESHOLD_`` / ``MALLOC_MMAP_THRESHOLD_`` / ``MALLOC_TOP_PAD_``
  set, so freed temporaries stay in the heap instead of being faulted back in every step
  (about 200 page faults per 10 000-robot step otherwise);
* ``--baseline REV``: the code at git REV (``controllers/`` and ``testbed/{worlds,loop}.py``),
  tuned likewise, e.g. the commit before the fast paths.

Run:  python benchmarks/bench_controllers.py [--repeats 5] [--baseline REV] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONTROL_DT = 1 / 30
TUNED = {"OPENBLAS_NUM_THREADS": "1", "MALLOC_TRIM_THRESHOLD_": str(1 << 30),
         "MALLOC_MMAP_THRESHOLD_": str(1 << 25), "MALLOC_TOP_PAD_": str(1 << 26)}
# (graph, rows, cols): complete graphs on a rows × cols grid of offsets, and the grid graph itself
STEP_CASES = [("complete", 2, 5), ("complete", 10, 10), ("complete", 25, 40),
              ("grid", 2, 5), ("grid", 10, 10), ("grid", 25, 40), ("grid", 100, 100)]
LOOP_CASE = ("grid", 100, 100)
SMALL_LOOP_CASES = [("polygon", 1, 3), ("polygon", 1, 5)]   # regular polygons, side 1 m


# -- the worker: runs in its own process, with its own code and malloc settings -----------------


def _formation(C, graph: str, rows: int, cols: int):
    from controllers.formation import grid_edges, grid_offsets
    if graph == "polygon":
        return C.regular_polygon(rows * cols, 1.0)
    if graph == "complete":
        return C.from_offsets(grid_offsets(rows, cols, 1.0), normalize_weights=True)
    try:
        return C.grid(rows, cols, 1.0, normalize_weights=True)
    except TypeError:   # code from before grid() took normalize_weights
        return C.from_offsets(grid_offsets(rows, cols, 1.0), edges=grid_edges(rows, cols), normalize_weights=True)


class _StepCase:
    """A fixed snapshot; each timed step starts from it again (a fresh Coordinator, not timed)."""

    def __init__(self, graph, rows, cols):
        import numpy as np

        import controllers as C
        self.np, self.C = np, C
        rng = np.random.default_rng(0)
        self.formation = _formation(C, graph, rows, cols)
        m = self.formation.num_robots
        self.path = C.straight([0.0, 0.0], [1000.0, 0.0])
        self.offsets = self.formation.offsets + rng.normal(0.0, 0.02, (m, 2))   # spacing 1 m
        refs = self.offsets + self.path.position(10.0)
        lag = np.array([-0.08, 0.0]) + rng.normal(0.0, 0.02, (m, 2))
        heading = rng.normal(0.0, 0.1, m)
        self.pose = np.column_stack([refs + lag, heading])
        self.velocity = 0.2 * np.column_stack([np.cos(heading), np.sin(heading)])
        self.rho = np.hypot(*(self.pose[:, :2] - refs).T)
        self.tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05)
        self.edges = len(self.formation.live_edges)

    def run(self, steps: int) -> dict:
        np = self.np
        parts = {"reference": [], "tracker": [], "advance": [], "step": []}
        substeps = []
        for _ in range(steps):
            coord = self.C.Coordinator(self.formation, self.path, initial_offsets=self.offsets, s0=10.0)
            t0 = time.perf_counter()
            ref = coord.reference(self.rho)
            t1 = time.perf_counter()
            self.tracker.command(self.pose, self.velocity, ref.position, ref.velocity)
            t2 = time.perf_counter()
            coord.advance(self.rho, CONTROL_DT)
            t3 = time.perf_counter()
            for key, dt in (("reference", t1 - t0), ("tracker", t2 - t1), ("advance", t3 - t2), ("step", t3 - t0)):
                parts[key].append(dt)
            substeps.append(coord.substeps_last)
        out = {k: float(np.median(v)) for k, v in parts.items()}
        out["substeps"] = float(np.median(substeps))
        out["edges"] = self.edges
        return out


class _LoopCase:
    """Simulation.step with the KinematicWorld, running on (its state moves on step by step)."""

    def __init__(self, graph, rows, cols):
        import numpy as np

        import controllers as C
        from testbed.loop import Simulation
        from testbed.worlds import KinematicWorld
        self.np = np
        rng = np.random.default_rng(1)
        formation = _formation(C, graph, rows, cols)
        m = formation.num_robots
        path = C.straight([0.0, 0.0], [10000.0, 0.0])
        start = formation.offsets + rng.normal(0.0, 0.02, (m, 2))
        coord = C.Coordinator(formation, path, initial_offsets=start)
        pose = np.column_stack([coord.positions() + rng.normal(0.0, 0.05, (m, 2)), rng.normal(0.0, 0.1, m)])
        self.sim = Simulation(KinematicWorld(pose, CONTROL_DT), coord, C.Tracker(gamma=2.0, k=3.0, epsilon=0.05),
                              np.random.default_rng(0))
        for _ in range(30):   # past the start transient
            self.sim.step()

    def run(self, steps: int) -> dict:
        """Simulation.step's body, with a clock between the parts (the same calls, in order), and
        Simulation.step itself, alternately."""
        np, sim = self.np, self.sim
        world, coord, tracker = sim.world, sim.coordinator, sim.tracker
        names = ["sense", "rho", "reference", "tracker", "advance", "actuate", "world.advance"]
        parts = {k: [] for k in names + ["parts total", "Simulation.step", "rho by tracking_errors"]}
        substeps = []
        for _ in range(steps):
            t = [time.perf_counter()]
            truth = world.sense()
            measured = sim.sensing.measure(truth, sim.rng)
            world.payload_pose()
            t.append(time.perf_counter())
            offset = measured.position - coord.positions()
            rho = np.hypot(offset[:, 0], offset[:, 1])
            t.append(time.perf_counter())
            reference = coord.reference(rho, 0.0)
            t.append(time.perf_counter())
            command = tracker.command(measured.pose, measured.velocity, reference.position, reference.velocity)
            t.append(time.perf_counter())
            coord.advance(rho, sim.dt, 0.0)
            t.append(time.perf_counter())
            world.actuate(command.v, command.omega, coord.positions())
            t.append(time.perf_counter())
            world.advance()
            t.append(time.perf_counter())
            for k, a, b in zip(names, t, t[1:]):
                parts[k].append(b - a)
            parts["parts total"].append(t[-1] - t[0])
            substeps.append(coord.substeps_last)
            t0 = time.perf_counter()
            sim.step()
            parts["Simulation.step"].append(time.perf_counter() - t0)
            substeps.append(coord.substeps_last)
            if hasattr(coord, "tracking_errors"):
                t0 = time.perf_counter()
                coord.tracking_errors(measured.position)
                parts["rho by tracking_errors"].append(time.perf_counter() - t0)
            else:
                parts["rho by tracking_errors"].append(float("nan"))
        out = {k: float(np.median(v)) for k, v in parts.items()}
        out["substeps"] = float(np.median(substeps))
        return out


def worker() -> None:
    """Answer one JSON request per stdin line: {"kind": "step"|"loop", "case": [...], "steps": n}."""
    cases = {}
    for line in sys.stdin:
        request = json.loads(line)
        key = (request["kind"], *request["case"])
        if key not in cases:
            cases[key] = (_StepCase if request["kind"] == "step" else _LoopCase)(*request["case"])
        print(json.dumps(cases[key].run(request["steps"])), flush=True)


# -- the driver ---------------------------------------------------------------------------------


class _Worker:
    def __init__(self, name: str, code_root: Path, env: dict):
        self.name = name
        full_env = {**os.environ, **env, "PYTHONPATH": str(code_root)}
        self.proc = subprocess.Popen([sys.executable, "-c", "import bench_controllers as b; b.worker()"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=full_env,
                                     cwd=str(Path(__file__).parent))

    def ask(self, kind: str, case, steps: int) -> dict:
        self.proc.stdin.write(json.dumps({"kind": kind, "case": list(case), "steps": steps}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker {self.name} died")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def _baseline_tree(rev: str, into: Path) -> Path:
    files = ["controllers", "testbed/__init__.py", "testbed/worlds.py", "testbed/loop.py"]
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, *files], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def _summary(results: list[dict]) -> tuple[dict, dict]:
    """(median, best) over repeats of every figure."""
    import statistics
    keys = results[0]
    return ({k: statistics.median(r[k] for r in results) for k in keys},
            {k: min(r[k] for r in results) for k in keys})


def _loadavg() -> str:
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "?"


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="repeats per figure (median and best), ≥ 5")
    parser.add_argument("--baseline", metavar="REV", help="also time the code at this git revision")
    parser.add_argument("--quick", action="store_true", help="skip the 1000-robot complete graph")
    args = parser.parse_args(argv)
    repeats = max(5, args.repeats)

    tmp = tempfile.TemporaryDirectory()
    workers = [_Worker("default", ROOT, {}), _Worker("tuned", ROOT, TUNED)]
    if args.baseline:
        workers.append(_Worker(f"{args.baseline} (tuned)", _baseline_tree(args.baseline, Path(tmp.name)), TUNED))
    import numpy
    print(f"{_cpu()}, {os.cpu_count()} cores (nproc), Python {platform.python_version()}, numpy {numpy.__version__}; "
          f"control step {CONTROL_DT * 1e3:.1f} ms (30 Hz); {repeats} interleaved repeats; "
          f"load average (1 min) {_loadavg()}\n")
    try:
        print("1. coordinator + tracker step (reference + Tracker.command + advance): median (best) ms, substeps")
        print(f"{'graph':9s} {'m':>6s} {'|E|':>7s}" + "".join(f"{w.name:>32s}" for w in workers)
              + "   µs/(substep·edge)")
        parts_rows = []
        for graph, rows, cols in STEP_CASES:
            m = rows * cols
            if args.quick and graph == "complete" and m > 100:
                continue
            steps = 1 if graph == "complete" and m > 100 else 5
            results = {w.name: [] for w in workers}
            for _ in range(repeats):
                for w in workers:
                    results[w.name].append(w.ask("step", (graph, rows, cols), steps))
            summary = {name: _summary(r) for name, r in results.items()}
            cells = "".join(f"{med['step'] * 1e3:13.3f} ({best['step'] * 1e3:8.3f}) {med['substeps']:4.0f} ss"
                            for med, best in summary.values())
            med, best = summary["tuned"]
            per_edge = best["advance"] / max(med["substeps"], 1) / max(med["edges"], 1) * 1e6
            print(f"{graph:9s} {m:6d} {int(med['edges']):7d}{cells}   {per_edge:10.4f}", flush=True)
            parts_rows.append((graph, m, summary))
        print("\n   the parts, median ms: reference / tracker / advance")
        for graph, m, summary in parts_rows:
            print(f"{graph:9s} {m:6d}        " + "".join(
                f"{med['reference'] * 1e3:10.3f} /{med['tracker'] * 1e3:7.3f} /{med['advance'] * 1e3:9.3f}"
                for med, _ in summary.values()))

        graph, rows, cols = LOOP_CASE
        print(f"\n2. Simulation.step, KinematicWorld, {graph} graph m = {rows * cols}, 30 Hz: median (best) ms")
        results = {w.name: [] for w in workers}
        for _ in range(repeats):
            for w in workers:
                results[w.name].append(w.ask("loop", LOOP_CASE, 10))
        summary = {name: _summary(r) for name, r in results.items()}
        keys = [k for k in next(iter(summary.values()))[0] if k != "substeps"]
        print(f"{'part':22s}" + "".join(f"{name:>28s}" for name in summary))
        for k in keys:
            print(f"{k:22s}" + "".join(f"{med[k] * 1e3:16.3f} ({best[k] * 1e3:8.3f})" for med, best in summary.values()))
        print(f"{'substeps':22s}" + "".join(f"{med['substeps']:28.0f}" for med, _ in summary.values()))
        print(f"{'real-time factor':22s}" + "".join(
            f"{CONTROL_DT / med['Simulation.step']:15.1f}× ({CONTROL_DT / best['Simulation.step']:6.1f}×)"
            for med, best in summary.values()))

        print("\n3. Simulation.step, KinematicWorld, small formations (regular polygons), 30 Hz: median (best) µs")
        print(f"{'m':>4s}" + "".join(f"{w.name:>28s}" for w in workers))
        for case in SMALL_LOOP_CASES:
            results = {w.name: [] for w in workers}
            for _ in range(repeats):
                for w in workers:
                    results[w.name].append(w.ask("loop", case, 200))
            summary = {name: _summary(r) for name, r in results.items()}
            print(f"{case[1] * case[2]:4d}" + "".join(
                f"{med['Simulation.step'] * 1e6:16.1f} ({best['Simulation.step'] * 1e6:8.1f})"
                for med, best in summary.values()))
        print(f"\nload average (1 min) at the end: {_loadavg()}")
    finally:
        for w in workers:
            w.close()
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
