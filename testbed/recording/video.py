"""Video files with PyAV (FFmpeg's libraries, with libx264 and libvpx in its wheels).

Formats, chosen by the file's extension:

- ``.mp4`` (the default): H.264 (libx264), yuv420p — what browsers, slide software and
  players play. Written as a *fragmented* mp4 (``movflags=frag_keyframe+empty_moov+
  default_base_moof``): the header (``moov``, with no sample table) comes first, then one
  ``moof`` + ``mdat`` fragment per keyframe, each flushed to the file as it is finished. So
  the file is playable at every moment of the run, and a process killed outright (SIGKILL,
  out of memory) leaves every frame up to the last keyframe: the writer forces a keyframe
  every second of video or ``max_fragment_wall_s`` of wall time, whichever comes first, and
  the encoder holds no frames back (``tune=zerolatency``: no look-ahead, no B-frames), so
  at most about half a second of wall time is lost.
  ``close()`` then rewrites it as an ordinary mp4 with ``faststart`` (the full index in
  front, what a browser needs to start at once and seek): a copy of the encoded packets, no
  re-encode, through ``video.mp4.tmp`` renamed over the original. Should that copy fail (full
  disk), the fragmented file stays: it plays too (browsers, VLC, FFmpeg-based players),
  seeking through its fragments.
- ``.webm``: VP9 (libvpx-vp9, real-time settings, no look-ahead: a frame given is a frame
  out). Matroska clusters are flushed as they are written, so a killed process leaves a webm
  that plays up to its last cluster; its index (cues) and duration are written only by ``close()``.

Write failures (a file-size limit, a full disk) raise ``VideoWriteError`` from ``write`` or
``close`` with the file and the system's reason; they are never ignored.

Decoding (``iter_frames``, ``probe_video``) is PyAV too; frames are counted by decoding,
which works for a fragmented or unfinished file whose header has no frame count.
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from testbed.recording.yuv import to_i420

CODEC_BY_SUFFIX = {".mp4": "libx264", ".webm": "libvpx-vp9"}
FRAGMENTED_MP4 = "frag_keyframe+empty_moov+default_base_moof"
# x264: zerolatency so that a frame given is a frame out (a crash loses no look-ahead). ultrafast
# at crf 26: 1.7 ms CPU a 640×480 frame of the default run here against 4.1 ms for veryfast at
# crf 23 (x264's default quality), and no further from the rendered frames (PSNR against them,
# 360 frames: Y 44.6 / chroma 51.2 dB, worst frame 45.3, against 44.5 / 49.6 / 44.9), for a file
# 1.29 times larger (the whole default run: 15.8 MB against 12.3 MB). One thread: the render workers
# already keep the other cores busy, and zerolatency's slice threads cost CPU to hand a frame
# round (2 cores, 300 frames: 5.2 ms CPU and 5.4 ms wall a frame at veryfast with one thread,
# 6.9 ms CPU and 9.3 ms wall with x264's default, the same size)
X264_OPTIONS = {"preset": "ultrafast", "tune": "zerolatency", "crf": "26", "threads": "1"}


# VP9: lag-in-frames 0, as x264's zerolatency: libvpx otherwise holds 24 frames back for its
# look-ahead (0.8 s of video), which a killed process loses on top of the unfinished cluster
VP9_OPTIONS = {"deadline": "realtime", "cpu-used": "8", "row-mt": "1", "crf": "32", "b": "0", "lag-in-frames": "0"}


class VideoWriteError(OSError):
    """The video file could not be written (file-size limit, full disk, ...): ``errno`` the
    system's error number, ``str()`` the file, how far it got and the system's reason."""

    def __init__(self, errno: int | None, message: str):
        super().__init__(message)
        self.errno = errno


class VideoWriter:
    """Write uint8 frames of one size to ``path`` (.mp4 or .webm) at ``fps``: BGR (H, W, 3), or
    already converted by ``to_i420`` (H·3/2, W) — a BGR frame is converted the same way, so both
    give the same video.

    ``size`` is (width_px, height_px), both even (yuv420p stores chroma at half resolution).
    Frames of any other shape or dtype are refused. ``close()`` is idempotent; ``write`` after
    it raises ValueError, like a closed file. Do not close from a signal handler: it may run
    between the encoder's output and the muxer's input, and that frame is lost (the runner's
    handlers only note the request; the loop then stops and closes). ``frames_written`` counts the
    frames handed to the encoder; after a ``VideoWriteError`` the file holds those up to the
    last fragment that reached the disk, and the writer is closed.
    """

    def __init__(self, path, fps: float, size: tuple[int, int], *, max_fragment_wall_s: float = 0.5,
                 faststart: bool = True):
        self.path = Path(path)
        codec = CODEC_BY_SUFFIX.get(self.path.suffix.lower())
        if codec is None:
            raise ValueError(f"video path must end in {' or '.join(CODEC_BY_SUFFIX)}, got {str(path)!r}")
        width, height = (int(v) for v in size)
        if width <= 0 or height <= 0 or width % 2 or height % 2:
            raise ValueError(f"video size must be positive even (width, height), got {size!r}")
        if not fps > 0:
            raise ValueError(f"video fps must be positive, got {fps!r}")
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"no directory {str(self.path.parent)!r} for video {str(path)!r}")
        self.fps = float(fps)
        self.size = (width, height)
        self.codec = codec
        self.frames_written = 0
        self.max_fragment_wall_s = float(max_fragment_wall_s)
        self.faststart = faststart and codec == "libx264"
        self._keyframe_every = max(1, round(self.fps))
        self._last_keyframe_wall = -float("inf")
        rate = Fraction(self.fps).limit_denominator(1001)
        options = {"flush_packets": "1"}   # every muxed packet handed to the OS: a kill loses no buffer
        if codec == "libx264":
            options["movflags"] = FRAGMENTED_MP4
        try:
            self._container = av.open(str(self.path), "w", format="mp4" if codec == "libx264" else "webm",
                                      options=options)
        except (av.FFmpegError, OSError) as exc:
            raise RuntimeError(f"could not open a {codec} writer for {str(path)!r}: {exc}") from exc
        try:
            stream = self._container.add_stream(codec, rate=rate,
                                                options=dict(X264_OPTIONS if codec == "libx264" else VP9_OPTIONS))
            stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
            stream.codec_context.gop_size = self._keyframe_every
            stream.codec_context.time_base = 1 / rate
            self._container.start_encoding()   # opens the file and writes the header: fail here, not later
        except (av.FFmpegError, OSError) as exc:
            with contextlib.suppress(Exception):
                self._container.close()
            raise RuntimeError(f"could not open a {codec} writer for {str(path)!r}: {exc}") from exc
        except BaseException:
            with contextlib.suppress(Exception):
                self._container.close()
            raise
        self._stream = stream

    @property
    def closed(self) -> bool:
        return self._container is None

    def write(self, frame: np.ndarray) -> None:
        container = self._container
        if container is None:
            raise ValueError(f"write to closed video {str(self.path)!r}")
        width, height = self.size
        if frame.dtype != np.uint8 or frame.shape not in ((height, width, 3), (height * 3 // 2, width)):
            raise ValueError(f"video frames must be uint8 of shape {(height, width, 3)} (BGR) or "
                             f"{(height * 3 // 2, width)} (I420), got {frame.dtype} {frame.shape}")
        if frame.ndim == 3:
            frame = to_i420(frame)
        frame = av.VideoFrame.from_ndarray(frame, format="yuv420p")
        frame.pts = self.frames_written
        now = time.monotonic()
        if self.frames_written % self._keyframe_every == 0 or now - self._last_keyframe_wall >= self.max_fragment_wall_s:
            # a keyframe starts a fragment, which writes out the one before (see module docstring)
            frame.pict_type = av.video.frame.PictureType.I
            self._last_keyframe_wall = now
        try:
            container.mux(self._stream.encode(frame))
        except av.FFmpegError as exc:
            self._abandon()
            raise VideoWriteError(exc.errno, f"{self.path}: write failed after {self.frames_written} frames: "
                                  f"{exc.strerror}") from exc
        self.frames_written += 1

    def close(self) -> None:
        """Finish the file (flush the encoder, write the trailer; mp4: rewrite with faststart).
        Idempotent. Raises VideoWriteError if the file could not be finished."""
        container, self._container = self._container, None
        if container is None:
            return
        try:
            container.mux(self._stream.encode(None))
            container.close()
        except av.FFmpegError as exc:
            with contextlib.suppress(Exception):
                container.close()
            raise VideoWriteError(exc.errno, f"{self.path}: finishing the file failed: {exc.strerror}") from exc
        if self.faststart and self.frames_written:
            self._rewrite_faststart()

    def _abandon(self) -> None:
        container, self._container = self._container, None
        with contextlib.suppress(Exception):
            container.close()

    def _rewrite_faststart(self) -> None:
        """Copy the fragmented file's packets into an ordinary mp4 with its index in front; keep
        the fragmented file if that fails (it plays too), never leave the temporary file."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with av.open(str(self.path)) as source, \
                    av.open(str(tmp), "w", format="mp4", options={"movflags": "faststart"}) as target:
                inp = source.streams.video[0]
                out = target.add_stream_from_template(inp)
                for packet in source.demux(inp):
                    if packet.dts is None:
                        continue
                    packet.stream = out
                    target.mux(packet)
            os.replace(tmp, self.path)
        except (av.FFmpegError, OSError):
            tmp.unlink(missing_ok=True)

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
    codec: str = ""


def iter_frames(path):
    """Decode ``path`` (mp4 or webm), yielding BGR uint8 frames; a truncated tail ends the
    iteration instead of raising."""
    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as exc:
        raise RuntimeError(f"could not open video {str(path)!r}: {exc}") from exc
    with container:
        try:
            for frame in container.decode(video=0):
                yield frame.to_ndarray(format="bgr24")
        except av.FFmpegError:
            return


def probe_video(path) -> VideoInfo:
    """Frame count (by decoding every frame), frame size, fps as the container states it, and
    the codec's name ("h264", "vp9")."""
    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as exc:
        raise RuntimeError(f"could not open video {str(path)!r}: {exc}") from exc
    with container:
        stream = container.streams.video[0]
        count = 0
        try:
            for _ in container.decode(stream):
                count += 1
        except av.FFmpegError:
            pass
        rate = stream.average_rate or stream.base_rate or stream.guessed_rate
        return VideoInfo(count, stream.codec_context.width, stream.codec_context.height,
                         float(rate) if rate else 0.0, stream.codec_context.name)
