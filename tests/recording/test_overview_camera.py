"""The ``overview`` camera: the whole path, the obstacles and the goal in one still, oblique frame."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.recording.camera import Camera
from testbed.recording.frames import RenderScene
from testbed.recording.rig import CameraRig
from testbed.scenario import load_scenario


def _scene(name):
    scenario = load_scenario(name, {"recorder.camera": "overview"})
    return scenario, RenderScene.from_setup(build.prepare(scenario))


@pytest.mark.parametrize("name", ["carry_triangle", "swap", "carry_doorway", "carry_square_obstacles"])
def test_the_overview_holds_the_path_obstacles_walls_and_goal_in_the_frame(name):
    """Every path point, obstacle, wall corner and the goal region project inside the image
    (below the status line's room at the top), and the frame is tight: the same view from 15 %
    closer cuts something off."""
    scenario, scene = _scene(name)
    rig = CameraRig(scene, scenario.recorder)
    camera = rig.camera()
    points = [np.c_[scene.path_xy, np.zeros(len(scene.path_xy))]]
    if len(scene.obstacles):
        points.append(np.c_[scene.obstacles[:, :2], np.zeros(len(scene.obstacles))])
    if scene.goal_xy is not None:
        points.append(np.r_[scene.goal_xy, 0.0][None])
    if len(scene.boxes):
        from controllers.geometry import box_corners
        corners = box_corners(scene.boxes).reshape(-1, 2)
        points.append(np.c_[corners, np.zeros(len(corners))])
    points = np.vstack(points)
    pixels, ok = camera.project(points)
    assert ok.all()
    assert (pixels[:, 0] >= 0).all() and (pixels[:, 0] <= camera.width_px - 1).all()
    assert (pixels[:, 1] >= 40).all() and (pixels[:, 1] <= camera.height_px - 1).all()
    closer = Camera.follow(camera.target, distance_m=0.85 * np.linalg.norm(np.subtract(camera.eye, camera.target)),
                           azimuth_deg=-90.0, elevation_deg=50.0)
    pixels, ok = closer.project(scene.extent_points())
    inside = ok & (pixels[:, 0] >= 0) & (pixels[:, 0] < 640) & (pixels[:, 1] >= 0) & (pixels[:, 1] < 480)
    assert not inside.all()


def test_the_overview_stays_still_while_the_formation_moves():
    scenario, scene = _scene("carry_triangle")
    rig = CameraRig(scene, scenario.recorder)
    first = rig.camera()
    rig.advance(0.0, scene.start_pose[:, :2].mean(axis=0))
    rig.advance(5.0, scene.start_pose[:, :2].mean(axis=0) + [3.0, 1.0])
    assert rig.camera() == first


def test_overview_refuses_points_it_cannot_frame():
    with pytest.raises(ValueError, match="finite points"):
        Camera.overview(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="no room"):
        Camera.overview(np.zeros((2, 3)), margin_px=(400, 400, 0, 0))
