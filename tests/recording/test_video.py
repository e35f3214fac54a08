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
    stop = []
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.append(signum))  # as the runner's: note it
    i = 0
    while not stop:
        writer.write(_frame(i % 35))
        i += 1
        if i == 20:
            print("ready", flush=True)
    writer.close()
    print(writer.frames_written, flush=True)
""")


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_a_sigterm_noted_then_closed_leaves_every_written_frame_playable(tmp_path, suffix):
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
    with pytest.raises(RuntimeError, match="could not open a libx264 writer"):
        VideoWriter(tmp_path / "taken.mp4", fps=10, size=SIZE)


def _top_level_boxes(path):
    """The mp4's top-level box types, in file order."""
    data, boxes, at = Path(path).read_bytes(), [], 0
    while at + 8 <= len(data):
        size = int.from_bytes(data[at:at + 4], "big")
        boxes.append(data[at + 4:at + 8].decode("latin-1"))
        if size == 1:
            size = int.from_bytes(data[at + 8:at + 16], "big")
        if size < 8:
            break
        at += size
    return boxes


def test_mp4_is_h264_yuv420p_with_its_index_in_front(tmp_path):
    import av

    path = tmp_path / "clip.mp4"
    with VideoWriter(path, fps=30, size=SIZE) as writer:
        for i in range(40):
            writer.write(_frame(i))
    info = probe_video(path)
    assert (info.codec, info.frame_count) == ("h264", 40)
    with av.open(str(path)) as container:
        assert container.streams.video[0].codec_context.pix_fmt == "yuv420p"
    boxes = _top_level_boxes(path)
    assert boxes.index("moov") < boxes.index("mdat") and "moof" not in boxes  # faststart, not fragments
    assert not list(tmp_path.glob("*.tmp"))


KILLED_CHILD = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_video import _frame
    from testbed.recording.video import VideoWriter

    writer = VideoWriter({path!r}, fps=30, size=(320, 240))
    i = 0
    while True:
        writer.write(_frame(i % 35))
        i += 1
        print(i, time.monotonic(), flush=True)
        time.sleep(0.01)
""")


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".mp4", ".webm"])
def test_sigkill_leaves_every_frame_written_a_second_before_playable(tmp_path, suffix):
    """The fragmented mp4 (and webm's clusters) reach the disk as they are written: a process
    killed outright leaves a file that opens and decodes, in order, at least the frames the
    writer had been given one second before the kill."""
    import time

    path = tmp_path / f"killed{suffix}"
    child = subprocess.Popen([sys.executable, "-c", KILLED_CHILD.format(tests=str(Path(__file__).parent),
                                                                         path=str(path))],
                             stdout=subprocess.PIPE, text=True)
    written = []   # (frames written, monotonic time)
    try:
        while True:
            count, at = child.stdout.readline().split()
            written.append((int(count), float(at)))
            if written[-1][1] - written[0][1] > 3.0:
                break
        child.kill()
        killed_at = time.monotonic()
        child.wait(timeout=10)
    finally:
        child.kill()
    before = max(count for count, at in written if at <= killed_at - 1.0)
    info = probe_video(path)
    assert info.frame_count >= before > 0
    columns = [_disc_column(frame) for frame in iter_frames(path)]
    np.testing.assert_allclose(columns, [20 + 8 * (i % 35) for i in range(len(columns))], atol=2.0)


FSIZE_CHILD = textwrap.dedent("""
    import resource, sys
    sys.path.insert(0, {tests!r})
    from test_video import _frame
    from testbed.recording.video import VideoWriteError, VideoWriter

    resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, 30_000))
    writer = VideoWriter({path!r}, fps=30, size=(320, 240))
    try:
        for i in range(2000):
            writer.write(_frame(i % 35) + (i % 7))
    except VideoWriteError as exc:
        print(exc.errno, writer.frames_written, writer.closed, str(exc), sep="|")
""")


def test_a_file_size_limit_is_an_error_not_a_silent_stop(tmp_path):
    import errno

    path = tmp_path / "limited.mp4"
    out = subprocess.run([sys.executable, "-c", FSIZE_CHILD.format(tests=str(Path(__file__).parent), path=str(path))],
                         capture_output=True, text=True, timeout=120)
    code, frames, closed, message = out.stdout.strip().split("|")
    assert int(code) == errno.EFBIG and closed == "True" and 0 < int(frames) < 2000
    assert message.startswith(str(path)) and "File too large" in message
    assert not list(tmp_path.glob("*.tmp"))
