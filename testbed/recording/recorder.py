"""Off-screen camera recorder: a video, snapshots and a formation composite of a run.

The recorder is an observer (``testbed.loop.Observer``): it reads each ``Step`` the loop hands
it and nothing else. It never touches the simulation's world — frames are rendered in its own
DIRECT PyBullet world(s), built from the same scenario (same robots, payload, obstacles, ground),
with the bodies teleported to the logged poses (``BulletWorld.set_state``). So it works the same
for every backend (pybullet, kinematic, ideal) and cannot change a run's result.

Time. Video time is simulated time divided by ``speed``: frame k shows simulated time
k · speed / fps, so a run of T seconds gives T · fps / speed frames (± 1). A frame between two
control steps is interpolated linearly between them (headings the short way round, the
payload's quaternion normalized-linearly); the video is a picture of the log, not more data.

Camera. ``follow`` looks at the robots' centroid, low-pass filtered (``FollowSmoother``, time
constant ``FOLLOW_TIME_CONSTANT_S`` of video time) in time order in the main process; the
resulting camera travels with each frame to whichever process renders it. The smoother is fed
at every control step and every sampled time, and it integrates a piecewise-linear target
exactly, so the video and the snapshots see the same camera at the same instant. ``top``
looks straight down on everywhere the formation can go (the path grown by the robots' reach
from the leader) and the obstacles; ``fixed`` uses the scenario's eye and target.

Renderers: ``renderer`` of the scenario (``testbed.recording.camera.Renderer``). EGL still draws a false
straight shading edge across thin bodies — the 5 cm carried plate — that its shadow map gets
wrong (the ground's is avoided, see ``testbed.worlds.bullet``); ``tiny`` draws none.

Overlays (OpenCV, through the same camera, all on the ground plane): the reference path, the
virtual leader (cross), each robot (filled dot) with its reference point (ring) and the line
between them (the tracking error), the formation edges between the reference points
(``formation.live_edges``), each obstacle's activation circle, and a status line with t, s0
and F. The activation circle has radius r_ob + d_OA + r_robot about the obstacle centre: the
tracker measures d_OA from the robot's rim to the obstacle's surface, so this is where a robot
*centre* — the dot drawn — turns obstacle avoidance on.

Workers. ``workers`` > 0 renders in that many 'spawn' processes, each building its world
once; frames go out with their index and come back in any order, and the main process writes
them in order. At most ``max_pending`` frames are in flight (the loop waits for the renders
beyond that), so memory stays bounded whatever the run's length. Workers ignore SIGINT (a
Ctrl-C in a terminal reaches the whole process group; the parent turns it into an orderly stop)
and exit when the parent goes away. ``workers: 0`` renders inline, in the loop's thread.
``on_start`` waits until every worker has built its world, so a renderer that cannot start
(``egl`` asked for where it does not load) fails the run at its start, as it does inline; a
worker that fails or dies later stops the recording (with a RuntimeWarning), not the run.
A script that records with workers needs the ``if __name__ == "__main__":`` guard of every
'spawn' program.

The end. ``on_end`` runs for every way a run ends (completed, duration, payload dropped,
interrupted, an exception): it waits at most ``finish_timeout_s`` for the frames in flight,
writes those it can in order and drops the rest, closes the video (so it decodes up to its last
frame) and shuts the workers down (terminating any that do not exit).

Files, in ``directory``:
    video.<mp4|webm>            ``VideoRecorder`` (mp4v or VP9, see ``testbed.recording.video``)
    snapshot_<t>s.png           ``StillsRecorder``: at each time of ``snapshots`` reached by the
                                run, the frame the video shows then (name: ``snapshot_name``;
                                a time in the run's last control period shows the last step)
    formation_composite.png     ``StillsRecorder``: a top view of the whole run with the
                                robots drawn at several moments along the path (Fig. 1 style)

``VideoRecorder`` also writes the stills (it holds a ``StillsRecorder``) unless told
``stills=False``; a run without video adds a ``StillsRecorder`` on its own.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import multiprocessing
import os
import queue
import time
import traceback
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from testbed.build import payload_spec
from testbed.worlds.bullet import BulletWorld, PayloadSpec
from testbed.recording.camera import Camera, FollowSmoother, Renderer
from testbed.processes import become_worker, spawn_context, start_workers
from testbed.recording.overlay import OverlayStyle, draw_edges, draw_marker, draw_overlays, draw_points, draw_text
from testbed.recording.video import VideoWriter

FOLLOW_TIME_CONSTANT_S = 0.5      # video seconds: the follow camera's lag behind the centroid
FOLLOW_ELEVATION_DEG = 40.0
FOLLOW_AZIMUTH_DEG = -90.0        # seen from −y, so a path along +x runs left to right
COMPOSITE_MOMENTS = 6
HISTORY = 1000                    # composite candidates kept over a run (see StillsRecorder)
_TIME_EPS_S = 1e-9
_HIDDEN_XY = 1.0e4                # where bodies go to be out of every view (composite background)


class RecorderError(RuntimeError):
    """The recorder cannot go on (a render worker failed or died)."""


def snapshot_name(t_s: float) -> str:
    """File name of the snapshot at ``t_s``: ``snapshot_2.5s.png``, ``snapshot_10s.png``
    (milliseconds at most)."""
    text = f"{float(t_s):.3f}".rstrip("0").rstrip(".")
    return f"snapshot_{text}s.png"


# -- what is drawn ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RenderScene:
    """Everything a render process needs to build its world and draw the static overlays,
    as plain picklable values (from ``RenderScene.from_setup``).

    payload: the box, drawn only when the backend simulates it (pybullet): the kinematic and
    ideal worlds log no payload pose.
    activation_radius_m: (K,) r_ob + d_OA + r_robot (see the module docstring).
    """

    start_pose: np.ndarray            # (m, 3)
    payload: PayloadSpec | None
    obstacles: np.ndarray             # (K, 3) x, y, radius
    activation_radius_m: np.ndarray   # (K,)
    path_xy: np.ndarray               # (N, 2)
    edges: np.ndarray                 # (E, 2) robot index pairs
    robot_radius_m: float
    deck_height_m: float
    physics_hz: int
    control_hz: int
    robot: object = None    # testbed.worlds.robot.RobotModel: the URDF drawn for the robots

    @classmethod
    def from_setup(cls, setup) -> "RenderScene":
        scenario = setup.scenario
        payload = payload_spec(setup) if scenario.backend == "pybullet" else None
        obstacles = np.asarray(setup.obstacles, dtype=float).reshape(-1, 3)
        # the d_OA circle: where a tracker with an obstacle_distance parameter starts avoiding
        d_oa = float(scenario.tracker.get("obstacle_distance", 0.0) or 0.0)
        activation = obstacles[:, 2] + d_oa + float(setup.robot_radius)
        return cls(
            start_pose=np.array(setup.start_pose, dtype=float),
            payload=payload,
            obstacles=obstacles,
            activation_radius_m=activation,
            path_xy=np.asarray(setup.path.sample(0.05), dtype=float),
            edges=np.asarray(setup.formation.live_edges, dtype=int).reshape(-1, 2),
            robot_radius_m=float(setup.geometry.body_radius_m),
            deck_height_m=float(setup.geometry.deck_height_m),
            physics_hz=int(scenario.rates.physics_hz),
            control_hz=int(scenario.rates.control_hz),
            robot=setup.robot,
        )

    def bbox_xy(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of where the formation can go — the path grown by the
        robots' start reach from the leader (rims included) — the payload's start footprint and
        the obstacles' activation circles."""
        start_xy = self.start_pose[:, :2]
        reach = float(np.max(np.hypot(*(start_xy - self.path_xy[0]).T))) + self.robot_radius_m
        points = [self.path_xy - reach, self.path_xy + reach, start_xy - self.robot_radius_m,
                  start_xy + self.robot_radius_m]
        if self.payload is not None:
            p = self.payload
            half = 0.5 * math.hypot(p.size_m[0], p.size_m[1])
            points.append(np.array([[p.x_m - half, p.y_m - half], [p.x_m + half, p.y_m + half]]))
        if len(self.obstacles):
            reach = np.maximum(self.activation_radius_m, self.obstacles[:, 2])[:, None]
            points += [self.obstacles[:, :2] - reach, self.obstacles[:, :2] + reach]
        allxy = np.vstack(points)
        return (*allxy.min(axis=0), *allxy.max(axis=0))

    def formation_radius_m(self) -> float:
        """Radius about the start centroid that holds every robot and the payload."""
        centre = self.start_pose[:, :2].mean(axis=0)
        radius = float(np.max(np.hypot(*(self.start_pose[:, :2] - centre).T))) + self.robot_radius_m
        if self.payload is not None:
            size = self.payload.size_m
            radius = max(radius, 0.5 * math.hypot(size[0], size[1]))
        return radius

    def build_world(self, renderer: str):
        """A DIRECT BulletWorld with these bodies and a renderer, not settled (it is only drawn)."""
        return BulletWorld(start_pose=self.start_pose, physics_hz=self.physics_hz, control_hz=self.control_hz,
                           payload=self.payload, obstacles=[tuple(o) for o in self.obstacles],
                           renderer=lambda client: Renderer(client, renderer),
                           settle_s=0.0, robot=self.robot)


@dataclass(frozen=True)
class Sample:
    """The logged state drawn in one image: the plant and the coordinator's output at ``t``."""

    t: float
    robot_pose: np.ndarray            # (m, 3) x, y, heading
    payload_pose: np.ndarray | None   # (7,) position and quaternion, or None
    reference_xy: np.ndarray          # (m, 2) virtual vehicles x_id
    leader_xy: np.ndarray             # (2,) virtual leader x0
    s0: float
    formation_value: float

    @classmethod
    def from_step(cls, step) -> "Sample":
        payload = None if step.payload_pose is None else np.array(step.payload_pose, dtype=float)
        ref = step.reference
        return cls(float(step.t), np.array(step.truth.pose, dtype=float), payload,
                   np.array(ref.position, dtype=float), np.array(ref.leader, dtype=float),
                   float(ref.s0), float(ref.formation_value))

    @property
    def centroid_xy(self) -> np.ndarray:
        return self.robot_pose[:, :2].mean(axis=0)

    def toward(self, later: "Sample", t: float) -> "Sample":
        """Linear interpolation at ``t`` between this sample and ``later``."""
        span = later.t - self.t
        w = 0.0 if span <= 0 else min(max((t - self.t) / span, 0.0), 1.0)
        if w == 0.0:
            return replace(self, t=t)
        if w == 1.0:
            return replace(later, t=t)
        def lerp(a, b):
            return a + w * (b - a)

        pose = lerp(self.robot_pose, later.robot_pose)
        turn = np.angle(np.exp(1j * (later.robot_pose[:, 2] - self.robot_pose[:, 2])))
        pose[:, 2] = self.robot_pose[:, 2] + w * turn
        payload = None
        if self.payload_pose is not None and later.payload_pose is not None:
            q0, q1 = self.payload_pose[3:], later.payload_pose[3:]
            q1 = q1 if q0 @ q1 >= 0 else -q1
            q = lerp(q0, q1)
            payload = np.r_[lerp(self.payload_pose[:3], later.payload_pose[:3]), q / np.linalg.norm(q)]
        return Sample(t, pose, payload, lerp(self.reference_xy, later.reference_xy),
                      lerp(self.leader_xy, later.leader_xy), lerp(self.s0, later.s0),
                      lerp(self.formation_value, later.formation_value))


class FrameRenderer:
    """One render world and the drawing of a frame: ``render(sample, camera)`` → BGR image."""

    def __init__(self, scene: RenderScene, renderer: str = "auto", overlays: bool = True, speed: float = 1.0):
        self.scene = scene
        self.world = scene.build_world(renderer)
        self.kind = self.world.renderer_kind
        self.note = self.world.renderer.note
        self.overlays = overlays
        self.speed = float(speed)

    def place(self, robot_pose, payload_pose=None) -> None:
        world = self.world
        world.set_state(robot_pose, payload_pose if world.payload_id is not None else None)

    def hide(self) -> None:
        """Move the robots and payload out of every view."""
        world = self.world
        far = np.zeros((world.num_robots, 3))
        far[:, 0] = _HIDDEN_XY + np.arange(world.num_robots)
        far[:, 1] = _HIDDEN_XY
        payload = None
        if world.payload_id is not None:
            payload = np.array([-_HIDDEN_XY, -_HIDDEN_XY, 1.0, 0.0, 0.0, 0.0, 1.0])
        world.set_state(far, payload)

    def render_bodies(self, camera: Camera) -> np.ndarray:
        return self.world.renderer.render(camera)

    def render(self, sample: Sample, camera: Camera) -> np.ndarray:
        self.place(sample.robot_pose, sample.payload_pose)
        image = self.render_bodies(camera)
        if self.overlays:
            self.draw(image, camera, sample)
        return image

    def draw(self, image, camera, sample: Sample):
        scene = self.scene
        draw_overlays(
            image, camera,
            reference_path=scene.path_xy, virtual_leader=sample.leader_xy,
            robot_xy=sample.robot_pose[:, :2], reference_xy=sample.reference_xy,
            formation_edges=scene.edges if len(scene.edges) else None,
            obstacle_xy=scene.obstacles[:, :2] if len(scene.obstacles) else None,
            obstacle_radius_m=scene.activation_radius_m if len(scene.obstacles) else None)
        speed = "" if self.speed == 1.0 else f"   x{self.speed:g}"
        scale = _text_scale(image)
        text = f"t {sample.t:6.2f} s   s0 {sample.s0:5.2f} m   F {sample.formation_value:.2e}{speed}"
        return draw_text(image, text, (int(8 * scale / 0.5), int(20 * scale / 0.5)), scale=scale)

    def close(self) -> None:
        self.world.close()


def _text_scale(image) -> float:
    """OpenCV font scale for an image: 0.5 at 480 rows, within [0.3, 0.8]."""
    return float(np.clip(image.shape[0] / 960.0, 0.3, 0.8))


# -- cameras ---------------------------------------------------------------------------------


class CameraRig:
    """The camera at each sampled time, for one of the three modes (module docstring).

    ``advance(t, centroid_xy)`` must be called in time order; in follow mode it advances the
    smoother (with ``dt`` in video time, simulated dt / speed). ``camera()`` is the camera at
    the last time advanced to.
    """

    def __init__(self, scene: RenderScene, options):
        self.mode = options.camera
        self.speed = float(options.speed)
        size = dict(width_px=int(options.width), height_px=int(options.height))
        self._last_t = None
        self._camera = None
        if self.mode == "top":
            self._camera = Camera.top(scene.bbox_xy(), **size)
        elif self.mode == "fixed":
            self._camera = Camera.fixed(options.eye, options.target, **size)
        elif self.mode == "follow":
            distance = max(2.0, 1.8 * scene.formation_radius_m() / math.tan(math.radians(30.0)) + 0.5)
            self._target_z = scene.deck_height_m
            start = (*scene.start_pose[:, :2].mean(axis=0), self._target_z)
            self._camera = Camera.follow(start, distance_m=distance, azimuth_deg=FOLLOW_AZIMUTH_DEG,
                                         elevation_deg=FOLLOW_ELEVATION_DEG, **size)
            self._smoother = FollowSmoother(FOLLOW_TIME_CONSTANT_S)
        else:
            raise ValueError(f"camera must be follow, top or fixed, got {self.mode!r}")

    def advance(self, t: float, centroid_xy) -> None:
        if self.mode != "follow":
            return
        dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0) / self.speed
        self._last_t = t
        self._smoother.update(np.asarray(centroid_xy, dtype=float), dt)

    def camera(self) -> Camera:
        if self.mode == "follow" and self._smoother.value is not None:
            x, y = self._smoother.value
            self._camera = self._camera.moved_to((float(x), float(y), self._target_z))
        return self._camera


class _Sampler:
    """Turns the loop's steps into samples at requested times, in time order, with the
    camera of each; subclasses say which times (``_next_time``) and what to do (``_emit``)."""

    def __init__(self, setup, options):
        self.setup = setup
        self.options = options
        self.scene = RenderScene.from_setup(setup)
        self.rig = CameraRig(self.scene, options)
        self._previous: Sample | None = None

    def _next_time(self) -> float | None:
        raise NotImplementedError

    def _emit(self, sample: Sample, camera: Camera) -> None:
        raise NotImplementedError

    def _observe(self, step) -> Sample:
        sample = Sample.from_step(step)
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


# -- render pools ----------------------------------------------------------------------------


class _InlinePool:
    """Renders in this process, at submit time."""

    def __init__(self, scene, options):
        self._renderer = FrameRenderer(scene, options.renderer, options.overlays, options.speed)
        self.kind, self.note = self._renderer.kind, self._renderer.note
        self._done: list = []

    def submit(self, index, sample, camera) -> None:
        self._done.append((index, self._renderer.render(sample, camera)))

    def get(self, timeout_s: float):
        return self._done.pop(0) if self._done else None

    def close(self, timeout_s: float = 0.0) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _worker_main(scene, options, tasks, results, threads):
    """A render process: build the world once, then render (index, sample, camera) tasks."""
    become_worker(exit_with_parent=False)   # the loop below drains the queue first, then leaves
    if threads:
        os.environ.setdefault("LP_NUM_THREADS", str(threads))  # llvmpipe: one frame per core
    parent = multiprocessing.parent_process()
    _frames_from_mmap()
    try:
        renderer = FrameRenderer(scene, options.renderer, options.overlays, options.speed)
        results.put(("ready", os.getpid(), renderer.kind, renderer.note))
        while True:
            try:
                task = tasks.get(timeout=1.0)
            except queue.Empty:
                if parent is not None and not parent.is_alive():
                    # nobody will read what is still queued: exit without flushing it (the
                    # other workers hold the pipe open, so a full pipe would block forever)
                    results.cancel_join_thread()
                    break
                continue
            if task is None:
                break
            index, sample, camera = task
            results.put(("frame", index, renderer.render(sample, camera)))
        renderer.close()
    except Exception:
        results.put(("error", os.getpid(), traceback.format_exc()))


class _ProcessPool:
    """``workers`` processes fed by one task queue; results come back in any order."""

    def __init__(self, scene, options, workers: int):
        context = spawn_context()
        self.tasks = context.Queue()
        self.results = context.Queue()
        threads = max(1, (os.cpu_count() or 1) // workers) if "LP_NUM_THREADS" not in os.environ else 0
        self.processes = [context.Process(target=_worker_main, args=(scene, options, self.tasks, self.results, threads),
                                          name=f"render-worker-{i}", daemon=True) for i in range(workers)]
        self.kind = self.note = None
        start_workers(self.processes)

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until every worker has built its world; RecorderError if one failed or died."""
        ready, deadline = set(), time.monotonic() + timeout_s
        while len(ready) < len(self.processes):
            try:
                message = self.results.get(timeout=0.25)
            except queue.Empty:
                self._check_alive()
                if time.monotonic() > deadline:
                    raise RecorderError(f"render workers not ready after {timeout_s:g} s") from None
                continue
            if message[0] == "error":
                raise RecorderError(f"render worker {message[1]} failed:\n{message[2]}")
            ready.add(message[1])
            self.kind, self.note = message[2], message[3]

    def _check_alive(self) -> None:
        dead = [p for p in self.processes if p.exitcode not in (None, 0)]
        if dead:
            raise RecorderError(f"render worker {dead[0].pid} died (exit code {dead[0].exitcode})")

    def submit(self, index, sample, camera) -> None:
        self.tasks.put((index, sample, camera))

    def get(self, timeout_s: float):
        """The next (index, image), or None after ``timeout_s``; raises RecorderError when a
        worker failed or died."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                message = self.results.get(timeout=max(0.0, min(0.25, deadline - time.monotonic())))
            except queue.Empty:
                self._check_alive()
                if time.monotonic() >= deadline:
                    return None
                continue
            if message[0] == "frame":
                return message[1], message[2]
            raise RecorderError(f"render worker {message[1]} failed:\n{message[2]}")

    def close(self, timeout_s: float = 2.0) -> None:
        """Ask every worker to stop, wait up to ``timeout_s``, then terminate the rest."""
        for _ in self.processes:
            with contextlib.suppress(Exception):
                self.tasks.put_nowait(None)
        deadline = time.monotonic() + timeout_s
        for process in self.processes:
            while process.is_alive() and time.monotonic() < deadline:
                self._discard_results()
                process.join(timeout=0.05)
        for process in self.processes:
            if process.is_alive():
                process.terminate()
                process.join(timeout=1.0)
            if process.is_alive():
                process.kill()
                process.join(timeout=1.0)
        for q in (self.tasks, self.results):
            q.cancel_join_thread()  # never block this process's exit on undelivered items
            q.close()

    def _discard_results(self) -> None:
        """A worker cannot exit while its result queue's pipe is full: empty it."""
        with contextlib.suppress(queue.Empty, OSError, ValueError):
            while True:
                self.results.get_nowait()


# -- the observers ---------------------------------------------------------------------------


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
            self._pool = _ProcessPool(self.scene, self.options, self.workers)
            self._pool.wait_ready(self.ready_timeout_s)
        else:
            self._pool = _InlinePool(self.scene, self.options)
        self._writer = VideoWriter(self.path, self.options.fps, (self.options.width, self.options.height))
        self.renderer_kind, self.renderer_note = self._pool.kind, self._pool.note
        if self.stills is not None:
            self.stills.on_start(sim)

    def on_step(self, step) -> None:
        if self._pool is not None:
            try:
                self._observe(step)
            except RecorderError as exc:
                self._give_up(exc)
        if self.stills is not None:
            self.stills.on_step(step)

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
                self.stills.on_end(sim, outcome)

    def _give_up(self, exc: RecorderError) -> None:
        """A worker failed: keep the video written so far, stop recording, let the run go on
        (a recorder must not change how a run ends)."""
        self.error = str(exc)
        self.close()
        warnings.warn(f"video recording stopped after {self.frames_written} frames: {exc}", RuntimeWarning,
                      stacklevel=3)

    def close(self) -> None:
        """Close the video and stop the workers now (idempotent); frames in flight are dropped.
        A video with no frame at all is removed (no player opens an empty container)."""
        writer, self._writer = self._writer, None
        pool, self._pool = self._pool, None
        try:
            if writer is not None:
                writer.close()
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
                self._ready[got[0]] = got[1]
                got = pool.get(0.0)
            while self.frames_written in self._ready:
                self._writer.write(self._ready.pop(self.frames_written))
                self.frames_written += 1
            if self._submitted - self.frames_written <= until:
                return
            got = pool.get(timeout_s)
            if got is None:
                return
            self._ready[got[0]] = got[1]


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
        sample = self._observe(step)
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
        if not cv2.imwrite(str(path), image):
            raise OSError(f"could not write {path}")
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
            shot = renderer.render_bodies(camera)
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
        scale = _text_scale(image)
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
        boxes = []
        for label, pixel in labels:  # each moment's time under it, unless it would overlap another
            (w, h), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
            x = int(np.clip(pixel[0] - w / 2, 4, image.shape[1] - w - 4))
            y = int(np.clip(pixel[1] + h + 6, h + 4, image.shape[0] - 6))
            box = (x - 6, y - h - 6, x + w + 6, y + 6)
            if all(box[2] < b[0] or b[2] < box[0] or box[3] < b[1] or b[3] < box[1] for b in boxes):
                boxes.append(box)
                draw_text(image, label, (x, y), scale=scale)
        title = f"formation at {len(picks)} moments, t = 0 - {self.history[picks[-1]].t:.1f} s"
        draw_text(image, title, (int(8 * scale / 0.5), int(20 * scale / 0.5)), scale=scale)
        return image
