"""Video files: every frame written comes back, in both formats, also after a SIGTERM."""

import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import cv2
import numpy as np
import pytest

from testbed.recording.video import VideoWriter, iter_frames, probe_video

SIZE = (320, 240)


def _frame(i, size=SIZE):
    """A frame whose content moves with i: a bright disc sweeping left to right."""
    width, height = size
    frame = np.full((height, width, 3), 40, np.uint8)
    cv2.circle(frame, (20 + 8 * i, height // 2), 18, (0, 220, 255), -1)
    cv2.putText(frame, str(i), (8, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 255), 2)
    return frame


def _disc_column(frame):
    mask = (frame[..., 2] > 180) & (frame[..., 0] < 100)
    return np.nonzero(mask)[1].mean()


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_every_frame_comes_back_with_its_content(tmp_path, suffix):
    path, n = tmp_path / f"clip{suffix}", 30
    with VideoWriter(path, fps=15, size=SIZE) as writer:
        for i in range(n):
            writer.write(_frame(i))
    assert writer.closed and writer.frames_written == n
    info = probe_video(path)
    assert (info.frame_count, info.width_px, info.height_px) == (n, *SIZE)
    assert info.fps == pytest.approx(15)
    frames = list(iter_frames(path))
    assert len(frames) == n
    assert all(frame.std() > 10 for frame in frames)  # not blank
    columns = [_disc_column(frame) for frame in frames]
    np.testing.assert_allclose(columns, [20 + 8 * i for i in range(n)], atol=2.0)


def test_close_is_idempotent_and_a_closed_writer_refuses_frames(tmp_path):
    writer = VideoWriter(tmp_path / "a.mp4", fps=10, size=SIZE)
    writer.write(_frame(0))
    writer.close()
    writer.close()
    with pytest.raises(ValueError, match="closed"):
        writer.write(_frame(1))
    assert probe_video(tmp_path / "a.mp4").frame_count == 1


def test_frames_of_the_wrong_shape_are_refused_not_dropped(tmp_path):
    with VideoWriter(tmp_path / "a.mp4", fps=10, size=SIZE) as writer:
        with pytest.raises(ValueError, match=r"\(240, 320, 3\)"):
            writer.write(np.zeros((240, 321, 3), np.uint8))
        with pytest.raises(ValueError, match="uint8"):
            writer.write(np.zeros((240, 320, 3), np.float32))


@pytest.mark.parametrize("path, size, error, match", [
    ("clip.avi", SIZE, ValueError, r"\.mp4 or \.webm"),
    ("clip.mp4", (321, 240), ValueError, "even"),
    ("missing/clip.mp4", SIZE, FileNotFoundError, "missing"),
])
def test_bad_writer_arguments_are_named(tmp_path, path, size, error, match):
    with pytest.raises(error, match=match):
        VideoWriter(tmp_path / path, fps=10, size=size)


CHILD = textwrap.dedent("""
    import signal, sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_video import _frame
    from testbed.recording.video import VideoWriter

    writer = VideoWriter({path!r}, fps=15, size=(320, 240))

    def stop(signum, frame):
        writer.close()
        print(writer.frames_written, flush=True)
        sys.exit(0)

    signal.signal(signal.SIGTERM, stop)
    i = 0
    while True:
        writer.write(_frame(i % 35))
        i += 1
        if i == 20:
            print("ready", flush=True)
""")


@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_a_sigterm_handler_that_closes_leaves_every_written_frame_playable(tmp_path, suffix):
    path = tmp_path / f"stopped{suffix}"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD.format(tests=str(Path(__file__).parent), path=str(path))],
        stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        child.send_signal(signal.SIGTERM)
        written = int(child.stdout.readline())
        assert child.wait(timeout=30) == 0
    finally:
        child.kill()
    assert written >= 20
    assert probe_video(path).frame_count == written
    columns = [_disc_column(frame) for frame in iter_frames(path)]
    np.testing.assert_allclose(columns, [20 + 8 * (i % 35) for i in range(written)], atol=2.0)


def test_a_writer_that_does_not_open_says_so(tmp_path):
    (tmp_path / "taken.mp4").mkdir()  # a directory where the file should go
    with pytest.raises(RuntimeError, match="could not open a mp4v writer"):
        VideoWriter(tmp_path / "taken.mp4", fps=10, size=SIZE)
