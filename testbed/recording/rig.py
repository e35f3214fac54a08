"""The camera rig: the camera at each sampled time, for the five camera modes.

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
the obstacles; ``overview`` frames the same ground (and the goal region) obliquely, from behind
and above as ``follow`` does, still for the whole run (``Camera.overview``); ``fixed`` uses the
scenario's eye and target.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from testbed.recording.camera import Camera, FollowSmoother

if TYPE_CHECKING:
    from testbed.recording.frames import RenderScene

FOLLOW_TIME_CONSTANT_S = 0.5      # video seconds: the follow camera's lag behind the centroid
FOLLOW_ELEVATION_DEG = 40.0
FOLLOW_REACH = 1.5                # the follow camera's half-height of view, in formation radii
FOLLOW_AZIMUTH_DEG = -90.0        # seen from −y, so a path along +x runs left to right
OVERHEAD_REACH = 1.1              # the overhead camera's half-height of view, in formation radii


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
        elif self.mode == "overview":
            self._camera = Camera.overview(scene.extent_points(), **size)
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
            raise ValueError(f"camera must be follow, overhead, top, overview or fixed, got {self.mode!r}")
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
