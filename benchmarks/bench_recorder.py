"""Frames per second of the whole recorder, and what it adds to a PyBullet carry run.

    python benchmarks/bench_recorder.py [--seconds 8] [--carry-seconds 20]

Frames/s: a kinematic run (its physics costs nothing) of the default scenario recorded at
640×480, 30 fps, follow camera with overlays, to .mp4 — render, overlays, transfer from the
workers, ordering and encoding together. "steady" counts from the first frame written (the
workers' start-up excluded), "overall" the whole run including start-up and the final flush.

Overhead: the default carry scenario on the pybullet backend, run time with the default
recorder (video at 1× and 4× fast-forward, snapshots off) over run time without. The loop
waits for the renders once ``max_pending`` frames are in flight, so a video of T s of
simulated time at 30 fps costs at least 30·T / (frames/s) s of wall time.

Prints figures; asserts nothing. Other processes on the machine skew them: the load average
is printed at start and end.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from testbed.build import make_world, prepare
from testbed.loop import Simulation
from testbed.recording.camera import egl_plugin_path
from testbed.recording.recorder import VideoRecorder
from testbed.scenario import load_scenario


class _Clock:
    """Wall time at each step and the recorder's frames written by then."""

    def __init__(self, recorder):
        self.recorder, self.marks = recorder, []

    def on_start(self, sim):
        self.start = time.perf_counter()

    def on_step(self, step):  # called before the recorder's: frames written by the step before
        if self.recorder is not None:
            self.marks.append((time.perf_counter(), self.recorder.frames_written))

    def on_end(self, sim, outcome):
        self.end = time.perf_counter()


def _run(scenario, directory: Path | None):
    setup = prepare(scenario)
    world = make_world(setup)
    sim = Simulation(world=world, coordinator=setup.coordinator, tracker=setup.tracker,
                     rng=np.random.default_rng(scenario.seed))
    recorder = None
    if directory is not None:
        recorder = VideoRecorder(setup, directory, scenario.recorder, stills=False)
    clock = _Clock(recorder)
    try:
        sim.run(scenario.duration, [o for o in (clock, recorder) if o is not None])  # clock first: start-up counts
    finally:
        world.close()
    return recorder, clock


def recorder_fps(renderer: str, workers: int, seconds: float, directory: Path):
    scenario = load_scenario(overrides={"backend": "kinematic", "duration": seconds, "recorder.renderer": renderer,
                                        "recorder.workers": workers, "recorder.width": 640, "recorder.height": 480,
                                        "recorder.fps": 30.0, "recorder.format": "mp4", "recorder.camera": "follow"})
    recorder, clock = _run(scenario, directory)
    total = clock.end - clock.start
    first = next((t for t, n in clock.marks if n > 0), None)
    at_first = next(n for t, n in clock.marks if n > 0) if first is not None else 0
    steady = (recorder.frames_written - at_first) / (clock.end - first) if first is not None else float("nan")
    return recorder.frames_written / total, steady, first - clock.start, recorder.renderer_kind


def carry_overhead(seconds: float, directory: Path):
    base = load_scenario("carry_triangle", overrides={"duration": seconds})
    _, bare = _run(base, None)
    bare_s = bare.end - bare.start
    rows = [("no recorder", bare_s, None)]
    for speed in (1.0, 4.0):
        scenario = base.replace(recorder=dataclasses.replace(base.recorder, speed=speed))
        recorder, clock = _run(scenario, directory)
        seconds_taken = clock.end - clock.start
        rows.append((f"video at speed {speed:g}: {recorder.frames_written} frames, {recorder.renderer_kind}, "
                     f"{recorder.frames_written / seconds_taken:.1f} frames/s", seconds_taken, recorder))
    return bare_s, rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="simulated seconds per frames/s run")
    parser.add_argument("--carry-seconds", type=float, default=20.0, help="simulated seconds of the carry run")
    args = parser.parse_args(argv)

    print("cores: {}, load average at start: {:.2f} {:.2f} {:.2f}\n".format(os.cpu_count(), *os.getloadavg()))
    kinds = ["tiny"] + (["egl"] if egl_plugin_path() else [])
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        print(f"recorder frames/s at 640×480, {args.seconds:g} s at 30 fps = {int(args.seconds * 30)} frames "
              "(follow, overlays, mp4)")
        print(f"  {'renderer':<8} {'workers':>7} {'overall':>8} {'steady':>8} {'first frame':>12}")
        for kind in kinds:
            for workers in (0, 1, 2):
                overall, steady, first, used = recorder_fps(kind, workers, args.seconds, directory)
                print(f"  {used:<8} {workers:>7} {overall:8.1f} {steady:8.1f} {first:10.2f} s")

        print(f"\ncarry_triangle on pybullet, {args.carry_seconds:g} s simulated, default recorder "
              "(640×480, 30 fps, follow, 2 workers, auto)")
        bare_s, rows = carry_overhead(args.carry_seconds, directory)
        for label, seconds, _ in rows:
            print(f"  {label:<50} {seconds:7.2f} s  ×{seconds / bare_s:5.2f}")
    print("\nload average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
