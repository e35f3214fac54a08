"""How the video marks the robots: a colour each that stays distinct beyond 8 robots, a legible
index label beside (not on) each robot, its heading, and a legend that stays in one corner."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from testbed import build
from testbed.recording.camera import Camera
from testbed.recording.frames import (
    OBSTACLE_RGBA,
    FrameRenderer,
    RenderScene,
    Sample,
    legend_items,
    robot_bgr,
    text_scale,
)
from testbed.recording.ground import GROUND_BGR, MAJOR_BGR, MINOR_BGR, SKY_BGR
from testbed.recording.overlay import (
    PAYLOAD_BGR,
    ROBOT_BGR,
    OverlayStyle,
    contrast_ratio,
    draw_headings,
    label_text_bgr,
    legend_box,
    robot_label_boxes,
)
from testbed.recording.recorder import StillsRecorder
from testbed.recording.rig import CameraRig
from testbed.scenario import load_scenario


def _lab(bgr) -> np.ndarray:
    pixels = np.asarray(bgr, np.float32).reshape(-1, 1, 3) / 255.0
    return cv2.cvtColor(pixels, cv2.COLOR_BGR2Lab).reshape(-1, 3)


def test_sixteen_robots_get_sixteen_colours_far_apart_and_far_from_the_scene():
    """CIELAB distance ≥ 30 between any two of the first 16 robots' colours (robot 0 and robot 8,
    once both blue, included), ≥ 15 from the ground, grid, sky, plate and obstacles."""
    colours = [robot_bgr(i) for i in range(16)]
    assert len(set(colours)) == 16 == len(ROBOT_BGR)
    lab = _lab(colours)
    closest = min(np.linalg.norm(a - b) for a, b in itertools.combinations(lab, 2))
    assert closest >= 30.0
    scene = [GROUND_BGR, MINOR_BGR, MAJOR_BGR, SKY_BGR, PAYLOAD_BGR, np.array(OBSTACLE_RGBA[2::-1]) * 255]
    assert np.linalg.norm(lab[:, None] - _lab(scene)[None], axis=2).min() >= 15.0


@pytest.mark.parametrize("colour", ROBOT_BGR)
def test_every_label_reads_on_its_robot_colour(colour):
    """The index is drawn in black or white on a box of the robot's colour, at a WCAG contrast of
    at least 4.5 (body text)."""
    assert contrast_ratio(label_text_bgr(colour), colour) >= 4.5


def _first_frame(name):
    scenario = load_scenario(name)
    scene = RenderScene.from_setup(build.prepare(scenario))
    camera = CameraRig(scene, scenario.recorder).camera()
    return scene, camera


@pytest.mark.parametrize("turn", [0.0, 1.6, 3.1])
@pytest.mark.parametrize("name", ["swap", "carry_doorway", "carry_triangle"])
def test_labels_sit_beside_the_robots_not_on_them(name, turn):
    """At the start of the run (the robots' headings turned by ``turn``), seen through its
    default camera: no label box covers a pixel of any robot (the segmentation mask says where
    robots are) or of any heading mark (drawn alone on a blank frame), and no two labels
    overlap."""
    scene, camera = _first_frame(name)
    pose = scene.start_pose.copy()
    pose[:, 2] += turn
    renderer = FrameRenderer(scene, "tiny", overlays=False)
    try:
        renderer.place(pose)
        _, seg = renderer.world.renderer.render_layers(camera)
        robots = np.isin(seg, renderer.world.robot_ids)
    finally:
        renderer.close()
    blank = np.zeros((*robots.shape, 3), np.uint8)
    marks = draw_headings(blank, camera, pose, scene.robot_radius_m, scene.deck_height_m).any(axis=2)
    scale = text_scale(robots)
    labels = robot_label_boxes(camera, pose[:, :2], scene.robot_radius_m, scale, scene.deck_height_m,
                               robots.shape, pose[:, 2])
    assert all(label is not None for label in labels)
    boxes = [label[2] for label in labels]
    for x0, y0, x1, y1 in boxes:
        assert robots[max(y0, 0):max(y1, 0), max(x0, 0):max(x1, 0)].sum() == 0
        assert marks[max(y0, 0):max(y1, 0), max(x0, 0):max(x1, 0)].sum() == 0
    for a, b in itertools.combinations(boxes, 2):
        assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


@pytest.mark.parametrize("heading", [0.0, 0.7, 2.5, -1.9])
def test_the_heading_mark_points_where_the_robot_faces(heading):
    """Seen from straight above (+x right, +y up in the image), the pixels the heading mark
    draws lie ahead of the robot's centre along its heading."""
    camera = Camera.top((-1.0, -1.0, 1.0, 1.0))
    blank = np.zeros((camera.height_px, camera.width_px, 3), np.uint8)
    drawn = draw_headings(blank.copy(), camera, np.array([[0.0, 0.0, heading]]), 0.2)
    rows, cols = np.nonzero(drawn.any(axis=2))
    centre, _ = camera.project(np.zeros((1, 3)))
    offset = np.array([cols.mean() - centre[0, 0], centre[0, 1] - rows.mean()])   # image y points down
    direction = offset / np.linalg.norm(offset)
    assert direction @ [np.cos(heading), np.sin(heading)] > 0.98


def test_the_legend_keeps_its_corner_when_robots_come_under_it():
    """A renderer keeps the corner of its first frame: a later frame with a robot where the
    legend is still draws the legend there (the box is darkened) instead of moving it."""
    scene, camera = _first_frame("swap")
    drawn = FrameRenderer(scene, "tiny", overlays=True)
    plain = FrameRenderer(scene, "tiny", overlays=False)
    try:
        pose = scene.start_pose.copy()
        sample = Sample(0.0, pose, None, pose[:, :2], scene.path_xy[0], 0.0, 0.0)
        drawn.render(sample, camera)
        corner = drawn._corner
        x0, y0, w, h = legend_box((camera.height_px, camera.width_px), legend_items(scene, OverlayStyle()),
                                  0.8 * text_scale(np.zeros((camera.height_px, 1))), corner)
        # robot 0 moved to the world point under the legend box's centre
        ray = np.array([x0 + w / 2, y0 + h / 2])
        lo, hi = np.array(scene.bbox_xy()[:2]), np.array(scene.bbox_xy()[2:])
        grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 200), np.linspace(lo[1], hi[1], 200)), -1).reshape(-1, 2)
        pixels, _ = camera.project(np.c_[grid, np.zeros(len(grid))])
        pose[0, :2] = grid[np.argmin(np.linalg.norm(pixels - ray, axis=1))]
        later = Sample(1.0, pose, None, pose[:, :2], scene.path_xy[0], 0.0, 0.0)
        with_legend = drawn.render(later, camera).astype(float)
        without = plain.render(later, camera).astype(float)
    finally:
        drawn.close()
        plain.close()
    assert drawn._corner == corner
    box = (slice(y0, y0 + h), slice(x0, x0 + w))
    assert with_legend[box].mean() < 0.6 * without[box].mean()


@pytest.mark.parametrize("name", ["swap", "carry_doorway", "carry_triangle", "push_turn"])
def test_every_render_process_draws_the_legend_in_the_same_corner_and_it_covers_no_robot_at_the_start(name):
    """The corner is chosen once, from the scene and the run's first camera, before any frame
    (so two render workers cannot disagree); the legend box there holds no robot's start."""
    scenario = load_scenario(name)
    setup = build.prepare(scenario)
    stills = StillsRecorder(setup, ".", scenario.recorder)
    corner = stills.scene.legend_corner
    assert corner is not None and corner == StillsRecorder(setup, ".", scenario.recorder).scene.legend_corner
    camera = stills.rig.camera()
    x0, y0, w, h = legend_box((camera.height_px, camera.width_px), legend_items(stills.scene, OverlayStyle()),
                              0.8 * text_scale(np.zeros((camera.height_px, 1))), corner, 64)
    pixels, _ = camera.project(np.c_[stills.scene.start_pose[:, :2], np.zeros(len(stills.scene.start_pose))])
    inside = (pixels[:, 0] > x0) & (pixels[:, 0] < x0 + w) & (pixels[:, 1] > y0) & (pixels[:, 1] < y0 + h)
    assert not inside.any()


@pytest.mark.parametrize("name", ["carry_triangle", "carry_doorway", "push_turn", "carry_square_obstacles"])
def test_a_following_camera_keeps_the_legend_off_the_path_ahead(name):
    """Through the follow camera carried along the path with the leader (it translates, never
    turns), the legend's corner holds none of the path within 2 m of the leader at any moment
    (at carry_doorway's start the top-right corner, chosen from the start alone, held it in 38 %
    of the moments: the robots drove under the legend)."""
    scenario = load_scenario(name, {"recorder.camera": "follow"})
    stills = StillsRecorder(build.prepare(scenario), ".", scenario.recorder)
    scene, first = stills.scene, stills.rig.camera()
    x0, y0, w, h = legend_box((first.height_px, first.width_px), legend_items(scene, OverlayStyle()),
                              0.8 * text_scale(np.zeros((first.height_px, 1))), scene.legend_corner, 64)
    start = scene.start_pose[:, :2].mean(axis=0)
    for leader in scene.path_xy[::5]:
        camera = first.moved_to((*(start + leader - scene.path_xy[0]), first.target[2]))
        near = scene.path_xy[np.hypot(*(scene.path_xy - leader).T) < 2.0]
        pixels, ok = camera.project(np.c_[near, np.zeros(len(near))])
        pixels = pixels[ok]
        inside = (pixels[:, 0] > x0) & (pixels[:, 0] < x0 + w) & (pixels[:, 1] > y0) & (pixels[:, 1] < y0 + h)
        assert not inside.any(), leader
