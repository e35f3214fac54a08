"""``run(scenario=...)``: one scenario, start to finish — the function scripts and the CLI share.

It prepares the controllers (``testbed.build``), makes the plant for the backend, wires the
observers (logger, recorder, progress) around ``testbed.loop.Simulation`` and, when given a
directory, writes the run's files there:

    scenario.yaml   the resolved scenario, every default filled in (written first)
    plan.json       a planned path (path: {type: planned}): waypoints, segments, footprint, timing
    log.npz         one row per control step (while the run lasts: chunks in log.parts/, see testbed.log)
    metrics.json    the end-of-run report (testbed.metrics)
    video.<fmt>, snapshot_*.png, formation_composite.png   (recorder, when video is on)
    run.mcap        ROS 2 messages of every step (recorder.mcap: true; testbed.interop.mcap)
    *.png plots     (testbed.recording.plots)
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Sequence

import numpy as np

from testbed import build, realism
from testbed.completion import CompletionCheck, payload_drop_check
from testbed.files import atomic_write
from testbed.log import Logger
from testbed.loop import Observer, Outcome, Simulation, Step
from testbed.metrics import compute_metrics
from testbed.realism.estimators import Sensing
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


class ProgressLines:
    """One line on ``stream`` (stderr) at the first step and then every ``interval_s`` of wall
    time, for logs and pipes where a bar would be noise: ``t 20.0/90.0 s, 22 %, path 32 %, video
    600 frames``. ``frames`` is a callable giving the frames written so far (the video
    recorder's count), or None."""

    def __init__(self, duration: float, path_length_m: float, *, stream=None, interval_s: float = 10.0,
                 frames=None):
        self.duration = float(duration)
        self.path_length_m = float(path_length_m)
        self.stream = stream or sys.stderr
        self.interval_s = float(interval_s)
        self.frames = frames
        self._next = None

    def on_start(self, sim: Simulation) -> None:
        self._next = time.monotonic()

    def on_step(self, step: Step) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.interval_s
        parts = [f"t {step.t:.1f}/{self.duration:.1f} s", f"{100.0 * step.t / self.duration:.0f} %"]
        if self.path_length_m > 0:
            parts.append(f"path {100.0 * min(step.reference.s0 / self.path_length_m, 1.0):.0f} %")
        if self.frames is not None:
            parts.append(f"video {self.frames()} frames")
        try:
            print(", ".join(parts), file=self.stream, flush=True)
        except (OSError, ValueError):   # a closed or full log must not stop the run
            pass

    def on_end(self, sim: Simulation, outcome: Outcome) -> None:
        pass


def default_results_dir(scenario: Scenario, root: str | Path = "results") -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{scenario.name}-{stamp}"


CLAIM_FILE = "scenario.yaml"   # the first file of a run; created exclusively, it claims the directory


def claim_directory(path: Path, *, unique: bool, claim: str | None = None) -> Path:
    """Create the results directory, never reusing one with files in it.

    unique: add -2, -3, … when the name is taken (default directories); otherwise an existing
    non-empty directory is an error (an explicit --out).
    claim: text of ``scenario.yaml``, created with O_EXCL so that of two runs given one
    directory at once exactly one gets it (an empty existing directory too); the other is
    refused. Without it (a sweep, which holds its own lock) only the directory is made.
    Any OSError (a parent that is a file or not writable, a name too long) becomes a
    ResultsDirectoryError naming the path.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise ResultsDirectoryError(f"{_shown(path.parent)}: a file is in the way of the parent directory") from None
    except OSError as exc:
        raise ResultsDirectoryError(f"{_shown(path.parent)}: cannot create the parent directory: "
                                    f"{exc.strerror or exc}") from None
    candidate, n = path, 1
    while True:
        try:
            candidate.mkdir()
            created = True
        except FileExistsError:
            created = False
            if unique:
                n += 1
                candidate = path.with_name(f"{path.name}-{n}")
                continue
            if not candidate.is_dir() or any(candidate.iterdir()):
                what = "is a file" if not candidate.is_dir() else "already exists and is not empty"
                raise ResultsDirectoryError(f"{_shown(candidate)} {what}; results are never overwritten") from None
        except OSError as exc:
            raise ResultsDirectoryError(f"{_shown(candidate)}: cannot create: {exc.strerror or exc}") from None
        if claim is None:
            return candidate
        try:
            fh = open(candidate / CLAIM_FILE, "x")
        except FileExistsError:
            raise ResultsDirectoryError(f"{_shown(candidate)} is being used by another run; results are never "
                                        "overwritten") from None
        except OSError as exc:   # an existing directory on a read-only mount, one not writable
            if created:
                with contextlib.suppress(OSError):
                    candidate.rmdir()
            raise ResultsDirectoryError(f"{_shown(candidate)}: cannot write {CLAIM_FILE}: "
                                        f"{exc.strerror or exc}") from None
        try:
            with fh:
                fh.write(claim)
        except OSError as exc:   # a full disk already: leave nothing
            if created:
                release_directory(candidate)
            else:
                (candidate / CLAIM_FILE).unlink(missing_ok=True)
            raise ResultsDirectoryError(f"{_shown(candidate)}: cannot write {CLAIM_FILE}: "
                                        f"{exc.strerror or exc}") from None
        return candidate


def release_directory(directory: Path) -> None:
    """Undo ``claim_directory`` for a run that could not start: remove its scenario.yaml, and the
    directory if nothing else is in it."""
    try:
        (directory / CLAIM_FILE).unlink()
        directory.rmdir()
    except OSError:
        pass


def _shown(path: Path) -> str:
    text = str(path)
    return text if len(text) <= 100 else f"{text[:79]}…({len(text)} characters)"


def _write_json(path: Path, data: dict) -> None:
    atomic_write(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def run(
    *,
    scenario: Scenario | str | Path | None = None,
    out: str | Path | None = None,
    unique_dir: bool = False,
    gui: bool = False,
    progress: bool = False,
    progress_lines: bool = False,
    plots: bool = True,
    observers: Sequence[Observer] = (),
    handle_signals: bool = True,
    tracker=None,
    coordinator=None,
    checkpoint_s: float = 5.0,
) -> RunResult:
    """Run one scenario.

    Args:
        scenario: a Scenario, or a library name / YAML path (loaded with defaults).
        out: results directory to create and fill; None keeps everything in memory.
        unique_dir: add a suffix if ``out`` exists (for generated default names) instead of
            refusing an existing non-empty directory.
        gui: PyBullet window (pybullet backend only; needs a display).
        progress: a progress bar on stdout (the CLI turns it on for terminals).
        progress_lines: a line on stderr every ~10 s (the CLI turns it on when stderr is not a
            terminal).
        plots: write the plots (with ``out``).
        observers: extra observers, called after the built-in ones.
        tracker, coordinator: ready objects (``controllers.protocols``) to use instead of what
            the scenario's sections make; ``metrics.json`` then names their classes.
        checkpoint_s: wall seconds between log checkpoints (chunks of the new rows).

    A write that fails during the run (a full disk, a file-size limit) stops it in order, as
    an interruption does: the observers finish (the video is closed), the last good log is
    kept, metrics.json is written if it can be, and the outcome is ``error`` with the one-line
    reason in ``outcome.detail``.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if scenario.recorder.mcap and out is not None:
        _require_mcap()
    rng = np.random.default_rng(scenario.seed)   # the run's one generator
    setup = build.prepare(scenario, rng)
    for kind, obj in (("tracker", tracker), ("coordinator", coordinator)):
        if obj is not None:   # a ready object: metrics.json names its class
            setattr(setup, kind, obj)
            setup.types[kind] = f"{type(obj).__module__}:{type(obj).__qualname__} (object)"
    # the directory first, atomically (a second run on it is refused before it builds anything);
    # a world that cannot be made then leaves nothing behind
    directory = claim_directory(Path(out), unique=unique_dir, claim=scenario.to_yaml()) if out is not None else None
    try:
        world = build.make_world(setup, gui=gui)
    except BaseException:
        if directory is not None:
            release_directory(directory)
        raise
    try:
        if directory is not None and setup.plan is not None:
            _write_json(directory / "plan.json", setup.plan.to_json())
        stages = realism.stages(setup, rng)
        stages["is_complete"] = CompletionCheck(setup, world, stages.get("goal_shift"),
                                                getattr(stages.get("faults"), "failed", None))
        sim = Simulation(
            world=world,
            coordinator=setup.coordinator,
            tracker=setup.tracker,
            rng=rng,
            sensing=Sensing(scenario.sensing.position_noise, scenario.sensing.heading_noise),
            limits=setup.limits,
            safety=setup.safety,
            extra_error=build.course_error(setup) if scenario.payload.mode == "push" else None,
            is_failed=payload_drop_check(world),
            recovery=_recovery(setup, world),
            **stages,
        )
        logger = Logger(setup, directory / "log.npz" if directory is not None else None, checkpoint_s=checkpoint_s)
        chain: list[Observer] = [logger]
        recorder = _recorder(setup, directory) if directory is not None and scenario.recorder.video else None
        if recorder is not None:
            chain.append(recorder)
        elif directory is not None and scenario.recorder.snapshots:
            chain.append(_stills(setup, directory))   # snapshots asked for without video
        mcap = _mcap_recorder(setup, directory, logger) if directory is not None and scenario.recorder.mcap else None
        if mcap is not None:
            chain.append(mcap)
        if progress:
            chain.append(Progress(scenario.duration))
        if progress_lines:
            frames = None if recorder is None else (lambda: recorder.frames_written)
            chain.append(ProgressLines(scenario.duration, setup.path.length, frames=frames))
        chain.extend(observers)
        start = time.monotonic()
        outcome = sim.run(scenario.duration, chain, handle_signals=handle_signals)
        wall = time.monotonic() - start
        dropped = world.payload_dropped()
    finally:
        world.close()

    if logger.error is not None and outcome.reason != "error":   # the final write of the log failed
        outcome = Outcome("error", outcome.sim_time, outcome.steps, outcome.signal_number, logger.error)
    log = logger.arrays()
    # after a re-plan the leader is on a new path: its progress is what is left of that, in the original length
    s0_final = setup.coordinator.s0 if sim.recovery is None else sim.recovery.progress_s0()
    metrics = compute_metrics(log, setup, outcome, wall_time=wall, payload_dropped=dropped,
                              formation_value_final=setup.coordinator.formation_value, s0_final=s0_final)
    if sim.recovery is not None:
        metrics["replans"] = sim.recovery.replans
    files = []
    if recorder is not None:
        metrics["video"] = {
            "file": recorder.path.name if recorder.path is not None and recorder.path.exists() else None,
            "frames": recorder.frames_written, "frames_dropped": recorder.frames_dropped,
            "renderer": recorder.renderer_kind, "error": recorder.error,
            "robots_visible": recorder.robots_visible,
        }
    if mcap is not None:
        metrics["mcap"] = {"file": mcap.path.name if mcap.path.exists() else None, "steps": mcap.steps,
                           "error": mcap.error}
    if directory is not None:
        try:
            _write_json(directory / "metrics.json", metrics)
            if plots and outcome.reason not in ("interrupted", "error"):
                files += _plots(log, setup, directory)
        except OSError as exc:   # a full disk: say so in one line, like a failed log write
            what = f"{directory}: cannot write the results: {exc.strerror or exc}"
            outcome = Outcome("error", outcome.sim_time, outcome.steps, outcome.signal_number,
                              f"{outcome.detail}; {what}" if outcome.reason == "error" else what)
        files = sorted(p for p in directory.iterdir() if p.is_file())
    return RunResult(scenario, metrics, log, outcome, directory, files)


def _recovery(setup: build.Setup, world):
    """A knocked crate's recovery (``testbed.planning.recovery``) when the push scenario asks for it
    (``payload.replan_error``), the world simulates the crate and the coordinator can take a new
    path; else None."""
    scenario = setup.scenario
    threshold = scenario.payload.replan_error
    if (scenario.payload.mode != "push" or threshold is None or world.payload_pose() is None
            or not hasattr(setup.coordinator, "replan")):
        return None
    from testbed.planning.recovery import CrateRecovery

    return CrateRecovery(setup.coordinator, threshold, scenario.path.corner_radius, scenario.payload.goal_radius,
                         setup.goal)


def _recorder(setup: build.Setup, directory: Path) -> Observer:
    from testbed.recording.recorder import VideoRecorder

    return VideoRecorder(setup, directory, setup.scenario.recorder)


def _require_mcap() -> None:
    from testbed.errors import ScenarioError
    from testbed.interop.mcap import MissingExtra, _mcap

    try:
        _mcap()
    except MissingExtra as exc:
        raise ScenarioError("recorder.mcap", str(exc)) from None


def _mcap_recorder(setup: build.Setup, directory: Path, logger: Logger) -> Observer:
    from testbed.interop.mcap import McapRecorder

    return McapRecorder(setup, directory, logger)


def _stills(setup: build.Setup, directory: Path) -> Observer:
    from testbed.recording.recorder import StillsRecorder

    return StillsRecorder(setup, directory, setup.scenario.recorder, composite=False)


def _plots(log, setup, directory) -> list[Path]:
    from testbed.recording.plots import write_plots

    return write_plots(log, setup, directory)
