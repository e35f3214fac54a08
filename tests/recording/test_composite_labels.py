"""The composite's time labels never overlap each other or the title, and stay in the frame."""

from __future__ import annotations

import numpy as np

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
