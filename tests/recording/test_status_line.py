"""The video's status line: never cut at the frame's edge, whatever it holds, and its terms say
what they measure."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.realism.faults import fault_label
from testbed.recording.frames import FrameRenderer, RenderScene, Sample, step_event, text_scale
from testbed.recording.overlay import STATUS_SEPARATOR, draw_status, draw_text, status_layout
from testbed.scenario import FAULT_TYPES, Fault, load_scenario


class _Safety:
    active, infeasible, correction = True, False, 0.64


class _Step:
    """What step_event reads: every fault type active on the highest robot index, the safety
    filter correcting."""

    faults = tuple(fault_label(Fault(type=t, robot=None if t == "push" else 11)) for t in FAULT_TYPES)
    safety = _Safety()


def _longest_sample(scene) -> Sample:
    pose = scene.start_pose
    payload = np.array([-123.456, -987.654, 0.3, 0.0, 0.0, 0.0, 1.0])   # far from the goal: the widest distance
    return Sample(1234.5, pose, payload, pose[:, :2] + 1.2345, pose[:, :2].mean(axis=0), 0.5 * scene.path_length_m,
                  0.0, shape_error_m=12.345, rho_max_m=98.765, event=step_event(_Step()))


@pytest.fixture(scope="module")
def renderer():
    setup = build.prepare(load_scenario("carry_triangle", {"recorder.speed": 4}))
    scene = RenderScene.from_setup(setup)
    frame = FrameRenderer(scene, "tiny", overlays=True, speed=4)
    yield frame
    frame.close()


@pytest.mark.parametrize("size", [(320, 240), (640, 480), (1280, 720)])
def test_the_longest_status_line_is_wrapped_inside_the_frame_and_loses_nothing(renderer, size):
    """Every fault type active, the safety filter on, speed 4, a big time and distance: drawn
    for a frame ``width`` wide into a canvas twice as wide, no pixel right of the frame's edge
    changes (drawn as one line, as before, it would: the test's line is longer than the frame),
    and every word is drawn, in order (a part is split only where it is wider than the frame on
    its own)."""
    width, height = size
    parts = renderer.status_parts(_longest_sample(renderer.scene))
    texts = [p if isinstance(p, str) else p[0] for p in parts]
    assert any("FAULT" in t and "stall r11" in t for t in texts) and "x4" in texts
    assert any("commands changed by 0.64 m/s" in t for t in texts)
    scale = text_scale(np.zeros((height, width)))
    origin = (int(8 * scale / 0.5), int(20 * scale / 0.5))

    blank = np.full((height, 2 * width, 3), 200, np.uint8)
    one_line = draw_text(blank.copy(), STATUS_SEPARATOR.join(texts), origin, scale=scale)
    assert (one_line[:, width:] != blank[:, width:]).any()      # the old single line runs off the frame

    wrapped = blank.copy()
    bottom = draw_status(wrapped, parts, scale, origin, width_px=width)
    assert (wrapped[:, width:] == blank[:, width:]).all()      # nothing drawn past the frame's edge
    assert bottom < height / 2                                 # a few lines, not the whole frame
    runs = status_layout(parts, width, scale, origin)
    assert " ".join(texts).split() == " ".join(r[0] for r in runs).split()   # nothing lost, in order
    assert len({r[1][1] for r in runs}) >= 2                   # wrapped


def test_status_terms_say_what_they_measure(renderer):
    """The shape error is named the robots' (their pairwise distances), the largest ρ_i the
    robot-to-reference distance, the safety correction carries its unit; a formation without
    edges (swap) shows no shape error, which would always read 0."""
    text = renderer.status(_longest_sample(renderer.scene))
    assert "robots' shape err 1234.5 cm" in text and "robot-to-ref max 9876.5 cm" in text
    swap = RenderScene.from_setup(build.prepare(load_scenario("swap")))
    frame = FrameRenderer(swap, "tiny", overlays=True)
    try:
        text = frame.status(_longest_sample(swap))
    finally:
        frame.close()
    assert "shape err" not in text and "robot-to-ref max" in text


@pytest.mark.parametrize("size", [(320, 240), (640, 480)])
def test_a_rendered_frame_with_the_longest_status_line_has_no_text_clipped(size):
    """A whole frame (bodies, overlays, legend, labels) rendered with the longest status line:
    every status run, the legend and every robot label lie inside the frame, the legend clear of
    the status lines, and each run's last glyph is drawn (bright text pixels at its right end)."""
    from testbed.recording.frames import legend_items
    from testbed.recording.overlay import OverlayStyle, legend_box, robot_label_boxes, text_box
    from testbed.recording.rig import CameraRig

    width, height = size
    scenario = load_scenario("carry_triangle", {"recorder.speed": 4, "recorder.width": width,
                                                "recorder.height": height})
    scene = RenderScene.from_setup(build.prepare(scenario))
    frame = FrameRenderer(scene, "tiny", overlays=True, speed=4)
    try:
        camera = CameraRig(scene, scenario.recorder).camera()
        sample = _longest_sample(scene)
        image = frame.render(sample, camera)
        parts = frame.status_parts(sample)
        corner = frame._corner
    finally:
        frame.close()
    assert image.shape == (height, width, 3)
    scale = text_scale(image)
    runs = status_layout(parts, width, scale, (int(8 * scale / 0.5), int(20 * scale / 0.5)))
    status_bottom = 0
    for text, origin, run_scale, _ in runs:
        x0, y0, x1, y1 = text_box(text, origin, run_scale)
        assert 0 <= x0 and x1 <= width and 0 <= y0 and y1 <= height, text
        status_bottom = max(status_bottom, y1)
        last = image[origin[1] - 6:origin[1] + 1, x1 - 12:x1 - 4]   # the run's last glyph, inside its box
        assert (last.max(axis=2) > 150).any(), f"no ink at the end of {text!r}"
    x, y, w, h = legend_box(image.shape, legend_items(scene, OverlayStyle()), 0.8 * scale, corner, status_bottom + 4)
    assert 0 <= x and x + w <= width and 0 <= y and y + h <= height
    assert y >= status_bottom or y + h <= runs[0][1][1] - 20
    for _, _, (bx0, by0, bx1, by1) in robot_label_boxes(camera, sample.robot_pose[:, :2], scene.robot_radius_m, scale,
                                                          scene.deck_height_m, image.shape[:2]):
        assert 0 <= bx0 and bx1 <= width and 0 <= by0 and by1 <= height
