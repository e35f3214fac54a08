"""Video files with OpenCV alone (its bundled FFmpeg; no ffmpeg binary, no H.264 here).

Formats, chosen by the file's extension:

- ``.mp4``: MPEG-4 Part 2 (fourcc ``mp4v``), about 1 ms a 640×480 frame to encode. Plays in
  desktop players and VLC; browsers do not play MPEG-4 Part 2.
- ``.webm``: VP9 (fourcc ``VP90``), plays in browsers. About 15 ms a 640×480 frame, and
  ``close()`` takes a further ~0.6 s while the encoder drains its look-ahead.

A file is complete once ``close()`` returns, which a Ctrl-C or SIGTERM handler can call. A
process killed outright (SIGKILL, out of memory) never gets there:

- ``.mp4`` is then unreadable: its index (``moov``) is written only at close, and OpenCV gives
  no way to ask for a fragmented mp4;
- ``.webm`` keeps what reached the disk: everything but the last ~256 KiB of encoded data and
  the encoder's look-ahead. That is most of a long video but, for easily compressed renders,
  possibly all of a short one. Its frame count header is never written, so count frames by
  decoding (``probe_video``) rather than with ``CAP_PROP_FRAME_COUNT``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from testbed.quiet import native_output

FOURCC_BY_SUFFIX = {".mp4": "mp4v", ".webm": "VP90"}


class VideoWriter:
    """Write BGR uint8 frames of one size to ``path`` (.mp4 or .webm) at ``fps``.

    ``size`` is (width_px, height_px), both even (the codecs store 4:2:0 chroma; OpenCV would
    otherwise silently crop). Frames of any other shape or dtype are refused, where OpenCV
    would silently drop them. ``close()`` is idempotent and may be called from a signal handler
    (which Python runs in the main thread: write from that thread too); ``write`` after it
    raises ValueError, like a closed file.
    """

    def __init__(self, path, fps: float, size: tuple[int, int]):
        self.path = Path(path)
        fourcc = FOURCC_BY_SUFFIX.get(self.path.suffix.lower())
        if fourcc is None:
            raise ValueError(f"video path must end in {' or '.join(FOURCC_BY_SUFFIX)}, "
                             f"got {str(path)!r}")
        width, height = (int(v) for v in size)
        if width <= 0 or height <= 0 or width % 2 or height % 2:
            raise ValueError(f"video size must be positive even (width, height), got {size!r}")
        if not fps > 0:
            raise ValueError(f"video fps must be positive, got {fps!r}")
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"no directory {str(self.path.parent)!r} for video {str(path)!r}")
        self.fps = float(fps)
        self.size = (width, height)
        self.frames_written = 0
        printed: list[str] = []
        with native_output(printed, fds=(2,)):
            writer = cv2.VideoWriter(str(self.path), cv2.CAP_FFMPEG,
                                     cv2.VideoWriter_fourcc(*fourcc), self.fps, self.size)
        if not writer.isOpened():
            writer.release()
            detail = " ".join(printed[0].split())[-400:] if printed else ""
            raise RuntimeError(f"OpenCV could not open a {fourcc} writer for {str(path)!r}"
                               + (f": {detail}" if detail else ""))
        self._writer: cv2.VideoWriter | None = writer

    @property
    def closed(self) -> bool:
        return self._writer is None

    def write(self, frame_bgr: np.ndarray) -> None:
        writer = self._writer
        if writer is None:
            raise ValueError(f"write to closed video {str(self.path)!r}")
        width, height = self.size
        if frame_bgr.shape != (height, width, 3) or frame_bgr.dtype != np.uint8:
            raise ValueError(f"video frames must be uint8 of shape {(height, width, 3)}, "
                             f"got {frame_bgr.dtype} {frame_bgr.shape}")
        # Counted before the encoder call: Python runs signal handlers when a call returns, not
        # between these two statements, so a handler that closes the video sees the exact count.
        self.frames_written += 1
        try:
            writer.write(frame_bgr)
        except BaseException:
            self.frames_written -= 1
            raise

    def close(self) -> None:
        """Finish the file (flush the encoder, write the index). Idempotent."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.release()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


@dataclass(frozen=True)
class VideoInfo:
    frame_count: int
    width_px: int
    height_px: int
    fps: float


def iter_frames(path):
    """Decode ``path`` with cv2.VideoCapture, yielding BGR uint8 frames."""
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise RuntimeError(f"OpenCV could not open video {str(path)!r}")
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                return
            yield frame
    finally:
        capture.release()


def probe_video(path) -> VideoInfo:
    """Frame count (by decoding every frame, which also works for an unfinished .webm) and
    frame size of a video; fps as the container states it."""
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise RuntimeError(f"OpenCV could not open video {str(path)!r}")
    try:
        fps = capture.get(cv2.CAP_PROP_FPS)
        ok, first = capture.read()
        count, shape = (1, first.shape[:2]) if ok else (0, (0, 0))
        while ok and capture.grab():
            count += 1
    finally:
        capture.release()
    return VideoInfo(count, shape[1], shape[0], fps)
