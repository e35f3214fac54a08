"""What run.mcap costs while the run goes, and how long an export of a finished run takes.

    python -m benchmarks --only mcap_recorder export

Recorder: the 100-robot kinematic grid of the scaling benchmarks, logging to a directory with
checkpoints every ``checkpoint_s`` of wall time, run twice in one process, without and with
``testbed.interop.mcap.McapRecorder`` after its logger, the two stepped in turn in blocks of two
of the recorder's flushes (174 steps at 100 robots), the order swapped every pair, 30 pairs in
each of 4 rounds of fresh runs (``recorder_cost``). The machine's load changes by seconds and
minutes; blocks this short see the same load, and the median of the per-pair ratios (with their
quartiles; the ratio of the totals beside it) is what a burst of other load moves least. Three
figures: the loop's wall time (steps and observers, what the run takes), CPU time of both
processes (the loop's and the writer's, read from /proc/PID/schedstat around each block: what the
recorder costs the machine, wherever its work runs), and the loop's process alone (the wall
time's extra when the writer has a core of its own). The recording run starts a flush less one
step ahead, so that each of its blocks begins with a hand-over and ends a flush less one step
after its last: the writer works beside the block as beside a continuous run; what it spends
during the other run's blocks (spill-over) is given. The writer's start (an interpreter and its
imports, before the first step) and the end (the last append and the summary) are given apart.
Both logs must be equal.

Export: the default scenario (carry_triangle, PyBullet, 90 s) run once without video, then
``testbed.interop.export.export`` to MCAP and to Rerun, best of a few repeats in this process
(imports done), and the CLI as a fresh process, whose time includes the interpreter's start and
the imports.
"""

from __future__ import annotations

import hashlib
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from testbed import build
from testbed.log import Logger
from testbed.loop import Outcome, Simulation
from testbed.realism.estimators import Sensing


def _sim(setup):
    scenario = setup.scenario
    world = build.make_world(setup)
    return Simulation(world, setup.coordinator, setup.tracker, np.random.default_rng(scenario.seed),
                      Sensing(scenario.sensing.position_noise, scenario.sensing.heading_noise))


def _digest(path: Path) -> str:
    digest = hashlib.sha256()
    with np.load(path) as log:
        for key in log.files:
            digest.update(key.encode() + log[key].tobytes())
    return digest.hexdigest()


def _cpu_ns(pid: int | None) -> int | None:
    """A process's CPU time so far, ns (Linux's /proc/PID/schedstat; None elsewhere)."""
    try:
        with open(f"/proc/{pid}/schedstat") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, TypeError):
        return None


def recorder_cost(data: dict, *, rounds: int = 4, pairs: int = 30, flushes: int = 2, checkpoint_s: float = 1.0) -> dict:
    """``rounds`` times, two fresh runs of ``data`` in this process, one with ``McapRecorder``
    after its logger, stepped in turn ``flushes`` of the recorder's flushes at a time, ``pairs``
    blocks each (the order swapped every pair): each block's wall time, the loop's CPU time (this
    process) and the writer's (its process, from /proc/PID/schedstat), and per pair the ratios of
    the recording run's block to the other's.

    The recording run starts ``flush_steps - 1`` steps ahead (both logs end on the same rows), so
    each of its blocks begins with a hand-over and ends ``flush_steps - 1`` steps after its last:
    the writer works beside that block as it does beside a continuous run, and is done before the
    other run's block when it keeps up (what it spent during the other run's blocks is given)."""
    blocks = {False: [], True: []}   # (wall s, loop CPU s, writer CPU s) per block
    writer_s = start_s = end_s = 0.0
    for _ in range(rounds):
        one = _round(data, pairs, flushes, checkpoint_s)
        for mcap in (False, True):
            blocks[mcap] += one["blocks"][mcap]
        writer_s += one["writer_s"]
        start_s, end_s = max(start_s, one["start_s"]), max(end_s, one["end_s"])
    plain, mcap = np.array(blocks[False]), np.array(blocks[True])
    steps = rounds * pairs * one["block"]
    return {"wall": mcap[:, 0] / plain[:, 0], "cpu": (mcap[:, 1] + mcap[:, 2]) / plain[:, 1],
            "loop_cpu": mcap[:, 1] / plain[:, 1],
            "totals": {"wall": mcap[:, 0].sum() / plain[:, 0].sum(),
                       "cpu": (mcap[:, 1].sum() + writer_s) / plain[:, 1].sum(),
                       "loop_cpu": mcap[:, 1].sum() / plain[:, 1].sum()},
            "plain_step_s": plain[:, 0].sum() / steps, "mcap_step_s": mcap[:, 0].sum() / steps,
            "plain_cpu_step_s": plain[:, 1].sum() / steps, "loop_cpu_step_s": mcap[:, 1].sum() / steps,
            "writer_cpu_step_s": writer_s / steps, "spilled_cpu_s": float(np.nansum(plain[:, 2])),
            "pairs": rounds * pairs, "rounds": rounds, "block": one["block"], "flush_steps": one["flush_steps"],
            "bytes_per_step": one["bytes"] / one["steps"], "start_s": start_s, "end_s": end_s}


def _round(data: dict, pairs: int, flushes: int, checkpoint_s: float) -> dict:
    from testbed.interop.mcap import McapRecorder
    from testbed.scenario import scenario_from_dict

    scenario = scenario_from_dict(data)
    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for name in ("plain", "mcap"):
            setup = build.prepare(scenario)
            sim = _sim(setup)
            directory = Path(tmp) / name
            directory.mkdir()
            logger = Logger(setup, directory / "log.npz", checkpoint_s=checkpoint_s)
            observers = [logger] + ([McapRecorder(setup, directory, logger)] if name == "mcap" else [])
            runs.append((sim, observers))
        started = time.perf_counter()
        for sim, observers in runs:
            for obs in observers:
                obs.on_start(sim)
        start_s = time.perf_counter() - started
        recorder = runs[1][1][1]
        if recorder.error:
            raise RuntimeError(recorder.error)
        pid, flush = recorder.writer_pid, recorder.flush_steps
        block = flushes * flush

        def advance(run, n):
            sim, observers = run
            for _ in range(n):
                step = sim.step()
                for obs in observers:
                    obs.on_step(step)

        advance(runs[1], flush - 1)
        blocks = {False: [], True: []}
        for k in range(pairs):
            for mcap in ((False, True) if k % 2 == 0 else (True, False)):
                w0, c0, p0 = time.perf_counter(), time.process_time(), _cpu_ns(pid)
                advance(runs[mcap], block)
                w1, c1, p1 = time.perf_counter(), time.process_time(), _cpu_ns(pid)
                blocks[mcap].append((w1 - w0, c1 - c0, (p1 - p0) * 1e-9 if p0 is not None and p1 is not None
                                     else np.nan))
        advance(runs[0], flush - 1)
        end_s = 0.0
        for sim, observers in runs:
            for obs in observers:
                t0 = time.perf_counter()
                obs.on_end(sim, Outcome("duration", sim.t, sim.steps))
                end_s = time.perf_counter() - t0 if obs is recorder else end_s
        for sim, _ in runs:
            sim.world.close()
        if recorder.error:
            raise RuntimeError(recorder.error)
        if _digest(Path(tmp) / "plain" / "log.npz") != _digest(Path(tmp) / "mcap" / "log.npz"):
            raise RuntimeError("the run with the MCAP recorder logged something else")
        return {"blocks": blocks, "writer_s": recorder.writer_cpu_s, "start_s": start_s, "end_s": end_s,
                "block": block, "flush_steps": flush, "steps": recorder.steps,
                "bytes": (Path(tmp) / "mcap" / "run.mcap").stat().st_size}


def export_times(run_dir: Path, repeats: int) -> dict:
    from testbed.interop.export import export

    out = {}
    for to in ("mcap", "rerun"):
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            export(run_dir, to, force=True)
            best = min(best, time.perf_counter() - t0)
        t0, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-m", "testbed", "export", str(run_dir), "--to", to, "--force"], check=True,
                       stdout=subprocess.DEVNULL)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        out[to] = (best, time.perf_counter() - t0, cpu)
    return out
