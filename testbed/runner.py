"""``run(scenario=...)``: one scenario, start to finish — the function scripts and the CLI share.

It prepares the controllers (``testbed.build``), makes the plant for the backend, wires the
observers (logger, recorder, progress) around ``testbed.loop.Simulation`` and, when given a
directory, writes the run's files there:

    scenario.yaml   the resolved scenario, every default filled in (written first)
    log.npz         one row per control step (checkpointed during the run)
    metrics.json    the end-of-run report (testbed.metrics)
    video.<fmt>, snapshot_*.png, formation_composite.png   (recorder, when video is on)
    *.png plots     (testbed.recording.plots)
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Sequence

import numpy as np

from testbed import build
from testbed.log import Logger
from testbed.loop import Observer, Outcome, Sensing, Simulation, Step
from testbed.metrics import compute_metrics
from testbed.scenario import Scenario, load_scenario


class ResultsDirectoryError(ValueError):
    """The results directory cannot be used without overwriting something."""


@dataclass
class RunResult:
    """What a run gives back: the resolved scenario, metrics, log arrays, where files went."""

    scenario: Scenario
    metrics: dict
    log: dict[str, np.ndarray]
    outcome: Outcome
    directory: Path | None = None
    files: list[Path] = field(default_factory=list)


class CompletionCheck:
    """Completed: leader at the path end, every ρ_i and the shape error within tolerance, payload at rest."""

    def __init__(self, setup: build.Setup):
        self.setup = setup
        self.tolerance = setup.scenario.completion.tolerance
        self.payload_speed = setup.scenario.completion.payload_speed
        self.dt = 1.0 / setup.scenario.rates.control_hz
        self._last_payload = None

    def __call__(self, step: Step) -> bool:
        payload = step.payload_pose
        moving = False
        if payload is not None:
            if self._last_payload is not None:
                moving = np.hypot(*(payload[:2] - self._last_payload[:2])) / self.dt > self.payload_speed
            else:
                moving = True
            self._last_payload = payload.copy()
        return (
            self.setup.coordinator.at_end
            and not moving
            and float(step.rho.max()) <= self.tolerance
            and self.setup.formation.shape_error(step.truth.position) <= self.tolerance
        )


def payload_drop_check(world):
    """Ends a carry run once the world says the payload is dropped (only worlds with a payload)."""
    if world.payload_pose() is None:
        return None
    return lambda step: "payload_dropped" if world.payload_dropped() else None


class Progress:
    """tqdm progress over simulated time with the real-time factor; only on a terminal."""

    def __init__(self, duration: float, *, stream=None, min_interval_s: float = 0.25):
        self.duration = duration
        self.stream = stream or sys.stdout
        self.min_interval_s = min_interval_s
        self._bar = None

    def on_start(self, sim: Simulation) -> None:
        from tqdm import tqdm

        self._start = time.monotonic()
        self._bar = tqdm(total=round(self.duration, 3), unit="sim s", file=self.stream, leave=False,
                         mininterval=self.min_interval_s, bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s{postfix}")

    def on_step(self, step: Step) -> None:
        elapsed = time.monotonic() - self._start
        if elapsed > 0:
            self._bar.set_postfix_str(f"{step.t / elapsed:.2f}× real time", refresh=False)
        self._bar.update(step.t - self._bar.n)

    def on_end(self, sim: Simulation, outcome: Outcome) -> None:
        if self._bar is not None:
            self._bar.close()


def default_results_dir(scenario: Scenario, root: str | Path = "results") -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{scenario.name}-{stamp}"


def claim_directory(path: Path, *, unique: bool) -> Path:
    """Create the results directory, never reusing one with files in it.

    unique: add -2, -3, … when the name is taken (default directories); otherwise an existing
    non-empty directory is an error (an explicit --out).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    candidate, n = path, 1
    while True:
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            if not unique:
                if candidate.is_dir() and not any(candidate.iterdir()):
                    return candidate
                what = "is a file" if not candidate.is_dir() else "already exists and is not empty"
                raise ResultsDirectoryError(f"{candidate} {what}; results are never overwritten")
            n += 1
            candidate = path.with_name(f"{path.name}-{n}")


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)


def run(
    *,
    scenario: Scenario | str | Path | None = None,
    out: str | Path | None = None,
    unique_dir: bool = False,
    gui: bool = False,
    progress: bool = False,
    plots: bool = True,
    observers: Sequence[Observer] = (),
    handle_signals: bool = True,
    tracker=None,
    coordinator=None,
) -> RunResult:
    """Run one scenario.

    Args:
        scenario: a Scenario, or a library name / YAML path (loaded with defaults).
        out: results directory to create and fill; None keeps everything in memory.
        unique_dir: add a suffix if ``out`` exists (for generated default names) instead of
            refusing an existing non-empty directory.
        gui: PyBullet window (pybullet backend only; needs a display).
        progress: a progress bar on stdout (the CLI turns it on for terminals).
        plots: write the plots (with ``out``).
        observers: extra observers, called after the built-in ones.
        tracker, coordinator: ready objects (``controllers.protocols``) to use instead of what
            the scenario's sections make; ``metrics.json`` then names their classes.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    rng = np.random.default_rng(scenario.seed)   # the run's one generator
    setup = build.prepare(scenario, rng)
    for kind, obj in (("tracker", tracker), ("coordinator", coordinator)):
        if obj is not None:   # a ready object: metrics.json names its class
            setattr(setup, kind, obj)
            setup.types[kind] = f"{type(obj).__module__}:{type(obj).__qualname__} (object)"
    world = build.make_world(setup, gui=gui)   # before the directory: a world that cannot be made leaves nothing
    try:
        directory = claim_directory(Path(out), unique=unique_dir) if out is not None else None
        if directory is not None:
            (directory / "scenario.yaml").write_text(scenario.to_yaml())
        sim = Simulation(
            world=world,
            coordinator=setup.coordinator,
            tracker=setup.tracker,
            rng=rng,
            sensing=Sensing(scenario.sensing.position_noise, scenario.sensing.heading_noise),
            limits=setup.limits,
            safety=setup.safety,
            extra_error=build.course_error(setup) if scenario.payload.mode == "push" else None,
            is_complete=CompletionCheck(setup),
            is_failed=payload_drop_check(world),
        )
        logger = Logger(setup, directory / "log.npz" if directory is not None else None)
        chain: list[Observer] = [logger]
        recorder = _recorder(setup, directory) if directory is not None and scenario.recorder.video else None
        if recorder is not None:
            chain.append(recorder)
        elif directory is not None and scenario.recorder.snapshots:
            chain.append(_stills(setup, directory))   # snapshots asked for without video
        if progress:
            chain.append(Progress(scenario.duration))
        chain.extend(observers)
        start = time.monotonic()
        outcome = sim.run(scenario.duration, chain, handle_signals=handle_signals)
        wall = time.monotonic() - start
        dropped = world.payload_dropped()
    finally:
        world.close()

    log = logger.arrays()
    metrics = compute_metrics(log, setup, outcome, wall_time=wall, payload_dropped=dropped,
                              formation_value_final=setup.coordinator.formation_value, s0_final=setup.coordinator.s0)
    files = []
    if recorder is not None:
        metrics["video"] = {
            "file": recorder.path.name if recorder.path is not None and recorder.path.exists() else None,
            "frames": recorder.frames_written, "frames_dropped": recorder.frames_dropped,
            "renderer": recorder.renderer_kind, "error": recorder.error,
        }
    if directory is not None:
        _write_json(directory / "metrics.json", metrics)
        if plots and not outcome.interrupted:
            files += _plots(log, setup, directory)
        files = sorted(p for p in directory.iterdir() if p.is_file())
    return RunResult(scenario, metrics, log, outcome, directory, files)


def _recorder(setup: build.Setup, directory: Path) -> Observer:
    from testbed.recording.recorder import VideoRecorder

    return VideoRecorder(setup, directory, setup.scenario.recorder)


def _stills(setup: build.Setup, directory: Path) -> Observer:
    from testbed.recording.recorder import StillsRecorder

    return StillsRecorder(setup, directory, setup.scenario.recorder, composite=False)


def _plots(log, setup, directory) -> list[Path]:
    from testbed.recording.plots import write_plots

    return write_plots(log, setup, directory)
