"""Off-screen camera recorder: a video, snapshots and a formation composite of a run.

The recorder is an observer (``testbed.loop.Observer``): it reads each ``Step`` the loop hands
it and nothing else. It never touches the simulation's world — frames are rendered in its own
DIRECT PyBullet world(s), built from the same scenario (same robots, payload, obstacles, ground),
with the bodies teleported to the logged poses (``BulletWorld.set_state``). So it works the same
for every backend (pybullet, kinematic, ideal) and cannot change a run's result.

The recording's parts: ``testbed.recording.frames`` (the scene, a logged instant, the frame
renderer and what a frame shows), ``testbed.recording.rig`` (the camera at each sampled time),
``testbed.recording.pools`` (where frames are rendered: inline or in worker processes), and here
the observers that sample the run and write the files.

The end. ``on_end`` runs for every way a run ends (completed, duration, payload dropped,
interrupted, an exception): it waits at most ``finish_timeout_s`` for the frames in flight,
writes those it can in order and drops the rest, closes the video (so it decodes up to its last
frame) and shuts the workers down (terminating any that do not exit).

Files, in ``directory``:
    video.<mp4|webm>            ``VideoRecorder`` (H.264 or VP9, see ``testbed.recording.video``)
    snapshot_<t>s.png           ``StillsRecorder``: at each time of ``snapshots`` reached by the
                                run, the frame the video shows then (name: ``snapshot_name``;
                                a time in the run's last control period shows the last step)
    formation_composite.png     ``StillsRecorder``: a top view of the whole run with the
                                robots drawn at several moments along the path (Fig. 1 style)

``VideoRecorder`` also writes the stills (it holds a ``StillsRecorder``) unless told
``stills=False``; a run without video adds a ``StillsRecorder`` on its own.
"""

from __future__ import annotations

import ctypes
import warnings
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from testbed.quiet import native_output
from testbed.recording.camera import Camera
from testbed.recording.frames import FrameRenderer, RenderScene, Sample, quiet_legend_corner, text_scale
from testbed.recording.overlay import (
    OverlayStyle,
    draw_edges,
    draw_marker,
    draw_overlays,
    draw_points,
    draw_text,
    text_box,
)
from testbed.recording.pools import InlinePool, ProcessPool, RecorderError
from testbed.recording.rig import CameraRig
from testbed.recording.video import VideoWriteError, VideoWriter

COMPOSITE_MOMENTS = 6
HISTORY = 1000                    # composite candidates kept over a run (see StillsRecorder)
_TIME_EPS_S = 1e-9


class RecorderWarning(RuntimeWarning):
    """Recording stopped early; the run went on (``VideoRecorder.error`` says why)."""


def snapshot_name(t_s: float) -> str:
    """File name of the snapshot at ``t_s``: ``snapshot_2.5s.png``, ``snapshot_10s.png``
    (milliseconds at most)."""
    text = f"{float(t_s):.3f}".rstrip("0").rstrip(".")
    return f"snapshot_{text}s.png"


def place_labels(labels, shape, scale, taken=()) -> list[tuple[str, tuple[int, int]]]:
    """The composite's time labels: (text, baseline-left origin) for each (text, anchor pixel)
    centred under its anchor, kept in the frame, and dropped when its box (``text_box``, what
    ``draw_text`` darkens) would touch one placed before or one of ``taken`` (the title)."""
    boxes, placed = list(taken), []
    for label, pixel in labels:
        (w, h), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        x = int(np.clip(pixel[0] - w / 2, 4, shape[1] - w - 4))
        y = int(np.clip(pixel[1] + h + 6, h + 4, shape[0] - 10))
        box = text_box(label, (x, y), scale)
        if all(box[2] < b[0] or b[2] < box[0] or box[3] < b[1] or b[3] < box[1] for b in boxes):
            boxes.append(box)
            placed.append((label, (x, y)))
    return placed


class _Sampler:
    """Turns the loop's steps into samples at requested times, in time order, with the
    camera of each; subclasses say which times (``_next_time``) and what to do (``_emit``)."""

    def __init__(self, setup, options):
        self.setup = setup
        self.options = options
        self.scene = RenderScene.from_setup(setup)
        self.rig = CameraRig(self.scene, options)
        self.scene = replace(self.scene, legend_corner=quiet_legend_corner(self.scene, self.rig.camera(),
                                                                          moving=self.rig._smoother is not None))
        self._previous: Sample | None = None

    def _next_time(self) -> float | None:
        raise NotImplementedError

    def _emit(self, sample: Sample, camera: Camera) -> None:
        raise NotImplementedError

    def _advance(self, sample: Sample) -> Sample:
        previous = self._previous
        while True:
            t = self._next_time()
            if t is None or t > sample.t + _TIME_EPS_S:
                break
            at = sample if previous is None or t >= sample.t else previous.toward(sample, t)
            at = replace(at, t=t)
            self.rig.advance(t, at.centroid_xy)
            self._emit(at, self.rig.camera())
        self.rig.advance(sample.t, sample.centroid_xy)
        self._previous = sample
        return sample


def _options(setup, options):
    return setup.scenario.recorder if options is None else options


def _frames_from_mmap(threshold_bytes: int = 256 * 1024) -> None:
    """Pin glibc's mmap threshold so every frame buffer (~1 MB) is mapped and unmapped.

    glibc otherwise raises the threshold after the first large free, frames then come from the
    heap, and a heap fragmented by a stream of them is never given back: the main process's peak
    memory varied from 160 to 590 MB between identical 60 s runs. Linux/glibc only; elsewhere a
    no-op."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, threshold_bytes)   # M_MMAP_THRESHOLD
    except (OSError, AttributeError):
        pass


class VideoRecorder(_Sampler):
    """Writes ``video.<format>`` of a run (and, unless ``stills=False``, the snapshots and the
    formation composite, through a ``StillsRecorder``).

    Args:
        setup: ``testbed.build.prepare(scenario)``; its scenario says the bodies.
        directory: an existing directory for the files.
        options: a ``testbed.scenario.Recorder`` (default: the scenario's): camera, width,
            height (both even), fps, format, renderer, speed, overlays, workers, snapshots,
            eye, target. ``video`` is not looked at: adding this observer is the choice.
        stills: also write the snapshots and the composite.
        max_pending: frames in flight at most (default 2 · workers + 2).
        finish_timeout_s: how long ``on_end`` waits for the frames in flight.

    After the run: ``path``, ``frames_written``, ``frames_dropped``, ``renderer_kind``
    ("egl" | "tiny"), ``renderer_note``, ``stills`` (the StillsRecorder or None) and ``error``:
    None, or why recording stopped early (a render worker failed or died; the run itself goes
    on, the video keeps the frames written before, and a RuntimeWarning says so).
    """

    def __init__(self, setup, directory, options=None, *, stills: bool = True, max_pending: int | None = None,
                 finish_timeout_s: float = 5.0):
        options = _options(setup, options)
        if options.width % 2 or options.height % 2:
            raise ValueError(f"recorder.width and recorder.height must be even for video (4:2:0 chroma), "
                             f"got {options.width} × {options.height}")
        super().__init__(setup, options)
        self.directory = Path(directory)
        self.path = self.directory / f"video.{options.format}"
        self.frame_interval_s = float(options.speed) / float(options.fps)
        self.workers = int(options.workers)
        self.max_pending = int(max_pending) if max_pending else 2 * self.workers + 2
        self.finish_timeout_s = float(finish_timeout_s)
        self.ready_timeout_s = 120.0
        self.stills = StillsRecorder(setup, directory, options) if stills else None
        self.frames_written = 0
        self.frames_dropped = 0
        self.robots_visible: float | None = None
        self.renderer_kind = self.renderer_note = None
        self.error: str | None = None
        self._pool = None
        self._writer = None
        self._submitted = 0
        self._ready: dict[int, np.ndarray] = {}

    # Observer hooks

    def on_start(self, sim) -> None:
        _frames_from_mmap()
        if self.workers > 0:
            self._pool = ProcessPool(self.scene, self.options, self.workers, self.max_pending)
            self._pool.wait_ready(self.ready_timeout_s)
        else:
            self._pool = InlinePool(self.scene, self.options)
        self._writer = VideoWriter(self.path, self.options.fps, (self.options.width, self.options.height))
        self.renderer_kind, self.renderer_note = self._pool.kind, self._pool.note
        if self.stills is not None:
            self.stills.on_start(sim)

    def on_step(self, step) -> None:
        sample = Sample.from_step(step, self.setup.formation)   # one for the video and the stills
        if self._pool is not None:
            try:
                self._advance(sample)
            except RecorderError as exc:
                self._give_up(exc)
        if self.stills is not None:
            self.stills.take(sample)

    def on_end(self, sim, outcome) -> None:
        try:
            if self._pool is not None:
                self._collect(until=0, timeout_s=self.finish_timeout_s)
        except RecorderError as exc:
            self._give_up(exc)
        finally:
            self.frames_dropped = self._submitted - self.frames_written
            self.close()
            if self.stills is not None:
                try:
                    self.stills.on_end(sim, outcome)
                except OSError as exc:   # a still that cannot be written (full disk): say so, end in order
                    self.error = self.error or str(exc)

    def _give_up(self, exc: RecorderError) -> None:
        """A worker failed: keep the video written so far, stop recording, let the run go on
        (a recorder must not change how a run ends)."""
        self.error = str(exc)
        self.close()
        warnings.warn(f"video recording stopped after {self.frames_written} frames: {exc}", RecorderWarning,
                      stacklevel=3)

    def close(self) -> None:
        """Close the video and stop the workers now (idempotent); frames in flight are dropped.
        A video with no frame at all is removed (no player opens an empty container)."""
        writer, self._writer = self._writer, None
        pool, self._pool = self._pool, None
        try:
            if writer is not None:
                try:
                    writer.close()
                except VideoWriteError as exc:   # the file stays as far as it reached the disk
                    self.error = self.error or str(exc)
                if self.frames_written == 0:  # an empty container does not open: leave none
                    self.path.unlink(missing_ok=True)
        finally:
            if pool is not None:
                pool.close()
            self._ready.clear()

    # sampling

    def _next_time(self) -> float | None:
        return self._submitted * self.frame_interval_s

    def _emit(self, sample, camera) -> None:
        if self._pool is None:
            raise RecorderError("the video recorder is closed")
        if self._submitted - self.frames_written >= self.max_pending:
            # the frame max_pending back is still unwritten (a worker gave nothing for a minute):
            # its shared slot would be overwritten
            raise RecorderError(f"render workers stalled: frame {self.frames_written} not rendered after 60 s")
        self._pool.submit(self._submitted, sample, camera)
        self._submitted += 1
        self._collect(until=self.max_pending - 1, timeout_s=60.0)

    def _collect(self, *, until: int, timeout_s: float) -> None:
        """Write finished frames in order until at most ``until`` are in flight; wait at most
        ``timeout_s`` without progress (then the rest are left in flight)."""
        pool = self._pool
        while True:
            # take whatever is already done without waiting
            got = pool.get(0.0)
            while got is not None:
                self._take(got)
                got = pool.get(0.0)
            while self.frames_written in self._ready:
                try:
                    self._writer.write(self._ready.pop(self.frames_written))
                except VideoWriteError as exc:
                    raise RecorderError(str(exc)) from exc
                self.frames_written += 1
            if self._submitted - self.frames_written <= until:
                return
            got = pool.get(timeout_s)
            if got is None:
                return
            self._take(got)

    def _take(self, got) -> None:
        index, image, visible = got
        self._ready[index] = image
        self.robots_visible = visible if self.robots_visible is None else min(self.robots_visible, visible)


class StillsRecorder(_Sampler):
    """Writes ``snapshot_<t>s.png`` at the scenario's ``snapshots`` times reached by the run and
    ``formation_composite.png``, rendered in this process at the end of the run.

    Args:
        setup, directory, options: as for ``VideoRecorder``.
        composite: write the composite.
        moments: how many moments the composite shows (equally spaced in the leader's s0 over
            the run, the first and last included).

    After the run: ``written`` lists the files written; ``history`` holds the samples the
    composite chose its moments from.
    """

    def __init__(self, setup, directory, options=None, *, composite: bool = True, moments: int = COMPOSITE_MOMENTS):
        options = _options(setup, options)
        super().__init__(setup, options)
        self.directory = Path(directory)
        self.composite = composite
        self.moments = max(2, int(moments))
        self._times = sorted(float(t) for t in options.snapshots)
        self._pending: list[tuple[float, Sample, Camera]] = []
        # the composite's candidates: a sample each time s0 or t has moved on by 1/HISTORY of
        # the path or the duration (and the last step), so memory does not grow with the run
        self.history: list[Sample] = []
        self._history_ds = float(setup.path.length) / HISTORY
        self._history_dt = float(setup.scenario.duration) / HISTORY
        self.written: list[Path] = []

    def on_start(self, sim) -> None:
        pass

    def on_step(self, step) -> None:
        self.take(Sample.from_step(step, self.setup.formation))

    def take(self, sample: Sample) -> None:
        """A step's sample (``Sample.from_step``), as ``on_step`` makes it."""
        self._advance(sample)
        last = self.history[-1] if self.history else None
        if last is None or sample.s0 - last.s0 >= self._history_ds or sample.t - last.t >= self._history_dt:
            self.history.append(sample)

    def _next_time(self) -> float | None:
        return self._times[0] if self._times else None

    def _emit(self, sample, camera) -> None:
        self._pending.append((self._times.pop(0), sample, camera))

    def on_end(self, sim, outcome) -> None:
        # The state at the run's end time is not logged (the last step starts one dt before):
        # a snapshot asked for in that last interval shows the last step.
        last = self._previous
        while last is not None and self._times and self._times[0] <= outcome.sim_time + _TIME_EPS_S:
            t = self._times.pop(0)
            self._pending.append((t, last, self.rig.camera()))
        if self._previous is not None and self.history and self.history[-1] is not self._previous:
            self.history.append(self._previous)
        if not self._pending and not (self.composite and self.history):
            return
        renderer = FrameRenderer(self.scene, self.options.renderer, self.options.overlays, self.options.speed)
        try:
            for t, sample, camera in self._pending:
                self._write(snapshot_name(t), renderer.render(sample, camera))
            self._pending.clear()
            if self.composite and self.history:
                self._write("formation_composite.png", self.render_composite(renderer))
        finally:
            renderer.close()

    def _write(self, name: str, image: np.ndarray) -> None:
        path = self.directory / name
        printed: list[str] = []
        with native_output(printed, fds=(2,)):   # libpng's own "Write Error" line: said below instead
            ok = cv2.imwrite(str(path), image)
        if not ok:
            path.unlink(missing_ok=True)   # a truncated PNG does not open: leave none
            detail = " ".join(printed[0].split()) if printed and printed[0].strip() else "cv2.imwrite failed"
            raise OSError(f"{path}: could not write the image ({detail})")
        self.written.append(path)

    def moment_indices(self) -> list[int]:
        """Indices into ``history`` of the composite's moments: equally spaced in s0 (in time if
        the leader never moved), the first and last step included."""
        s0 = np.array([s.s0 for s in self.history])
        n = len(s0)
        if s0[-1] - s0[0] > 1e-6:
            targets = np.linspace(s0[0], s0[-1], self.moments)
            picks = np.searchsorted(np.maximum.accumulate(s0), targets, side="left")
        else:
            picks = np.linspace(0, n - 1, self.moments).round().astype(int)
        picks = np.clip(picks, 0, n - 1)
        picks[-1] = n - 1
        return sorted(set(int(i) for i in picks))

    def render_composite(self, renderer: FrameRenderer) -> np.ndarray:
        """Top view of the run: the bodies at each moment pasted on the empty scene, older ones
        fainter, then (with ``overlays``) the path, obstacle circles, each moment's robots,
        formation edges, leader and time."""
        options = self.options
        camera = Camera.top(self.scene.bbox_xy(), width_px=options.width, height_px=options.height, margin=0.12)
        renderer.hide()
        background = renderer.render_bodies(camera)
        image = background.copy()
        picks = self.moment_indices()
        alphas = np.linspace(0.45, 1.0, len(picks))
        for i, alpha in zip(picks, alphas):
            sample = self.history[i]
            renderer.place(sample.robot_pose, sample.payload_pose)
            shot = renderer.render_bodies(camera, sample.payload_pose)
            mask = np.abs(shot.astype(np.int16) - background).max(axis=2) > 6
            blended = (alpha * shot + (1.0 - alpha) * image).astype(np.uint8)
            image[mask] = blended[mask]
        if not options.overlays:
            return image
        style = OverlayStyle()
        scene = self.scene
        draw_overlays(image, camera, reference_path=scene.path_xy,
                      obstacle_xy=scene.obstacles[:, :2] if len(scene.obstacles) else None,
                      obstacle_radius_m=scene.activation_radius_m if len(scene.obstacles) else None)
        scale = text_scale(image)
        radius = scene.formation_radius_m()
        labels = []
        for i in picks:
            sample = self.history[i]
            xy = sample.robot_pose[:, :2]
            if len(scene.edges):
                draw_edges(image, camera, xy, scene.edges, style.edge_color)
            draw_points(image, camera, xy, style.robot_color, radius_px=3)
            draw_marker(image, camera, sample.leader_xy, style.leader_color, size_px=10)
            below = sample.centroid_xy - [0.0, radius]
            pixel, ok = camera.project(np.c_[np.vstack([sample.centroid_xy, below]), np.zeros(2)])
            if ok.all():
                labels.append((f"{sample.t:.1f} s", pixel[1]))
        title = f"formation at {len(picks)} moments, t = 0 - {self.history[picks[-1]].t:.1f} s"
        title_origin = (int(8 * scale / 0.5), int(20 * scale / 0.5))
        for label, origin in place_labels(labels, image.shape, scale, [text_box(title, title_origin, scale)]):
            draw_text(image, label, origin, scale=scale)
        draw_text(image, title, title_origin, scale=scale)
        return image
