"""What a frame of the recording shows and how it is drawn: the scene (``RenderScene``), a logged
instant (``Sample``) and the renderer of one frame (``FrameRenderer``, in its own DIRECT PyBullet
world with the bodies teleported to the logged poses, ``BulletWorld.set_state``; the simulation's
world is never touched).

Time. Video time is simulated time divided by ``speed``: frame k shows simulated time
k · speed / fps, so a run of T seconds gives T · fps / speed frames (± 1). A frame between two
control steps is interpolated linearly between them (headings the short way round, the
payload's quaternion normalized-linearly); the video is a picture of the log, not more data.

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

One module (under 600 lines): the scene and the sample are ``FrameRenderer``'s inputs
(the recorders build them, the renderer alone reads them), and the legend and colour helpers at
the end place the renderer's marks; the drawing primitives are ``testbed.recording.overlay``'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from controllers.geometry import box_corners
from testbed.build import payload_spec
from testbed.recording.camera import Camera, Renderer, Window
from testbed.recording.ground import GRID_M, GroundPainter
from testbed.recording.overlay import (
    FAULT_BGR,
    HEADING_BGR,
    LEGEND_CORNERS,
    ROBOT_BGR,
    STATUS_SEPARATOR,
    OverlayStyle,
    draw_goal_region,
    draw_headings,
    draw_legend,
    draw_overlays,
    draw_payload,
    draw_robot_ids,
    draw_segments,
    draw_status,
    draw_text,
    draw_tracking,
    legend_box,
    scale_bar,
)
from testbed.worlds.bullet import OBSTACLE_HEIGHT_M, BulletWorld, PayloadSpec

_HIDDEN_XY = 1.0e4                # where bodies go to be out of every view (composite background)
OBSTACLE_RGBA = (0.32, 0.33, 0.38, 1.0)
CLOSE_GAP_M = 0.10                # robots whose rims come this close are marked in the frame
WINDOW_MARGIN_PX = 2             # PyBullet's render window reaches this far past the bodies' boxes
VISIBLE_PIXELS = 100              # a robot counts as visible in a frame with this many pixels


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
    legend_corner: str | None = None   # the legend's corner for the whole run (None: the first frame's free one)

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

    def extent_points(self) -> np.ndarray:
        """(8, 3) the corners of ``bbox_xy`` (grown to hold the goal region) on the ground and at
        the tallest body's height: what the ``overview`` camera frames."""
        x0, y0, x1, y1 = self.bbox_xy()
        if self.goal_xy is not None:
            r = self.goal_radius_m
            x0, y0 = min(x0, self.goal_xy[0] - r), min(y0, self.goal_xy[1] - r)
            x1, y1 = max(x1, self.goal_xy[0] + r), max(y1, self.goal_xy[1] + r)
        top = OBSTACLE_HEIGHT_M if len(self.obstacles) or len(self.boxes) else self.deck_height_m
        return np.array([[x, y, z] for z in (0.0, top) for x in (x0, x1) for y in (y0, y1)])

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
        parts.append("FAULT " + ", ".join(names))
    replans = int(getattr(step, "replans", 0) or 0)
    if replans:
        parts.append(f"replans {replans}")
    safety = getattr(step, "safety", None)
    if safety is not None:
        if getattr(safety, "infeasible", False):
            parts.append("safety: infeasible, braking")
        elif getattr(safety, "active", False):
            parts.append(f"safety filter: commands changed by {float(getattr(safety, 'correction', 0.0)):.2f} m/s")
    return STATUS_SEPARATOR.join(parts)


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
        self.windowed = True   # PyBullet renders only where a body can be (body_window)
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
        # what PyBullet draws: (body, links) that move, and the corners of those that do not
        moving = world.robot_ids + ([world.payload_id] if world.payload_id is not None and not self.plate else [])
        self._moving = [(body, range(-1, client.getNumJoints(body))) for body in moving]
        static = [(body, range(-1, client.getNumJoints(body))) for body in world.obstacle_ids + world.box_ids]
        self._static_corners = self._corners(static)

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

    def _corners(self, bodies) -> np.ndarray:
        """(8·K, 3) the corners of the bounding boxes of every link of ``bodies``."""
        client = self.world.client
        boxes = [client.getAABB(body, link) for body, links in bodies for link in links]
        if not boxes:
            return np.zeros((0, 3))
        low, high = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
        pick = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=bool)
        return np.where(pick[None, :, :], high[:, None, :], low[:, None, :]).reshape(-1, 3)

    def body_window(self, camera: Camera) -> Window | None:
        """The part of ``camera``'s image where PyBullet can draw a body: the bounding rectangle of
        every link's bounding box, grown by ``WINDOW_MARGIN_PX`` (None: the whole image, when a
        box reaches behind the camera)."""
        corners = np.vstack([self._corners(self._moving), self._static_corners])
        width, height = camera.width_px, camera.height_px
        if not len(corners):
            return Window(camera, 0, 0, 0, 0)
        pixels, in_front = camera.project(corners)
        if not in_front.all():
            return None
        low = np.floor(pixels.min(axis=0)).astype(int) - WINDOW_MARGIN_PX
        high = np.ceil(pixels.max(axis=0)).astype(int) + 1 + WINDOW_MARGIN_PX
        col0, row0 = max(int(low[0]), 0), max(int(low[1]), 0)
        col1, row1 = min(int(high[0]), width), min(int(high[1]), height)
        if col1 <= col0 or row1 <= row0:
            return Window(camera, 0, 0, 0, 0)
        return Window(camera, col0, row0, col1, row1)

    def _render_bodies(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, tuple]:
        """The bodies on the painted ground, the segmentation mask of PyBullet's window (−1: no
        body) and the window's (rows, cols) slices. PyBullet renders only the window where a body
        can be (``body_window``): its per-pixel cost is most of a frame's, and the bodies cover a
        small part of most frames; outside it no body is drawn."""
        window = self.body_window(camera) if self.windowed else None
        if window is None:
            image, seg = self.world.renderer.render_layers(camera)
            cv2.copyTo(self.ground.paint(camera), (seg < 0).view(np.uint8), image)   # np.copyto(where=) is ~50× slower
            return image, seg, (slice(None), slice(None))
        image = self.ground.paint(camera)
        drawn = (slice(window.row0, window.row1), slice(window.col0, window.col1))
        if not (window.width_px and window.height_px):
            return image, np.full((window.height_px, window.width_px), -1, np.int32), drawn
        part, part_seg = self.world.renderer.render_layers(window)
        cv2.copyTo(part, (part_seg >= 0).view(np.uint8), image[drawn])
        return image, part_seg, drawn

    def render_layers(self, camera: Camera, payload_pose=None) -> tuple[np.ndarray, np.ndarray]:
        """The bodies on the painted ground, the carried plate drawn in, and the mask of pixels
        covered by a body (the plate included)."""
        image, seg, drawn = self._render_bodies(camera)
        counts = np.bincount(seg.ravel() + 1, minlength=self._id_limit + 2)[1:]
        self.last_visible = float(np.mean(counts[self._robot_ids] >= VISIBLE_PIXELS))
        covered = np.zeros(image.shape[:2], bool)
        covered[drawn] = seg >= 0
        if self.plate and payload_pose is not None:
            covered |= draw_payload(image, camera, payload_pose, self.scene.payload.size_m,
                                    self._obstacles_in_front(camera, payload_pose, seg, drawn))
        return image, covered

    def _obstacles_in_front(self, camera, payload_pose, seg, drawn):
        """Pixels of obstacles nearer the camera than the plate's centre (``seg`` is the mask of
        the ``drawn`` window of the frame): drawn over the plate."""
        ids = self.world.obstacle_ids
        if not ids:
            return None
        eye = np.asarray(camera.eye)
        plate = np.linalg.norm(np.asarray(payload_pose[:3]) - eye)
        near = [body for body, o in zip(ids, self.scene.obstacles)
                if np.linalg.norm(np.r_[o[:2], 0.5 * OBSTACLE_HEIGHT_M] - eye) < plate]
        if not near:
            return None
        keep = np.zeros((camera.height_px, camera.width_px), bool)
        keep[drawn] = np.isin(seg, near)
        return keep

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
        layer = image   # the ground overlays go straight on; under the bodies they are blended back below
        under = region = None
        if covered is not None:
            x, y, w, h = cv2.boundingRect(covered.view(np.uint8))
            if w and h:
                region = (slice(y, y + h), slice(x, x + w))
                under = image[region].copy()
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
        if under is not None:   # behind a body: translucent, not painted over it (only where a body is)
            drawn = layer[region]
            blend = cv2.addWeighted(drawn, 0.35, under, 0.65, 0.0)
            cv2.copyTo(blend, covered[region].view(np.uint8), drawn)   # boolean indexing: ~100× slower
        scale = text_scale(image)
        if not many:
            self._draw_close_pairs(image, camera, sample.robot_pose[:, :2], scale)
            draw_headings(image, camera, sample.robot_pose, scene.robot_radius_m, scene.deck_height_m)
            draw_robot_ids(image, camera, sample.robot_pose[:, :2], scene.robot_radius_m, colours, scale,
                           scene.deck_height_m, sample.robot_pose[:, 2])
        status_bottom = draw_status(image, self.status_parts(sample), scale, (int(8 * scale / 0.5), int(20 * scale / 0.5)))
        items = self.legend_items(style)
        if camera.up != (0.0, 0.0, 1.0):   # straight down: a scale bar holds everywhere in the frame
            bar = scale_bar(camera, image.shape[1])
            if bar is not None:
                items.append(("bar", f"{bar[0]:g} m", (255, 255, 255), bar[1]))
        if getattr(self, "_corner", None) is None:   # chosen once: a legend that jumps corners is not read
            self._corner = self.scene.legend_corner or self._legend_corner(image.shape, items, camera, sample,
                                                                           0.8 * scale, status_bottom + 4)
        draw_legend(image, items, scale=0.8 * scale, corner=self._corner, top_margin=status_bottom + 4)
        return image

    def _legend_corner(self, shape, items, camera, sample, scale, top_margin) -> str:
        """The legend's corner: the last one used while no robot, the leader or the goal is
        under it, else the first free one (the one covering fewest of them)."""
        points = [sample.robot_pose[:, :2], sample.leader_xy[None, :]]
        if self.scene.goal_xy is not None:
            points.append(self.scene.goal_xy[None, :])
        pixels, ok = camera.project(np.c_[np.vstack(points), np.zeros(sum(len(p) for p in points))])
        pixels = pixels[ok]
        reach = 4.0 + 30.0 * scale

        def covered(corner):
            x0, y0, w, h = legend_box(shape, items, scale, corner, top_margin)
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
        """The status line as one string."""
        return STATUS_SEPARATOR.join(p if isinstance(p, str) else p[0] for p in self.status_parts(sample))

    def status_parts(self, sample: Sample) -> list:
        """The status line's parts, in units a person reads, each saying what it measures: the
        robots' shape error (their pairwise distances against the formation's, omitted for a
        formation without edges) and the largest robot-to-reference distance ρ_i."""
        scene = self.scene
        parts = [f"t {sample.t:5.1f} s"]
        if scene.path_length_m > 0:
            parts.append(f"path {100.0 * min(sample.s0 / scene.path_length_m, 1.0):3.0f} %")
        if np.isfinite(sample.shape_error_m) and len(scene.edges):
            parts.append(f"robots' shape err {100.0 * sample.shape_error_m:.1f} cm")
        if np.isfinite(sample.rho_max_m):
            parts.append(f"robot-to-ref max {100.0 * sample.rho_max_m:.1f} cm")
        if scene.goal_xy is not None and sample.payload_pose is not None:
            parts.append(f"payload {np.hypot(*(sample.payload_pose[:2] - scene.goal_xy)):.2f} m to goal")
        if self.speed != 1.0:
            parts.append(f"x{self.speed:g}")
        parts.extend((event, FAULT_BGR) for event in sample.event.split(STATUS_SEPARATOR) if event)
        return parts

    def legend_items(self, style) -> list:
        return legend_items(self.scene, style)

    def close(self) -> None:
        self.world.close()


def legend_items(scene: RenderScene, style) -> list:
    """The legend's rows for ``scene`` (``draw_legend`` items)."""
    items = [("leader", "virtual leader x0", style.leader_color),
             ("ring", "reference x_id", style.reference_color),
             ("dot", "robot i (its colour)", robot_bgr(0)),
             ("line", "tracking error", style.reference_color),
             ("line", "heading", HEADING_BGR)]
    if len(scene.edges):
        items.append(("line", "formation edge", style.edge_color))
    items.append(("line", "path p0(s)", style.path_color))
    if len(scene.obstacles):
        items.append(("ring", "obstacle d_OA", style.circle_color))
    if scene.goal_xy is not None and scene.goal_radius_m > 0:
        items.append(("disc", "goal region", style.goal_color))
    items.append(("grid", f"grid {GRID_M:g} m", (110, 116, 118)))
    return items


def quiet_legend_corner(scene: RenderScene, camera: Camera, *, moving: bool) -> str:
    """The legend's corner for a whole run, seen through the run's first camera: the one
    (``LEGEND_CORNERS`` order on a tie) whose box covers fewest of the robots' start positions
    and the leader's, then fewest of what the run will show — for a camera that does not move,
    the path, the goal and the obstacles; for one that travels with the formation (follow,
    overhead: it translates, never turns), the path and the goal as seen from it at every
    moment, each point's offset from the leader then added to the start — then the one
    farthest from all of them. Chosen before the first frame, so every render process draws it in the
    same place."""
    start = np.vstack([scene.start_pose[:, :2], scene.path_xy[:1]])
    if moving:
        # the leader at every ~0.25 m of the path; what lies around it then, seen from the start
        leader = scene.path_xy[::5]
        ahead = [scene.path_xy] + ([scene.goal_xy[None, :]] if scene.goal_xy is not None else [])
        shown = (np.vstack(ahead)[None, :, :] - leader[:, None, :]).reshape(-1, 2) + scene.path_xy[0]
    else:
        shown = np.vstack([scene.path_xy, scene.obstacles[:, :2]]
                          + ([scene.goal_xy[None, :]] if scene.goal_xy is not None else []))
    scale = 0.8 * text_scale(np.zeros((camera.height_px, 1)))
    items = legend_items(scene, OverlayStyle())
    reach = 4.0 + 30.0 * scale
    top_margin = int(2 * 40 * scale)   # two status lines

    def pixels_of(points):
        pixels, ok = camera.project(np.c_[points, np.zeros(len(points))])
        return pixels[ok]

    start_px, shown_px = pixels_of(start), pixels_of(shown)

    def covered(corner):
        """(start points under the box grown by ``reach``, shown points under it, − the distance
        in px from the box to the nearest point)"""
        x0, y0, w, h = legend_box((camera.height_px, camera.width_px), items, scale, corner, top_margin)

        def gaps(pixels):
            dx = np.maximum(np.maximum(x0 - pixels[:, 0], pixels[:, 0] - (x0 + w)), 0.0)
            dy = np.maximum(np.maximum(y0 - pixels[:, 1], pixels[:, 1] - (y0 + h)), 0.0)
            return np.hypot(dx, dy)

        start_gap, shown_gap = gaps(start_px), gaps(shown_px)
        nearest = min(start_gap.min(initial=np.inf), shown_gap.min(initial=np.inf))
        return int((start_gap < reach).sum()), int((shown_gap < reach).sum()), -float(nearest)

    return min(LEGEND_CORNERS, key=lambda c: (*covered(c), LEGEND_CORNERS.index(c)))


def robot_bgr(i: int) -> tuple[int, int, int]:
    """Robot i's colour (BGR), on its chassis and its id label."""
    return ROBOT_BGR[i % len(ROBOT_BGR)]


def text_scale(image) -> float:
    """OpenCV font scale for an image: 0.5 at 480 rows, within [0.3, 0.8]."""
    return float(np.clip(image.shape[0] / 960.0, 0.3, 0.8))
