"""PyBullet renders only the window where a body can be: the frames are the full render's."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.recording.frames import FrameRenderer, RenderScene, Sample
from testbed.recording.rig import CameraRig
from testbed.scenario import load_scenario


@pytest.mark.parametrize("name, camera", [("carry_triangle", "follow"), ("swap", "overview"),
                                          ("carry_doorway", "top"), ("push_turn", "overhead")])
def test_a_frame_rendered_in_the_bodies_window_is_the_full_render(name, camera):
    """Robots lifted 0.3 m (so their boxes reach up in the image) and the plate or pushed box
    at its start: windowed and full renders agree on all but a handful of pixels (PyBullet's
    rasterizer rounds an edge pixel differently in a smaller viewport), and the window is
    smaller than the frame for these scenes."""
    scenario = load_scenario(name, {"recorder.camera": camera})
    scene = RenderScene.from_setup(build.prepare(scenario))
    renderer = FrameRenderer(scene, "tiny")
    try:
        view = CameraRig(scene, scenario.recorder).camera()
        p = scene.payload
        payload = None if p is None else np.array([p.x_m, p.y_m, scene.deck_height_m + 0.5 * p.size_m[2], 0, 0, 0, 1.0])
        pose = scene.start_pose.copy()
        pose[:, 2] += 0.3
        sample = Sample(0.0, pose, payload, scene.start_pose[:, :2], scene.path_xy[0], 0.0, 0.0, 0.01, 0.02)
        renderer.windowed = False
        full = renderer.render(sample, view).astype(int)
        renderer.windowed = True
        windowed = renderer.render(sample, view).astype(int)
        window = renderer.body_window(view)
    finally:
        renderer.close()
    differ = (np.abs(full - windowed).max(axis=2) > 0).sum()
    assert differ <= 1e-4 * full.shape[0] * full.shape[1]
    assert window is not None and window.width_px * window.height_px < view.width_px * view.height_px
