"""The composite's time labels never overlap each other or the title, and stay in the frame."""

from __future__ import annotations

import numpy as np
import pytest

from testbed.build import prepare
from testbed.recording.overlay import text_box
from testbed.recording.recorder import place_labels


def _overlap(a, b) -> bool:
    return not (a[2] < b[0] or b[2] < a[0] or a[3] < b[1] or b[3] < a[1])


def test_labels_at_crowded_anchors_are_placed_without_overlap():
    """Twelve moments, anchors a few pixels apart (a formation that waits at a doorway) and some
    under the title: every placed label's box is clear of the others, of the title's and inside
    the frame, and the first moment is always shown."""
    shape, scale = (480, 640, 3), 0.5
    title = text_box("formation at 12 moments, t = 0 - 40.0 s", (8, 20), scale)
    anchors = [(f"{t:.1f} s", np.array([300.0 + 3 * i, 200.0 + 2 * i])) for i, t in enumerate(np.arange(12) * 3.3)]
    anchors += [("41.0 s", np.array([20.0, 0.0])), ("42.0 s", np.array([639.0, 479.0]))]
    placed = place_labels(anchors, shape, scale, [title])
    boxes = [text_box(label, origin, scale) for label, origin in placed]
    assert placed[0][0] == "0.0 s"
    assert all(not _overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    assert all(not _overlap(b, title) for b in boxes)
    assert all(0 <= b[0] and b[2] <= shape[1] and 0 <= b[1] and b[3] <= shape[0] for b in boxes)
    assert 1 < len(placed) < len(anchors)


@pytest.mark.slow
def test_the_doorway_composite_draws_its_time_labels_clear_of_each_other_and_the_title(tmp_path, monkeypatch):
    """carry_doorway's composite (the kinematic run, the formation waiting at the gap): every text
    the composite draws (its time labels and the title) has a box clear of every other's, inside
    the frame, and the composite shows more than its first and last moment's time."""
    import testbed.recording.recorder as recorder
    from testbed.runner import run
    from testbed.scenario import load_scenario

    drawn = []
    real = recorder.draw_text

    def draw_text(image, text, origin=(10, 24), *args, scale=0.6, **kwargs):
        drawn.append(text_box(text, origin, scale))
        return real(image, text, origin, *args, scale=scale, **kwargs)

    monkeypatch.setattr(recorder, "draw_text", draw_text)
    scenario = load_scenario("carry_doorway", {"recorder.video": False}, backend="kinematic")
    stills = recorder.StillsRecorder(prepare(scenario), tmp_path, scenario.recorder)
    run(scenario=scenario, observers=[stills], plots=False)
    assert (tmp_path / "formation_composite.png").exists() and len(drawn) >= 3
    assert all(not _overlap(a, b) for i, a in enumerate(drawn) for b in drawn[i + 1:])
    height, width = scenario.recorder.height, scenario.recorder.width
    assert all(0 <= b[0] and b[2] <= width and 0 <= b[1] and b[3] <= height for b in drawn)
