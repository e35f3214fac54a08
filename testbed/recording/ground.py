"""The ground the recorder paints under the rendered bodies: the plane z = 0 with a grid.

The render world draws the bodies only (its ground body is moved out of view); every pixel
where the segmentation mask shows no body gets this ground, computed per pixel by casting the
pixel's ray onto z = 0 through the same camera matrices the render used. Why not a textured
ground body: TinyRenderer spent ~70 of its ~80 ms a 640×480 frame rasterizing the 100 m ground
box (two huge triangles per face), and a texture would add a lookup per pixel on top; a painted
plane costs a few milliseconds of numpy and is the same for both renderers.

The grid (``GRID_M`` minor, every ``MAJOR_EVERY``-th line major) gives a moving camera a sense
of motion and the frame a scale. Lines are anti-aliased by their distance to the pixel centre in
units of the pixel's ground footprint, and fade out where they would be closer than a few pixels
(far away, towards the horizon), so they never alias into moiré; the ground fades to the sky
colour with distance, and rays that miss the plane (above the horizon) are sky.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

GRID_M = 0.5
MAJOR_EVERY = 2
GROUND_BGR = np.array([178, 186, 190], np.float32)
MINOR_BGR = np.array([140, 147, 150], np.float32)
MAJOR_BGR = np.array([105, 112, 115], np.float32)
SKY_BGR = np.array([232, 222, 210], np.float32)
FOG_START_M, FOG_END_M = 20.0, 60.0


def _faded(fade: np.ndarray):
    """(the rectangle holding every pixel where ``fade`` is below 1, ``fade`` in it), or None
    where it is 1 everywhere: multiplying by 1 changes nothing, so only that part is multiplied."""
    rows, cols = np.flatnonzero((fade < 1.0).any(axis=1)), np.flatnonzero((fade < 1.0).any(axis=0))
    if not len(rows):
        return None
    box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    return box, np.ascontiguousarray(fade[box])


class GroundPainter:
    """``paint(camera)`` → (H, W, 3) uint8 BGR ground and sky for that camera.

    What depends on the camera's orientation, lens and height only (the rays' ground offsets and
    footprints) is cached, so a follow camera, which only translates, pays for the grid alone
    and a fixed camera reuses its last image.
    """

    def __init__(self, grid_m: float = GRID_M, major_every: int = MAJOR_EVERY):
        self.grid_m = float(grid_m)
        self.major_every = int(major_every)
        self._key = None
        self._rays = None
        self._last = None

    def _prepare(self, camera):
        key = (camera.width_px, camera.height_px, camera.fov_deg, camera.eye[2],
               tuple(np.subtract(camera.target, camera.eye).round(12)), camera.up)
        if key == self._key:
            return
        # computed at half resolution and scaled up: a quarter of the work, the grid lines a
        # little softer (they are the background)
        width, height = (camera.width_px + 1) // 2, (camera.height_px + 1) // 2
        self._size = (camera.width_px, camera.height_px)
        eye = np.asarray(camera.eye, dtype=float)
        forward = np.asarray(camera.target, dtype=float) - eye
        forward /= np.linalg.norm(forward)
        side = np.cross(forward, camera.up)
        side /= np.linalg.norm(side)
        up = np.cross(side, forward)
        tan_half = math.tan(math.radians(camera.fov_deg) / 2.0)
        # pixel centres in normalized device coordinates (column, row) as Camera.project uses
        ndc_x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
        ndc_y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
        dx = ndc_x[None, :, None] * tan_half * (camera.width_px / camera.height_px) * side
        dy = ndc_y[:, None, None] * tan_half * up
        rays = forward + dx + dy                                   # (H, W, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(rays[..., 2] < -1e-9, -eye[2] / rays[..., 2], np.nan)
        offset = t[..., None] * rays[..., :2]                      # ground point − eye (x, y)
        distance = t * np.linalg.norm(rays, axis=2)
        # ground footprint of a pixel along x and y: the change of the ground point to its neighbours
        fx = np.hypot(*np.gradient(offset[..., 0]))
        fy = np.hypot(*np.gradient(offset[..., 1]))
        hit = np.isfinite(t)
        fog = np.clip((np.nan_to_num(distance, nan=FOG_END_M) - FOG_START_M) / (FOG_END_M - FOG_START_M), 0, 1)
        fog[~hit] = 1.0
        f32 = np.float32
        self._offset = (np.nan_to_num(offset[..., 0]).astype(f32), np.nan_to_num(offset[..., 1]).astype(f32))
        footprint = (np.nan_to_num(fx, nan=1e3).astype(f32) + f32(1e-6),
                     np.nan_to_num(fy, nan=1e3).astype(f32) + f32(1e-6))
        # per pixel and per line family (minor, major) × axis (x, y): the line's spacing, the
        # factor turning |phase − round(phase)| into distance / (footprint · width), and the fade
        major_m = self.grid_m * self.major_every
        self._families = []
        for spacing, width_px in ((self.grid_m, 0.5), (major_m, 0.8)):
            self._families.append([(axis, f32(spacing), (spacing / (fp * width_px)).astype(f32),
                                    _faded(np.clip(spacing / fp / 4.0 - 1.0, 0.0, 1.0).astype(f32)))
                                   for axis, fp in enumerate(footprint)])
        self._fog = fog.astype(f32)
        # the rectangle where the fog is not zero (none at all for the follow camera, which sees
        # no farther than FOG_START_M): outside it the fog's blend adds exactly 0
        rows, cols = np.flatnonzero(self._fog.any(axis=1)), np.flatnonzero(self._fog.any(axis=0))
        self._fogged = ((slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)) if len(rows) else None)
        # the frame's work buffers, reused: no full-size temporary is allocated per frame
        self._coordinate = [np.empty((height, width), f32) for _ in range(2)]
        self._work = [np.empty((height, width), f32) for _ in range(4)]
        self._channel = np.empty((height, width), f32)
        self._channel_work = np.empty((height, width), f32)
        self._planes = [np.empty((height, width), np.uint8) for _ in range(3)]
        self._key = key
        self._last = None

    def _coverage(self, family, out):
        """Coverage in [0, 1] of one family of lines (every ``spacing`` m, ``width_px`` wide,
        faded where closer than 4 px apart) along x or y, the larger of the two, into ``out``."""
        phase, nearest, other = out, self._work[2], self._work[3]
        for k, (axis, spacing, to_width, fade) in enumerate(family):
            target = phase if k == 0 else other
            np.divide(self._coordinate[axis], spacing, out=target)
            np.round(target, out=nearest)
            np.subtract(target, nearest, out=target)
            np.abs(target, out=target)
            np.multiply(target, to_width, out=target)
            np.subtract(1.0, target, out=target)
            np.maximum(target, 0.0, out=target)   # 1 − a non-negative number: never above 1
            if fade is not None:   # elsewhere the fade is 1
                box, factor = fade
                target[box] *= factor
        np.maximum(phase, other, out=phase)
        return phase

    def paint(self, camera) -> np.ndarray:
        """The ground and sky under ``camera`` (a new array each call)."""
        self._prepare(camera)
        eye_xy = (float(camera.eye[0]), float(camera.eye[1]))
        if self._last is not None and self._last[0] == eye_xy:
            return self._last[1].copy()
        for axis in (0, 1):
            np.add(self._offset[axis], np.float32(eye_xy[axis]), out=self._coordinate[axis])
        minor = self._coverage(self._families[0], self._work[0])
        major = self._coverage(self._families[1], self._work[1])
        # channel by channel: numpy broadcasting an (H, W, 1) array against 3 colours is ~50×
        # slower than three plane operations
        colour, work = self._channel, self._channel_work
        for plane, ground, minor_c, major_c, sky in zip(self._planes, GROUND_BGR, MINOR_BGR, MAJOR_BGR, SKY_BGR):
            np.multiply(minor, minor_c - ground, out=colour)
            colour += ground
            np.subtract(major_c, colour, out=work)   # colour += w (towards − colour)
            work *= major
            colour += work
            if self._fogged is not None:
                box = self._fogged
                np.subtract(sky, colour[box], out=work[box])
                work[box] *= self._fog[box]
                colour[box] += work[box]
            np.copyto(plane, colour, casting="unsafe")
        self._pixels = cv2.merge(self._planes)
        image = cv2.resize(self._pixels, self._size, interpolation=cv2.INTER_LINEAR)
        self._last = (eye_xy, image)
        return image.copy()
