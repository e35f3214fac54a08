"""What the default videos show: every robot in every frame (segmentation mask), an H.264 file
with the frames metrics.json counts, the legend and the goal region drawn."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.recording.camera import Camera
from testbed.recording.frames import FrameRenderer, RenderScene, Sample
from testbed.recording.overlay import OverlayStyle, legend_box
from testbed.recording.video import probe_video
from testbed.runner import run
from testbed.scenario import load_scenario, scenario_library


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(scenario_library()))
def test_every_robot_is_visible_in_every_frame_of_the_default_camera(tmp_path, name):
    """A short run at the default camera and size: every frame's segmentation mask holds at
    least VISIBLE_PIXELS pixels of each robot (video.robots_visible is the smallest fraction)."""
    scenario = load_scenario(name, {"duration": 2.0, "recorder.fps": 5, "recorder.workers": 0})
    result = run(scenario=scenario, out=tmp_path / "run", plots=False)
    video = result.metrics["video"]
    assert video["frames"] >= 10 and video["error"] is None
    assert video["robots_visible"] == 1.0


@pytest.mark.slow
def test_the_default_mp4_is_h264_with_the_frames_metrics_json_counts(tmp_path):
    scenario = load_scenario(None, {"duration": 2.0, "recorder.workers": 0})
    result = run(scenario=scenario, out=tmp_path / "run", plots=False)
    info = probe_video(tmp_path / "run" / "video.mp4")
    assert info.codec == "h264" and (info.width_px, info.height_px) == (640, 480)
    assert info.frame_count == result.metrics["video"]["frames"] == 60   # 2 s at 30 frames/s


def test_the_legend_and_the_goal_region_are_drawn(tmp_path):
    """The same frame with and without overlays: the legend's corner and the goal disc differ,
    a patch of ground away from every overlay does not."""
    scenario = load_scenario("push_line")
    setup = build.prepare(scenario)
    scene = RenderScene.from_setup(setup)
    goal = scene.goal_xy
    camera = Camera.top((goal[0] - 1.5, goal[1] - 1.0, goal[0] + 1.5, goal[1] + 1.0))
    sample = Sample(0.0, scene.start_pose, None, scene.start_pose[:, :2], scene.path_xy[0], 0.0, 0.0)
    plain = FrameRenderer(scene, "tiny", overlays=False)
    drawn = FrameRenderer(scene, "tiny", overlays=True)
    try:
        a = plain.render(sample, camera).astype(int)
        b = drawn.render(sample, camera).astype(int)
        items = drawn.legend_items(OverlayStyle())
    finally:
        plain.close()
        drawn.close()
    changed = np.abs(a - b).max(axis=2) > 30
    x0, y0, w, h = legend_box(a.shape, items, 0.8 * 0.5, "bottom-left")
    assert changed[y0:y0 + h, x0:x0 + w].mean() > 0.3            # the legend's box and symbols
    pixels, _ = camera.project(np.array([[*goal, 0.0]]))
    g = np.round(pixels[0]).astype(int)
    radius_px = int(0.5 * scene.goal_radius_m / (3.0 / 640))       # half the goal radius, in pixels
    disc = changed[g[1] - radius_px:g[1] + radius_px, g[0] - radius_px:g[0] + radius_px]
    assert disc.mean() > 0.5                                       # the goal region is filled
    green = (b[..., 1] - b[..., 2])[g[1] - radius_px:g[1] + radius_px, g[0] - radius_px:g[0] + radius_px]
    assert green.mean() > 20                                       # in its green
    assert not changed[5:60, 560:635].any()                        # bare ground stays as rendered


@pytest.mark.parametrize("corner", ["bottom-left", "bottom-right", "top-left", "top-right"])
def test_the_legend_is_drawn_inside_the_box_it_reserves_and_inside_the_frame(corner):
    """legend_box is where the recorder reserves the legend (it picks the corner by it): every pixel
    draw_legend changes lies inside that box, a scale bar wider than the labels included, and the
    box lies inside the frame."""
    from testbed.recording.overlay import draw_legend

    items = [("dot", "robot", (255, 255, 255)), ("bar", "1 m", (255, 255, 255), 150)]
    blank = np.full((240, 320, 3), 200, dtype=np.uint8)
    drawn = draw_legend(blank.copy(), items, 0.4, corner)
    x0, y0, w, h = legend_box(blank.shape, items, 0.4, corner)
    assert 0 <= x0 and x0 + w <= 320 and 0 <= y0 and y0 + h <= 240
    rows, cols = np.nonzero(np.abs(drawn.astype(int) - blank).max(axis=2) > 0)
    assert cols.min() >= x0 and cols.max() < x0 + w and rows.min() >= y0 and rows.max() < y0 + h
