"""Off-screen camera: pose, view and projection matrices, rendering, world → pixel projection.

One ``Camera`` value holds everything an image depends on (size, lens, pose). The render and
the overlays both go through ``Camera.view_matrix`` / ``Camera.projection_matrix``, so an
overlay drawn with ``Camera.project`` lands on the rendered geometry.

Conventions (PyBullet's, and OpenGL's):

- matrices are column-major 16-tuples, exactly what ``computeViewMatrix`` and
  ``computeProjectionMatrixFOV`` return (``tests/recording/test_camera.py`` checks they agree);
- ``fov_deg`` is the vertical field of view; aspect is width / height;
- pixel coordinates are (column, row) with (0, 0) the centre of the top-left pixel, row 0 at
  the top of the image as in ``getCameraImage`` and OpenCV.

Renderers: ``tiny`` is PyBullet's CPU TinyRenderer; ``egl`` is the EGL plugin
(``ER_BULLET_HARDWARE_OPENGL``; on a machine without a GPU it runs on Mesa llvmpipe);
``auto`` tries EGL and falls back to tiny. What the EGL plugin needs, learnt the hard way:

- it must be loaded before any body is created: bodies that exist when it loads are not
  converted to its renderer and never appear in its images;
- a plane crashes the process (segfault, at body creation) once the plugin is loaded, both as a
  URDF or ``createVisualShape`` plane visual and as a ``GEOM_PLANE`` collision shape without a
  visual (the plugin then draws the collision shape): give the ground a thin box visual;
- once loaded it renders every ``getCameraImage`` of that client, whatever ``renderer=`` says;
- render from the thread that loaded it (bullet3 issue #4477: other threads segfault);
- it ignores the ``shadow`` argument (it always draws its shadow map, whose edge can show as
  a straight shading boundary across a large ground), so shading differs from tiny; the
  geometry agrees (TinyRenderer samples pixel corners, so its images sit about half a pixel
  right of and above EGL's, which follows the pixel-centre rule that ``project`` uses).

Speed on this 2-core CPU-only machine (``benchmarks/bench_render.py``): TinyRenderer's time
grows with the pixel count and doubles with shadows on, so ``Renderer`` turns them off by
default; EGL on llvmpipe has a fixed cost of ~25 ms a frame, so tiny is faster at 320×240,
they are even at 640×480, and EGL is twice as fast at 1280×720.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np

from testbed.quiet import import_pybullet, native_output

pybullet = import_pybullet()

RENDERERS = ("auto", "tiny", "egl")


def look_at_view_matrix(eye, target, up) -> tuple[float, ...]:
    """The view matrix of ``computeViewMatrix(eye, target, up)``, column-major, in float64.

    Camera frame: x right, y up, looking down −z (OpenGL). Raises ValueError where the camera
    has no defined orientation (eye on target, or up parallel to the line of sight), where
    PyBullet returns NaNs.
    """
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    forward = target - eye
    if np.linalg.norm(forward) < 1e-9:
        raise ValueError(f"camera eye {eye.tolist()} coincides with its target")
    forward = forward / np.linalg.norm(forward)
    side = np.cross(forward, up)
    if np.linalg.norm(side) < 1e-9 * max(np.linalg.norm(up), 1.0):
        raise ValueError(f"camera up {up.tolist()} is parallel to the line of sight")
    side = side / np.linalg.norm(side)
    true_up = np.cross(side, forward)
    rows = np.array([
        [*side, -side @ eye],
        [*true_up, -true_up @ eye],
        [*-forward, forward @ eye],
        [0.0, 0.0, 0.0, 1.0],
    ])
    return tuple(rows.T.ravel().tolist())


def perspective_projection_matrix(fov_deg, aspect, near_m, far_m) -> tuple[float, ...]:
    """The projection matrix of ``computeProjectionMatrixFOV``, column-major, in float64."""
    y_scale = 1.0 / math.tan(math.radians(fov_deg) / 2.0)
    rows = np.array([
        [y_scale / aspect, 0.0, 0.0, 0.0],
        [0.0, y_scale, 0.0, 0.0],
        [0.0, 0.0, (far_m + near_m) / (near_m - far_m), 2.0 * far_m * near_m / (near_m - far_m)],
        [0.0, 0.0, -1.0, 0.0],
    ])
    return tuple(rows.T.ravel().tolist())


def _as_point(v, name) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"camera {name} must be 3 finite numbers, got {v!r}")
    return tuple(a.tolist())


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: image size, vertical field of view, clip planes and a look-at pose.

    Build one with ``Camera.fixed``, ``Camera.top``, ``Camera.overview`` or ``Camera.follow``; in follow mode move it
    every frame with ``moved_to(smoothed_centroid)``.
    """

    width_px: int
    height_px: int
    fov_deg: float
    near_m: float
    far_m: float
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self):
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"camera {name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"camera fov_deg must be in (0, 180), got {self.fov_deg!r}")
        if not 0.0 < self.near_m < self.far_m:
            raise ValueError(f"camera needs 0 < near_m < far_m, got {self.near_m!r}, {self.far_m!r}")
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name, _as_point(getattr(self, name), name))
        look_at_view_matrix(self.eye, self.target, self.up)  # fail now, not at the first frame

    @classmethod
    def fixed(cls, eye, target, *, width_px=640, height_px=480, fov_deg=60.0, near_m=0.05,
              far_m=100.0, up=(0.0, 0.0, 1.0)) -> Camera:
        """A camera at ``eye`` looking at ``target``."""
        return cls(width_px, height_px, fov_deg, near_m, far_m, eye, target, up)

    @classmethod
    def follow(cls, target, *, distance_m=4.0, azimuth_deg=-90.0, elevation_deg=35.0,
               width_px=640, height_px=480, fov_deg=60.0, near_m=0.05, far_m=100.0) -> Camera:
        """A camera ``distance_m`` from ``target``, seen from the target at ``azimuth_deg``
        (in the ground plane, from +x towards +y) and ``elevation_deg`` above the ground.

        The defaults look along +y from behind and above. Straight down (90°) has no up
        direction here: use ``Camera.top``.
        """
        if not -90.0 < elevation_deg < 89.0:
            raise ValueError(f"follow elevation_deg must be in (-90, 89), got {elevation_deg!r}; "
                             "use Camera.top for a view from straight above")
        if distance_m <= 0.0:
            raise ValueError(f"follow distance_m must be positive, got {distance_m!r}")
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        offset = distance_m * np.array([math.cos(el) * math.cos(az),
                                        math.cos(el) * math.sin(az),
                                        math.sin(el)])
        target = np.asarray(_as_point(target, "target"))
        return cls(width_px, height_px, fov_deg, near_m, far_m, target + offset, target)

    @classmethod
    def top(cls, bbox_xy, *, margin=0.1, ground_z_m=0.0, min_half_extent_m=0.5, width_px=640,
            height_px=480, fov_deg=60.0, near_m=0.05, far_m=100.0) -> Camera:
        """Straight down over ``bbox_xy = (x_min, y_min, x_max, y_max)``, +x to the right and +y
        up in the image, high enough that the box on the plane z = ``ground_z_m``, grown by
        ``margin`` (a fraction of each half-extent), fits the image whatever its aspect ratio.
        ``far_m`` is raised if the camera would sit beyond it.
        """
        x_min, y_min, x_max, y_max = (float(v) for v in bbox_xy)
        if x_max < x_min or y_max < y_min:
            raise ValueError(f"top bbox_xy must be (x_min, y_min, x_max, y_max), got {bbox_xy!r}")
        half_x = max(0.5 * (x_max - x_min), min_half_extent_m) * (1.0 + margin)
        half_y = max(0.5 * (y_max - y_min), min_half_extent_m) * (1.0 + margin)
        tan_half = math.tan(math.radians(fov_deg) / 2.0)
        aspect = width_px / height_px
        height_m = max(half_y / tan_half, half_x / (aspect * tan_half))
        centre = (0.5 * (x_min + x_max), 0.5 * (y_min + y_max))
        return cls(width_px, height_px, fov_deg, near_m, max(far_m, 2.0 * height_m),
                   (*centre, ground_z_m + height_m), (*centre, ground_z_m), (0.0, 1.0, 0.0))

    @classmethod
    def overview(cls, points_xyz, *, azimuth_deg=-90.0, elevation_deg=50.0, margin_px=(12, 12, 64, 12),
                 width_px=640, height_px=480, fov_deg=60.0, near_m=0.05, far_m=100.0) -> Camera:
        """An oblique camera, seen from ``azimuth_deg`` and ``elevation_deg`` (as ``follow``),
        as close as it can be with every one of ``points_xyz`` (N, 3) inside the image less
        ``margin_px`` (left, right, top, bottom: the top keeps room for the status line), the
        points' image centred in that room. For a talk: the whole path, obstacles and goal in
        one still frame."""
        points = np.asarray(points_xyz, dtype=float).reshape(-1, 3)
        if not len(points) or not np.isfinite(points).all():
            raise ValueError("overview needs finite points (N, 3)")
        left, right, top, bottom = margin_px
        room = np.array([[left, top], [width_px - 1 - right, height_px - 1 - bottom]], dtype=float)
        if (room[1] <= room[0]).any():
            raise ValueError(f"overview margins {margin_px} leave no room in a {width_px}×{height_px} image")
        spread = float(np.max(np.ptp(points, axis=0))) or 1.0

        def camera(target, distance):
            return cls.follow(target, distance_m=distance, azimuth_deg=azimuth_deg, elevation_deg=elevation_deg,
                              width_px=width_px, height_px=height_px, fov_deg=fov_deg, near_m=near_m,
                              far_m=max(far_m, 4.0 * distance + 2.0 * spread))

        def fits(target, distance):
            pixels, ok = camera(target, distance).project(points)
            return ok.all() and (pixels >= room[0]).all() and (pixels <= room[1]).all(), pixels

        target = 0.5 * (points.min(axis=0) + points.max(axis=0))
        target[2] = 0.0
        az = math.radians(azimuth_deg)
        side = np.array([-math.sin(az), math.cos(az), 0.0])        # image right, on the ground
        away = -np.array([math.cos(az), math.sin(az), 0.0])        # image up, on the ground
        for _ in range(6):   # fit the distance, then centre the points' image in the room; repeat
            near, far = 1e-3, 10.0 * spread + 1.0
            while not fits(target, far)[0]:
                far *= 2.0
            for _ in range(40):
                mid = 0.5 * (near + far)
                near, far = (near, mid) if fits(target, mid)[0] else (mid, far)
            _, pixels = fits(target, far)
            shift_px = 0.5 * (pixels.min(axis=0) + pixels.max(axis=0)) - room.mean(axis=0)
            metres_per_px = 2.0 * far * math.tan(math.radians(fov_deg) / 2.0) / height_px
            if np.all(np.abs(shift_px) < 0.5):
                break
            target = target + metres_per_px * (shift_px[0] * side
                                               - shift_px[1] * away / math.sin(math.radians(elevation_deg)))
        return camera(target, far)

    def moved_to(self, target) -> Camera:
        """The same camera translated so that it looks at ``target`` (follow mode). A translation
        keeps every checked property, so the new value skips ``__post_init__`` (its view check was
        a third of the follow camera's cost in the main process, once a frame)."""
        target = _as_point(target, "target")
        eye = tuple((np.asarray(self.eye) + (np.asarray(target) - np.asarray(self.target))).tolist())
        moved = object.__new__(Camera)
        fields = {name: getattr(self, name) for name in ("width_px", "height_px", "fov_deg", "near_m", "far_m", "up")}
        moved.__dict__.update(fields, eye=eye, target=target)
        return moved

    @property
    def aspect(self) -> float:
        return self.width_px / self.height_px

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels): a unit-depth offset of 1 m moves this far."""
        return 0.5 * self.height_px / math.tan(math.radians(self.fov_deg) / 2.0)

    @cached_property
    def view_matrix(self) -> tuple[float, ...]:
        return look_at_view_matrix(self.eye, self.target, self.up)

    @cached_property
    def projection_matrix(self) -> tuple[float, ...]:
        return perspective_projection_matrix(self.fov_deg, self.aspect, self.near_m, self.far_m)

    @cached_property
    def _clip_matrix_t(self) -> np.ndarray:
        """(P·V)ᵀ: world → clip space for row vectors, built once per camera."""
        view = np.asarray(self.view_matrix).reshape(4, 4).T
        projection = np.asarray(self.projection_matrix).reshape(4, 4).T
        return (projection @ view).T

    def project(self, points_xyz) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) m → pixel coordinates (N, 2) (column, row), and in_front (N,).

        Uses the render's own matrices: clip = P·V·[x, y, z, 1], pixel = ((ndc_x + 1)·W/2 − ½,
        (1 − ndc_y)·H/2 − ½). Points on or behind the camera plane get NaN pixels and
        ``in_front`` False; points in front but outside the image keep their (off-image)
        coordinates, which OpenCV clips when drawing.
        """
        points = np.asarray(points_xyz, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"project needs points of shape (N, 3), got {points.shape}")
        # filled in place, not np.c_ / np.column_stack: the overlays project a dozen small sets a frame
        homogeneous = np.ones((len(points), 4))
        homogeneous[:, :3] = points
        clip = homogeneous @ self._clip_matrix_t
        w = clip[:, 3]
        in_front = w > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :2] / w[:, None]
        pixels = np.empty((len(points), 2))
        pixels[:, 0] = (ndc[:, 0] + 1.0) * 0.5 * self.width_px - 0.5
        pixels[:, 1] = (1.0 - ndc[:, 1]) * 0.5 * self.height_px - 0.5
        pixels[~in_front] = np.nan
        return pixels, in_front


@dataclass(frozen=True)
class Window:
    """The pixels ``[col0, col1) × [row0, row1)`` of ``camera``'s image as a camera of their own:
    the same view, a projection cut down to that rectangle (an off-axis frustum), so a render of
    it is the full render's crop, at the cost of its own pixels only."""

    camera: Camera
    col0: int
    row0: int
    col1: int
    row1: int

    @property
    def width_px(self) -> int:
        return self.col1 - self.col0

    @property
    def height_px(self) -> int:
        return self.row1 - self.row0

    @property
    def view_matrix(self) -> tuple[float, ...]:
        return self.camera.view_matrix

    @cached_property
    def projection_matrix(self) -> tuple[float, ...]:
        width, height = self.camera.width_px, self.camera.height_px
        # NDC of the rectangle's centre and its share of the full image; row 0 is the top (ndc y = 1)
        cx = (self.col0 + self.col1) / width - 1.0
        cy = 1.0 - (self.row0 + self.row1) / height
        sx, sy = self.width_px / width, self.height_px / height
        crop = np.array([[1.0 / sx, 0.0, 0.0, -cx / sx],
                         [0.0, 1.0 / sy, 0.0, -cy / sy],
                         [0.0, 0.0, 1.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0]])
        full = np.asarray(self.camera.projection_matrix).reshape(4, 4).T
        return tuple((crop @ full).T.ravel().tolist())


class FollowSmoother:
    """First-order low-pass of the follow target: ẋ = (p − x) / τ, τ = ``time_constant_s``.

    Integrated exactly for a target that moves linearly between frames, so, whatever the frame
    rate, the smoothed point converges to a stationary target as exp(−t/τ) and trails a target
    moving at constant velocity by exactly τ seconds (x(t) = p(t − τ)) once the start-up
    transient has decayed. τ = 0 passes the target through. The first point is taken as is.
    """

    def __init__(self, time_constant_s: float):
        if time_constant_s < 0.0:
            raise ValueError(f"time_constant_s must be >= 0, got {time_constant_s!r}")
        self.time_constant_s = float(time_constant_s)
        self._value: np.ndarray | None = None
        self._last_target: np.ndarray | None = None

    @property
    def value(self) -> np.ndarray | None:
        return None if self._value is None else self._value.copy()

    def reset(self) -> None:
        self._value = None
        self._last_target = None

    def update(self, target, dt_s: float) -> np.ndarray:
        """Feed this frame's target, ``dt_s`` after the previous one; return the smoothed point."""
        target = np.asarray(target, dtype=float)
        if self._value is None or self.time_constant_s == 0.0:
            self._value = target.copy()
        elif dt_s > 0.0:
            decay = math.exp(-dt_s / self.time_constant_s)
            slope = (target - self._last_target) / dt_s
            self._value = (target + decay * (self._value - self._last_target)
                           - self.time_constant_s * (1.0 - decay) * slope)
        elif dt_s < 0.0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s!r}")
        self._last_target = target.copy()
        return self._value.copy()


def egl_plugin_path() -> str | None:
    """File of the EGL renderer plugin shipped with the pybullet wheel, or None."""
    spec = importlib.util.find_spec("eglRenderer")
    return None if spec is None else spec.origin


@dataclass
class Renderer:
    """Renders ``Camera`` images from one BulletClient with the chosen renderer.

    Create it right after connecting, before any body: loading the EGL plugin later would leave
    existing bodies out of its images, so ``egl`` refuses and ``auto`` falls back to tiny.
    ``kind`` says which renderer is in use ("egl" or "tiny"); ``note`` says why a fallback
    happened or which OpenGL device EGL got, for the run's report.
    """

    client: object
    choice: str = "auto"
    shadows: bool = False
    kind: str = field(init=False)
    note: str = field(init=False, default="")
    _plugin_id: int = field(init=False, default=-1, repr=False)

    def __post_init__(self):
        if self.choice not in RENDERERS:
            raise ValueError(f"renderer must be one of {', '.join(RENDERERS)}, got {self.choice!r}")
        self.kind = "tiny"
        if self.choice == "tiny":
            return
        failure = self._load_egl()
        if failure is None:
            self.kind = "egl"
        elif self.choice == "egl":
            raise RuntimeError(f"EGL renderer unavailable: {failure}")
        else:
            self.note = f"EGL unavailable, using tiny: {failure}"

    def _load_egl(self) -> str | None:
        """Load the plugin into the client; the reason it cannot be used, or None."""
        if self.client.getNumBodies() > 0:
            return (f"the client already has {self.client.getNumBodies()} bodies, which the EGL "
                    "plugin would not draw; create the Renderer before loading bodies")
        path = egl_plugin_path()
        if path is None:
            return "pybullet ships no eglRenderer module"
        printed: list[str] = []
        with native_output(printed):
            self._plugin_id = self.client.loadPlugin(path, "_eglRendererPlugin")
        banner = printed[0] if printed else ""
        if self._plugin_id < 0:
            return f"loadPlugin({path!r}) failed: {banner.strip()[-300:]}"
        gl_renderer = [line for line in banner.splitlines() if line.startswith("GL_RENDERER=")]
        self.note = gl_renderer[0].partition("=")[2] if gl_renderer else ""
        return None

    def render(self, camera: Camera) -> np.ndarray:
        """The camera's image as BGR uint8, shape (height_px, width_px, 3), ready for OpenCV."""
        return self._render(camera, segmentation=False)[0]

    def render_layers(self, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """The BGR image and the segmentation mask: (height_px, width_px) int32, each pixel the
        unique id of the body drawn there, −1 where no body is (PyBullet's object ids)."""
        return self._render(camera, segmentation=True)

    def _render(self, camera: Camera, *, segmentation: bool):
        flag = (pybullet.ER_BULLET_HARDWARE_OPENGL if self.kind == "egl"
                else pybullet.ER_TINY_RENDERER)
        quiet = native_output(None, fds=(1,)) if self.kind == "egl" else contextlib.nullcontext()
        with quiet:  # the plugin prints its GL vendor on the first frames
            _, _, rgba, _, seg = self.client.getCameraImage(
                camera.width_px, camera.height_px, camera.view_matrix, camera.projection_matrix,
                renderer=flag, shadow=int(self.shadows),
                flags=0 if segmentation else pybullet.ER_NO_SEGMENTATION_MASK)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(camera.height_px, camera.width_px, 4)
        image = cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR)
        if not segmentation:
            return image, None
        return image, np.asarray(seg, dtype=np.int32).reshape(camera.height_px, camera.width_px)

    def close(self) -> None:
        """Unload the EGL plugin (if loaded); the client stays connected. Idempotent."""
        if self._plugin_id >= 0:
            with native_output(None):
                self.client.unloadPlugin(self._plugin_id)
            self._plugin_id = -1
