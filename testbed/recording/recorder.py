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
exactly, so the video and the snapshots see the same camera at the same instant. ``overhead``
looks straight down on the same smoothed centroid, +y up in the image; its image height spans
``view_height`` of ground (default ``OVERHEAD_REACH`` formation radii each side of the centre,
which holds the formation whichever way it turns), so a large formation can be shown at a
scale where each robot is readable without framing the whole path. ``top`` looks straight down
on everywhere the formation can go (the path grown by the robots' reach from the leader) and
the obstacles; ``fixed`` uses the scenario's eye and target.

Renderers: ``renderer`` of the scenario (``testbed.recording.camera.Renderer``). EGL still draws a false
straight shading edge across thin bodies — the 5 cm carried plate — that its shadow map gets
wrong (the ground's is avoided, see ``testbed.worlds.bullet``); ``tiny`` draws none.

Overlays (OpenCV, through the same camera, on the ground plane unless said): the reference
path, the virtual leader (cross), each robot (a dot in its colour) with its reference point
(ring) and the line between them (the tracking error), the formation edges between the
reference points (``formation.live_edges``), each obstacle's activation circle, the payload's
goal region, a red line between robots whose rims come within ``CLOSE_GAP_M``; in image space
the robots' ids, a legend (moved to a corner without robots), a scale bar for top views and a
status line (time, path %, shape error and largest ρ_i in cm, payload to goal, and the active
safety or fault event: ``step_event``). The activation circle has radius r_ob + d_OA + r_robot:
the tracker measures d_OA from the robot's rim to the obstacle's surface, so this is where a
robot *centre* turns obstacle avoidance on. What the render world changes to make every robot
readable is in ``FrameRenderer``.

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

import contextlib
import ctypes
import math
import multiprocessing
import os
import queue
import time
import traceback
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from controllers.geometry import box_corners
from testbed.build import payload_spec
from testbed.worlds.bullet import OBSTACLE_HEIGHT_M, BulletWorld, PayloadSpec
from testbed.recording.camera import Camera, FollowSmoother, Renderer
from testbed.processes import become_worker, spawn_context, start_workers
from testbed.quiet import native_output
from testbed.recording.ground import GRID_M, GroundPainter
from testbed.recording.overlay import (LEGEND_CORNERS, OverlayStyle, draw_edges, draw_goal_region, draw_legend,
                                       draw_marker, draw_overlays, draw_payload, draw_points, draw_robot_ids,
                                       draw_segments, draw_text, draw_tracking, legend_box, scale_bar)
from testbed.recording.video import VideoWriteError, VideoWriter

FOLLOW_TIME_CONSTANT_S = 0.5      # video seconds: the follow camera's lag behind the centroid
FOLLOW_ELEVATION_DEG = 40.0
FOLLOW_REACH = 1.5                # the follow camera's half-height of view, in formation radii
FOLLOW_AZIMUTH_DEG = -90.0        # seen from −y, so a path along +x runs left to right
OVERHEAD_REACH = 1.1              # the overhead camera's half-height of view, in formation radii
COMPOSITE_MOMENTS = 6
HISTORY = 1000                    # composite candidates kept over a run (see StillsRecorder)
_TIME_EPS_S = 1e-9
_HIDDEN_XY = 1.0e4                # where bodies go to be out of every view (composite background)
OBSTACLE_RGBA = (0.32, 0.33, 0.38, 1.0)
CLOSE_GAP_M = 0.10                # robots whose rims come this close are marked in the frame
VISIBLE_PIXELS = 100              # a robot counts as visible in a frame with this many pixels
# robot colours, BGR: saturated, told apart from each other and from the grey ground and tan plate
ROBOT_BGR = ((200, 110, 30), (40, 40, 210), (60, 160, 40), (160, 50, 160), (20, 140, 230), (170, 160, 20),
             (90, 90, 90), (120, 60, 200))


class RecorderError(RuntimeError):
    """The recorder cannot go on (a render worker failed or died, the video cannot be written)."""


class RecorderWarning(RuntimeWarning):
    """Recording stopped early; the run went on (``VideoRecorder.error`` says why)."""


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
    path_length_m: float = 0.0
    goal_xy: np.ndarray | None = None     # (2,) where the payload should end, or None
    goal_radius_m: float = 0.0
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))   # (B, 5) walls: x, y, lx, ly, yaw rad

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
            path_length_m=float(setup.path.length),
            goal_xy=None if setup.goal is None else np.array(setup.goal, dtype=float),
            goal_radius_m=float(scenario.payload.goal_radius),
            robot=setup.robot,
            boxes=np.asarray(setup.boxes, dtype=float).reshape(-1, 5),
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
        if len(self.boxes):
            points.append(box_corners(self.boxes).reshape(-1, 2))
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
                           boxes=[tuple(b) for b in self.boxes],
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
    shape_error_m: float = float("nan")   # the formation's shape error of the true positions
    rho_max_m: float = float("nan")       # the largest tracking error ρ_i
    event: str = ""                       # the active fault or safety event, for the status line

    @classmethod
    def from_step(cls, step, formation=None) -> "Sample":
        payload = None if step.payload_pose is None else np.array(step.payload_pose, dtype=float)
        ref = step.reference
        rho = getattr(step, "rho", None)
        rho = getattr(ref, "rho", None) if rho is None else rho
        shape = float("nan") if formation is None else float(formation.shape_error(step.truth.position))
        return cls(float(step.t), np.array(step.truth.pose, dtype=float), payload,
                   np.array(ref.position, dtype=float), np.array(ref.leader, dtype=float),
                   float(ref.s0), float(ref.formation_value), shape,
                   float(np.max(rho)) if rho is not None and np.size(rho) else float("nan"), step_event(step))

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
                      lerp(self.formation_value, later.formation_value),
                      lerp(self.shape_error_m, later.shape_error_m), lerp(self.rho_max_m, later.rho_max_m),
                      self.event)


def step_event(step) -> str:
    """The status line's event: a safety filter's intervention (``step.safety``, a
    ``controllers.protocols.SafetyResult``) and any active faults (``step.faults``: names, or
    objects with a ``name``), read with defaults so a Step without them gives ""."""
    parts = []
    faults = getattr(step, "faults", None) or ()
    if isinstance(faults, dict):
        faults = [name for name, on in faults.items() if on]
    names = [str(getattr(f, "name", f)) for f in faults]
    if names:
        parts.append("fault " + ", ".join(names))
    safety = getattr(step, "safety", None)
    if safety is not None:
        if getattr(safety, "infeasible", False):
            parts.append("safety: infeasible, braking")
        elif getattr(safety, "active", False):
            parts.append(f"safety active ({float(getattr(safety, 'correction', 0.0)):.2f})")
    return "   ".join(parts)


class FrameRenderer:
    """One render world and the drawing of a frame: ``render(sample, camera)`` → BGR image.

    What makes every robot readable (``robots_visible``): the world's ground body is moved out
    of view and the ground painted under the bodies (``testbed.recording.ground``); each robot's
    chassis gets its own colour (``ROBOT_BGR``, the colour of its id label); a carried plate is
    not rendered but drawn over the render translucent with a solid outline
    (``draw_payload``), so the robots under it show through. Overlays on the ground plane are
    drawn translucent where a body covers them (the segmentation mask says where), not painted
    over it. Only this render world changes: the simulation's world is untouched.

    After ``render``: ``last_visible`` is the fraction of robots with at least
    ``VISIBLE_PIXELS`` pixels in the segmentation mask of that frame.
    """

    def __init__(self, scene: RenderScene, renderer: str = "auto", overlays: bool = True, speed: float = 1.0):
        self.scene = scene
        self.world = scene.build_world(renderer)
        self.kind = self.world.renderer_kind
        self.note = self.world.renderer.note
        self.overlays = overlays
        self.speed = float(speed)
        self.ground = GroundPainter()
        self.last_visible = float("nan")
        world = self.world
        client = world.client
        client.resetBasePositionAndOrientation(world.plane_id, [0.0, 0.0, -_HIDDEN_XY], [0.0, 0.0, 0.0, 1.0])
        deck = next((j for j in range(client.getNumJoints(world.robot_ids[0]))
                     if client.getJointInfo(world.robot_ids[0], j)[12] == b"deck"), None)
        for i, body in enumerate(world.robot_ids):
            rgb = np.array(robot_bgr(i)[::-1]) / 255.0
            client.changeVisualShape(body, -1, shapeIndex=0, rgbaColor=[*rgb, 1.0])   # the chassis, not the nose
            if deck is not None:
                client.changeVisualShape(body, deck, rgbaColor=[*(0.8 * rgb + 0.2), 1.0])
        for body in world.obstacle_ids:   # slate, so that no robot colour is mistaken for one
            client.changeVisualShape(body, -1, rgbaColor=list(OBSTACLE_RGBA))
        self.plate = scene.payload is not None and scene.payload.mode == "carry"
        self._robot_ids = np.array(world.robot_ids, dtype=np.int64)
        self._id_limit = int(max(world.robot_ids + world.obstacle_ids + [world.payload_id or 0])) + 1
        if self.plate:   # drawn, not rendered (see draw_payload)
            client.resetBasePositionAndOrientation(world.payload_id, [-_HIDDEN_XY, -_HIDDEN_XY, 1.0], [0, 0, 0, 1])

    def place(self, robot_pose, payload_pose=None) -> None:
        world = self.world
        payload = payload_pose if world.payload_id is not None and not self.plate else None
        world.set_state(robot_pose, payload)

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

    def render_layers(self, camera: Camera, payload_pose=None) -> tuple[np.ndarray, np.ndarray]:
        """The bodies on the painted ground, the carried plate drawn in, and the mask of pixels
        covered by a body (the plate included)."""
        image, seg = self.world.renderer.render_layers(camera)
        empty = seg < 0
        np.copyto(image, self.ground.paint(camera), where=empty[..., None])
        counts = np.bincount(seg.ravel() + 1, minlength=self._id_limit + 2)[1:]
        self.last_visible = float(np.mean(counts[self._robot_ids] >= VISIBLE_PIXELS))
        covered = ~empty
        if self.plate and payload_pose is not None:
            covered |= draw_payload(image, camera, payload_pose, self.scene.payload.size_m,
                                    self._obstacles_in_front(camera, payload_pose, seg))
        return image, covered

    def _obstacles_in_front(self, camera, payload_pose, seg):
        """Pixels of obstacles nearer the camera than the plate's centre: drawn over the plate."""
        ids = self.world.obstacle_ids
        if not ids:
            return None
        eye = np.asarray(camera.eye)
        plate = np.linalg.norm(np.asarray(payload_pose[:3]) - eye)
        near = [body for body, o in zip(ids, self.scene.obstacles)
                if np.linalg.norm(np.r_[o[:2], 0.5 * OBSTACLE_HEIGHT_M] - eye) < plate]
        return np.isin(seg, near) if near else None

    def render_bodies(self, camera: Camera, payload_pose=None) -> np.ndarray:
        return self.render_layers(camera, payload_pose)[0]

    def render(self, sample: Sample, camera: Camera) -> np.ndarray:
        self.place(sample.robot_pose, sample.payload_pose)
        image, covered = self.render_layers(camera, sample.payload_pose)
        if self.overlays:
            self.draw(image, camera, sample, covered)
        return image

    def draw(self, image, camera, sample: Sample, covered=None):
        scene = self.scene
        layer = image.copy()
        style = OverlayStyle()
        if scene.goal_xy is not None and scene.goal_radius_m > 0:
            draw_goal_region(layer, camera, scene.goal_xy, scene.goal_radius_m, style.goal_color)
        draw_overlays(
            layer, camera,
            reference_path=scene.path_xy, virtual_leader=sample.leader_xy,
            robot_xy=None, reference_xy=sample.reference_xy,
            formation_edges=scene.edges if len(scene.edges) else None,
            obstacle_xy=scene.obstacles[:, :2] if len(scene.obstacles) else None,
            obstacle_radius_m=scene.activation_radius_m if len(scene.obstacles) else None, style=style)
        many = len(sample.robot_pose) > 40
        colours = [robot_bgr(i) for i in range(len(sample.robot_pose))]
        draw_tracking(layer, camera, sample.robot_pose[:, :2], sample.reference_xy, colours, style.reference_color,
                      radius_px=2 if many else 4)
        if covered is not None:   # behind a body: translucent, not painted over it
            blend = cv2.addWeighted(layer, 0.35, image, 0.65, 0.0)
            np.copyto(layer, blend, where=covered[..., None])
        image[:] = layer
        scale = _text_scale(image)
        if not many:
            self._draw_close_pairs(image, camera, sample.robot_pose[:, :2], scale)
            draw_robot_ids(image, camera, sample.robot_pose[:, :2], scene.robot_radius_m, colours, scale)
        draw_text(image, self.status(sample), (int(8 * scale / 0.5), int(20 * scale / 0.5)), scale=scale)
        items = self.legend_items(style)
        if camera.up != (0.0, 0.0, 1.0):   # straight down: a scale bar holds everywhere in the frame
            bar = scale_bar(camera, image.shape[1])
            if bar is not None:
                items.append(("bar", f"{bar[0]:g} m", (255, 255, 255), bar[1]))
        self._corner = self._legend_corner(image.shape, items, camera, sample, 0.8 * scale)
        draw_legend(image, items, scale=0.8 * scale, corner=self._corner)
        return image

    def _legend_corner(self, shape, items, camera, sample, scale) -> str:
        """The legend's corner: the last one used while no robot, the leader or the goal is
        under it, else the first free one (the one covering fewest of them)."""
        points = [sample.robot_pose[:, :2], sample.leader_xy[None, :]]
        if self.scene.goal_xy is not None:
            points.append(self.scene.goal_xy[None, :])
        pixels, ok = camera.project(np.c_[np.vstack(points), np.zeros(sum(len(p) for p in points))])
        pixels = pixels[ok]
        reach = 4.0 + 30.0 * scale

        def covered(corner):
            x0, y0, w, h = legend_box(shape, items, scale, corner)
            inside = ((pixels[:, 0] > x0 - reach) & (pixels[:, 0] < x0 + w + reach)
                      & (pixels[:, 1] > y0 - reach) & (pixels[:, 1] < y0 + h + reach))
            return int(inside.sum())

        current = getattr(self, "_corner", LEGEND_CORNERS[0])
        if covered(current) == 0:
            return current
        return min(LEGEND_CORNERS, key=lambda c: (covered(c), LEGEND_CORNERS.index(c)))

    def _draw_close_pairs(self, image, camera, xy, scale) -> None:
        """A red line and the centre distance between robots whose rims are within
        ``CLOSE_GAP_M`` (or overlap: the kinematic worlds do not collide)."""
        r = self.scene.robot_radius_m
        for i in range(len(xy)):
            for j in range(i + 1, len(xy)):
                d = float(np.hypot(*(xy[i] - xy[j])))
                if d - 2.0 * r > CLOSE_GAP_M:
                    continue
                draw_segments(image, camera, xy[i][None], xy[j][None], (0, 0, 255), thickness=2)
                mid, ok = camera.project(np.r_[0.5 * (xy[i] + xy[j]), 0.0][None])
                if ok[0]:
                    label = f"{i}-{j} {100 * d:.1f} cm apart" + (" (overlap)" if d < 2 * r else "")
                    draw_text(image, label, (int(mid[0, 0]) + 8, int(mid[0, 1]) + 24), color=(80, 80, 255),
                              scale=scale)

    def status(self, sample: Sample) -> str:
        """The status line, in units a person reads."""
        scene = self.scene
        parts = [f"t {sample.t:5.1f} s"]
        if scene.path_length_m > 0:
            parts.append(f"path {100.0 * min(sample.s0 / scene.path_length_m, 1.0):3.0f} %")
        if np.isfinite(sample.shape_error_m):
            parts.append(f"shape err {100.0 * sample.shape_error_m:.1f} cm")
        if np.isfinite(sample.rho_max_m):
            parts.append(f"max rho {100.0 * sample.rho_max_m:.1f} cm")
        if scene.goal_xy is not None and sample.payload_pose is not None:
            parts.append(f"payload {np.hypot(*(sample.payload_pose[:2] - scene.goal_xy)):.2f} m to goal")
        if self.speed != 1.0:
            parts.append(f"x{self.speed:g}")
        if sample.event:
            parts.append(sample.event)
        return "   ".join(parts)

    def legend_items(self, style) -> list:
        scene = self.scene
        items = [("leader", "virtual leader x0", style.leader_color),
                 ("ring", "reference x_id", style.reference_color),
                 ("dot", "robot i (its colour)", robot_bgr(0)),
                 ("line", "tracking error", style.reference_color)]
        if len(scene.edges):
            items.append(("line", "formation edge", style.edge_color))
        items.append(("line", "path p0(s)", style.path_color))
        if len(scene.obstacles):
            items.append(("ring", "obstacle d_OA", style.circle_color))
        if scene.goal_xy is not None and scene.goal_radius_m > 0:
            items.append(("disc", "goal region", style.goal_color))
        items.append(("grid", f"grid {GRID_M:g} m", (110, 116, 118)))
        return items

    def close(self) -> None:
        self.world.close()


def robot_bgr(i: int) -> tuple[int, int, int]:
    """Robot i's colour (BGR), on its chassis and its id label."""
    return ROBOT_BGR[i % len(ROBOT_BGR)]


def _text_scale(image) -> float:
    """OpenCV font scale for an image: 0.5 at 480 rows, within [0.3, 0.8]."""
    return float(np.clip(image.shape[0] / 960.0, 0.3, 0.8))


# -- cameras ---------------------------------------------------------------------------------


class CameraRig:
    """The camera at each sampled time, for one of the four modes (module docstring).

    ``advance(t, centroid_xy)`` must be called in time order; in follow and overhead mode it
    advances the smoother (with ``dt`` in video time, simulated dt / speed). ``camera()`` is the
    camera at the last time advanced to.
    """

    def __init__(self, scene: RenderScene, options):
        self.mode = options.camera
        self.speed = float(options.speed)
        size = dict(width_px=int(options.width), height_px=int(options.height))
        view_height = options.view_height
        self._last_t = None
        self._camera = None
        self._smoother = None   # follow and overhead: the centroid they look at
        start_xy = scene.start_pose[:, :2].mean(axis=0)
        if self.mode == "top":
            self._camera = Camera.top(scene.bbox_xy(), **size)
        elif self.mode == "fixed":
            self._camera = Camera.fixed(options.eye, options.target, **size)
        elif self.mode == "follow":
            tan_half = math.tan(math.radians(30.0))   # Camera.follow's 60° vertical field of view
            if view_height is None:
                distance = max(2.0, FOLLOW_REACH * scene.formation_radius_m() / tan_half + 0.5)
            else:
                distance = 0.5 * float(view_height) / tan_half
            self._target_z = scene.deck_height_m
            self._camera = Camera.follow((*start_xy, self._target_z), distance_m=distance,
                                         azimuth_deg=FOLLOW_AZIMUTH_DEG, elevation_deg=FOLLOW_ELEVATION_DEG, **size)
        elif self.mode == "overhead":
            half_y = (0.5 * float(view_height) if view_height is not None
                      else OVERHEAD_REACH * scene.formation_radius_m())
            half_x = half_y * size["width_px"] / size["height_px"]
            self._target_z = 0.0
            self._camera = Camera.top((start_xy[0] - half_x, start_xy[1] - half_y, start_xy[0] + half_x,
                                       start_xy[1] + half_y), margin=0.0, min_half_extent_m=0.0, **size)
        else:
            raise ValueError(f"camera must be follow, overhead, top or fixed, got {self.mode!r}")
        if self.mode in ("follow", "overhead"):
            self._smoother = FollowSmoother(FOLLOW_TIME_CONSTANT_S)

    def advance(self, t: float, centroid_xy) -> None:
        if self._smoother is None:
            return
        dt = 0.0 if self._last_t is None else max(t - self._last_t, 0.0) / self.speed
        self._last_t = t
        self._smoother.update(np.asarray(centroid_xy, dtype=float), dt)

    def camera(self) -> Camera:
        if self._smoother is not None and self._smoother.value is not None:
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
        sample = Sample.from_step(step, self.setup.formation)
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
        image = self._renderer.render(sample, camera)
        self._done.append((index, image, self._renderer.last_visible))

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
    # No _frames_from_mmap here: a frame's dozen full-size temporaries (ground, mask, blends)
    # would each be mapped and unmapped, a third of the worker's time in page faults; a
    # worker's heap is reused frame after frame, it is the main process that collects frames.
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
            image = renderer.render(sample, camera)
            results.put(("frame", index, image, renderer.last_visible))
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
        """The next (index, image, robots visible), or None after ``timeout_s``; raises RecorderError when a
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
                return message[1], message[2], message[3]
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
