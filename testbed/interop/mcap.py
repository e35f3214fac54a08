"""A run as an MCAP file of ROS 2 messages (CDR), for Foxglove, ``ros2 bag`` and rosbags.

``write_mcap(record, path)`` writes a finished record (``formation-testbed export RUN_DIR --to
mcap``); ``McapRecorder`` writes ``run.mcap`` while the run goes (``recorder.mcap: true``). The
topics and types are ``testbed.interop.topics``'s; log time = publish time = header stamps = sim
time (ns from the run's start); one message per topic per control step.

The file is readable after every append, not only at its end, and at every moment of one: an
append writes its chunk and the chunk's message indexes after the file's end (DataEnd, a footer
without summary, the closing magic) and moves the end without ever touching the bytes a reader
checks before the new bytes are all written (``McapFile._commit``: a padding record's length,
the new end, the chunk, the length again). A run killed anywhere, its writer included, leaves a
file that rosbags and the mcap library read to its last append by scanning (an MCAP without
summary is still valid); a failed append cuts the file back to the one before. ``close`` writes
the summary (schemas, channels, statistics, chunk indexes) that lets a reader seek.

Needs the ``[export]`` extra (the ``mcap`` library's record writers; zstd or lz4 for chunks).
The messages are laid out by ``testbed.interop.cdr`` (numpy fills many steps at once; the live
recorder's chunks as LZ4 blocks by ``testbed.interop.lz4_steps``); no ROS installation is needed.
"""

from __future__ import annotations

import fcntl
import os
import queue
import struct
import subprocess
import sys
import threading
import zlib
from functools import partial
from pathlib import Path

import numpy as np

from testbed.interop import cdr, topics
from testbed.interop.lz4_steps import Lz4Steps
from testbed.interop.msgdefs import definition
from testbed.interop.pipe import send
from testbed.interop.record import RunRecord, Scene, yaw_quaternion
from testbed.log import shape_edges

MAGIC = b"\x89MCAP0\r\n"
PAD = 0x80          # a private record (MCAP keeps 0x80-0xFF for applications): padding, see McapFile._commit
PAGE = 4096         # writes within one page are whole or not at all when a process is killed
LIBRARY = "formation-testbed"
CHUNK_BYTES = 16 << 20   # uncompressed bytes per chunk (at least one step)
MAX_FLUSH_STEPS = 256    # the live recorder's appends: a chunk, at most this many steps
PIPE_BYTES = 1 << 20     # the pipe to the live recorder's writer (Linux's limit for a user)

ROBOT_COLOR = (0.15, 0.35, 0.85, 1.0)
PAYLOAD_COLOR = (0.9, 0.55, 0.15, 0.85)
OBSTACLE_COLOR = (0.45, 0.45, 0.45, 1.0)
PATH_COLOR = (0.1, 0.65, 0.25, 1.0)
GOAL_COLOR = (0.1, 0.8, 0.3, 0.35)
OBSTACLE_HEIGHT_M = 0.5


class MissingExtra(ImportError):
    """A library of an optional extra is not installed; the message names the extra."""


def _mcap():
    try:
        from mcap import records
        from mcap.data_stream import RecordBuilder
    except ImportError:
        raise MissingExtra("MCAP export needs the mcap library: pip install 'formation-testbed[export]'") from None
    return records, RecordBuilder


def _compressor(name: str, level: int = 1):
    if name == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=level).compress
    if name == "lz4":
        import lz4.frame

        return lambda data: lz4.frame.compress(data, block_linked=False)
    if name == "":
        return lambda data: data
    raise ValueError(f"compression: zstd, lz4 or '' (none), got {name!r}")


# -- the channels and one step's messages ---------------------------------------------------


def channels(scene: Scene, *, payload: bool, safety: bool, faults: bool) -> list[tuple[str, str]]:
    """(topic, type) of every channel of a run, in the order of a step's messages."""
    out = [(topics.CLOCK, topics.TYPES["clock"])]
    out += topics.robot_topics(scene.m)
    if payload:
        out.append((topics.PAYLOAD_ODOM, topics.TYPES["payload_odom"]))
    out.append((topics.MARKERS, topics.TYPES["markers"]))
    out += [(name, topics.TYPES["float64"]) for name in (topics.FORMATION_VALUE, topics.SHAPE_ERROR, topics.LEADER_S0)]
    if safety:
        out += [(topics.SAFETY_ACTIVE, topics.TYPES["bool"]), (topics.SAFETY_CORRECTION, topics.TYPES["float64"])]
    if faults:
        out.append((topics.FAULTS_ACTIVE, topics.TYPES["uint8_array"]))
    return out


def _markers(scene: Scene, payload: bool) -> cdr.Cdr:
    """/formation/markers: one marker per robot (slot marker.robot) and the payload (marker.payload);
    obstacles, boxes, the path and the goal region fixed."""
    c = cdr.Cdr()
    frame = topics.FRAME
    r, h = scene.robot_radius_m, scene.robot_height_m
    entries = []
    robot_pose = partial(cdr.planar_pose, prefix="marker.robot", z=0.5 * h)
    for i in range(scene.m):
        entries.append(dict(ns="robots", marker_id=i, kind="CYLINDER", pose_of=robot_pose, scale=(2 * r, 2 * r, h),
                            color=ROBOT_COLOR))
    if payload:
        entries.append(dict(ns="payload", marker_id=0, kind="CUBE", pose_of=partial(cdr.pose, slot="marker.payload"),
                            scale=tuple(scene.payload_size_m), color=PAYLOAD_COLOR))
    z = 0.5 * OBSTACLE_HEIGHT_M
    for k, (x, y, radius) in enumerate(scene.obstacles):
        entries.append(dict(ns="obstacles", marker_id=k, kind="CYLINDER", pose_value=(x, y, z, 0, 0, 0, 1),
                            scale=(2 * radius, 2 * radius, OBSTACLE_HEIGHT_M), color=OBSTACLE_COLOR))
    for k, (x, y, lx, ly, yaw) in enumerate(scene.boxes):
        entries.append(dict(ns="boxes", marker_id=k, kind="CUBE", pose_value=(x, y, z, *yaw_quaternion(yaw)),
                            scale=(lx, ly, OBSTACLE_HEIGHT_M), color=OBSTACLE_COLOR))
    path = line_points(scene.path)
    path = np.column_stack([path, np.full(len(path), 0.005)])
    entries.append(dict(ns="path", marker_id=0, kind="LINE_STRIP", scale=(0.02, 0.0, 0.0), color=PATH_COLOR,
                        points=path))
    if scene.goal is not None:
        gx, gy = scene.goal
        entries.append(dict(ns="goal", marker_id=0, kind="CYLINDER", pose_value=(gx, gy, 0.005, 0, 0, 0, 1),
                            scale=(2 * scene.goal_radius_m, 2 * scene.goal_radius_m, 0.01), color=GOAL_COLOR))
    c.count(len(entries))
    for entry in entries:
        cdr.marker(c, frame_id=frame, **entry)
    return c


def line_points(points: np.ndarray, tolerance_m: float = 1e-3) -> np.ndarray:
    """``points`` (N, 2) without the ones within ``tolerance_m`` of the segment drawn without them
    (Ramer-Douglas-Peucker): a line strip through the sampled path's points that passes within
    1 mm of every one of them, the straight runs' points dropped."""
    points = np.asarray(points, dtype=float)
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        off = segment_distance(points[a + 1:b], points[a], points[b])
        k = int(np.argmax(off))
        if off[k] > tolerance_m:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return points[keep]


def segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) distances of points q (N, 2) to the segment from a to b."""
    d = b - a
    length_sq = float(d @ d)
    t = np.clip((q - a) @ d / length_sq, 0.0, 1.0) if length_sq > 0 else np.zeros(len(q))
    closest = a + t[:, None] * d
    return np.hypot(q[:, 0] - closest[:, 0], q[:, 1] - closest[:, 1])


def step_frame(scene: Scene, channel_list: list[tuple[str, str]]) -> cdr.Frame:
    """The template of one step's messages, channel ids 1, 2, … in ``channel_list``'s order."""
    frame = cdr.Frame()
    world = topics.FRAME
    for cid, (topic, _) in enumerate(channel_list, start=1):
        c = cdr.Cdr()
        kind = topic.rsplit("/", 1)[-1] if topic.startswith("/robot_") else topic
        if topic == topics.CLOCK:
            cdr.clock(c)
        elif topic == topics.PAYLOAD_ODOM:
            cdr.odometry(c, "payload", world, partial(cdr.pose, slot="payload.pose"), ("payload.twist",) * 6)
        elif topic == topics.MARKERS:
            c = _markers(scene, any(t == topics.PAYLOAD_ODOM for t, _ in channel_list))
        elif topic in (topics.FORMATION_VALUE, topics.SHAPE_ERROR, topics.LEADER_S0, topics.SAFETY_CORRECTION):
            cdr.float64(c, topic)
        elif topic == topics.SAFETY_ACTIVE:
            cdr.boolean(c, topic)
        elif topic == topics.FAULTS_ACTIVE:
            cdr.uint8_multi_array(c, topic, len(scene.fault_labels), "faults")
        else:   # /robot_I/...
            robot, kind = topic.strip("/").split("/")
            if kind == "odom":
                cdr.odometry(c, robot, world, partial(cdr.planar_pose, prefix="odom"), cdr.unicycle_twist("odom"))
            elif kind == "reference":
                velocity = "reference.velocity"
                cdr.odometry(c, world, world, partial(cdr.planar_pose, prefix="reference"),
                             (velocity, velocity, None, None, None, None))
            elif kind == "cmd_vel":
                cdr.twist(c, cdr.unicycle_twist("cmd_vel"))
            elif kind == "rho":
                cdr.vector3_stamped(c, ("rho", None, None), world)
            else:
                raise ValueError(f"no message layout for {topic}")
        frame.add(cid, c, kind)
    return frame


# slots that hold the same values as another slot, instance for instance (``slot_values`` gives
# both the same array): the LZ4 blocks copy them from the other's bytes where those are near
SAME_VALUES = {"cmd_vel.v": "odom.v", "cmd_vel.omega": "odom.omega", "marker.robot.xy": "odom.xy",
               "marker.robot.yaw": "odom.yaw"}


def _yaw_zw(heading: np.ndarray) -> np.ndarray:
    """(..., 2) the z and w of ``yaw_quaternion(heading)`` (x and y are zero), the same numbers."""
    half = 0.5 * np.asarray(heading, dtype=float)
    return np.stack([np.sin(half), np.cos(half)], axis=-1)


def slot_values(record: RunRecord, first_step: int = 0) -> dict[str, np.ndarray]:
    """The values of every slot of ``step_frame`` for the record's steps (T leading)."""
    T = record.steps
    t_ns = np.round(record.t * 1e9).astype(np.int64)
    stamp = np.column_stack([t_ns // 1_000_000_000, t_ns % 1_000_000_000]).astype(np.uint32)[:, None, :]
    pose = record.pose
    heading_q = _yaw_zw(pose[:, :, 2])   # planar_pose's slot
    ref_v = record.reference_velocity
    ref_heading = np.where(np.hypot(ref_v[..., 0], ref_v[..., 1]) > 0, np.arctan2(ref_v[..., 1], ref_v[..., 0]), 0.0)
    v, omega, xy = record.v[..., None], record.omega[..., None], pose[:, :, :2]
    values = {
        "sequence": (first_step + np.arange(T, dtype=np.uint32))[:, None, None],
        "time": np.repeat(t_ns.astype(np.uint64)[:, None], 2, axis=1)[:, None, :],
        "stamp": stamp,
        "odom.xy": xy,
        "odom.yaw": heading_q,
        "odom.v": v,
        "odom.omega": omega,
        "reference.xy": record.reference,
        "reference.yaw": _yaw_zw(ref_heading),
        "reference.velocity": ref_v,
        "cmd_vel.v": v,
        "cmd_vel.omega": omega,
        "rho": record.rho[..., None],
        "marker.robot.xy": xy,
        "marker.robot.yaw": heading_q,
        topics.FORMATION_VALUE: record.formation_value[:, None, None],
        topics.SHAPE_ERROR: record.shape_error[:, None, None],
        topics.LEADER_S0: record.s0[:, None, None],
    }
    if record.payload_pose is not None:
        p = record.payload_pose
        values["payload.pose"] = p[:, None, :]
        values["marker.payload"] = p[:, None, :]
        yaw = np.arctan2(2.0 * (p[:, 6] * p[:, 5] + p[:, 3] * p[:, 4]), 1.0 - 2.0 * (p[:, 4] ** 2 + p[:, 5] ** 2))
        vx, vy, wz = record.payload_velocity.T
        c, s = np.cos(yaw), np.sin(yaw)   # the twist in the payload's own frame, as Odometry has it
        z = np.zeros(T)
        values["payload.twist"] = np.column_stack([c * vx + s * vy, -s * vx + c * vy, z, z, z, wz])[:, None, :]
    if record.safety_active is not None:
        values[topics.SAFETY_ACTIVE] = record.safety_active[:, None, None]
        values[topics.SAFETY_CORRECTION] = record.safety_correction[:, None, None]
    if record.fault_active is not None:
        values[topics.FAULTS_ACTIVE] = record.fault_active[:, None, :]
    return values


# -- the file ---------------------------------------------------------------------------------


def _record(opcode: int, body: bytes) -> bytes:
    """An MCAP record: its opcode, its length and its body."""
    return struct.pack("<BQ", opcode, len(body)) + body


class McapFile:
    """An MCAP file (profile ``ros2``) written chunk by chunk, readable after every ``append``.

    Args:
        path: the file (created, or truncated).
        channel_list: (topic, ROS 2 type) per channel; channel ids are 1, 2, … in this order,
            schema ids 1, 2, … per distinct type.
        compression: of the chunks, ``zstd`` (default), ``lz4`` or ``""``.
        level: zstd's (1 by default; negative levels are faster and compress less).
    """

    def __init__(self, path: str | Path, channel_list: list[tuple[str, str]], *, compression: str = "zstd",
                 level: int = 1):
        records, self._Builder = _mcap()
        self._records = records
        self.path = Path(path)
        self._compress = _compressor(compression, level)
        self._compression = compression
        types = list(dict.fromkeys(kind for _, kind in channel_list))
        self._schemas = [records.Schema(id=k, name=kind, encoding="ros2msg", data=definition(kind).encode())
                         for k, kind in enumerate(types, start=1)]
        self._channels = [records.Channel(id=cid, topic=topic, message_encoding="cdr", metadata={},
                                          schema_id=types.index(kind) + 1)
                          for cid, (topic, kind) in enumerate(channel_list, start=1)]
        self._chunk_indexes: list[bytes] = []   # the summary's ChunkIndex records, laid out as chunks go
        self._indexes: dict = {}   # (frame, steps) → a chunk's MessageIndex records (``_message_indexes``)
        self._counts = np.zeros(len(channel_list), dtype=np.int64)
        self._start = self._end = None
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._offset = 0   # the file's length after its last commit: the next records go here
        self._pad: int | None = None   # the offset of the PAD record before the file's end (``_commit``)
        self._groups = {}  # opcode → the records' bytes, written once in the data section and again in the summary
        for opcode, group in ((0x03, self._schemas), (0x04, self._channels)):
            b = self._Builder()
            for record in group:
                record.write(b)
            self._groups[opcode] = b.end()
        b = self._Builder()
        records.Header(profile="ros2", library=LIBRARY).write(b)
        self._commit([MAGIC + b.end(), self._groups[0x03], self._groups[0x04]])

    def _tail(self) -> bytes:
        """DataEnd, a footer without summary, the closing magic: the end that follows a commit."""
        b = self._Builder()
        self._records.DataEnd(data_section_crc=0).write(b)
        self._records.Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
        return b.end() + MAGIC

    def _commit(self, parts: list, tail: bytes | None = None) -> int:
        """Append ``parts`` (bytes-like records, in order) after the file's end, then a padding
        record and ``tail`` (default ``_tail()``; it ends with a footer and the magic), so that a
        reader never meets the new bytes before all of them are written. Returns where ``tail``
        starts.

        The file ends ``… | PAD | DataEnd | Footer | magic``, PAD a private record (opcode 0x80:
        readers skip records they do not know) of a few zero bytes. The new bytes go after that
        end, which stays where it is: (1) PAD's length is set to reach the new footer's place
        (it runs past the file's end for the moment: rosbags stops there); (2) the new footer and
        magic at the new end (37 bytes in one page): the file is longer and valid, the old end and
        everything up to the new footer inside PAD; (3) the records, the new PAD and the rest of
        ``tail`` in between, still inside PAD; (4) PAD's length set back to cover only its zeros
        and the old end: the new records follow it. Each length is written in one page (a FILL
        record of nine bytes before PAD moves it off a page's edge): a process killed anywhere
        in this leaves the old file or the new one, or, between (1) and (2), the old one with PAD
        past its end (rosbags reads it; the mcap library's reader ends it with EndOfFile after the
        last message). A failed write cuts the file back to its last commit."""
        buffers = [memoryview(part).cast("B") for part in parts]
        tail = self._tail() if tail is None else tail
        start = self._offset
        fill, at, body = self._layout(sum(len(b) for b in buffers), len(tail))
        end = at + 9 + body + len(tail)
        try:
            if self._pad is not None:                                                           # (1)
                os.pwrite(self._fd, struct.pack("<Q", end - 37 - self._pad - 9), self._pad + 1)
            self._write([memoryview(tail)[-37:]], end - 37)                                    # (2)
            self._write(buffers + [fill + struct.pack("<BQ", PAD, body) + bytes(body), memoryview(tail)[:-37]],
                        start)                                                                 # (3)
            if self._pad is not None:                                                           # (4)
                os.pwrite(self._fd, struct.pack("<Q", start - self._pad - 9), self._pad + 1)
        except OSError:   # the file as its last commit left it, then say so
            try:
                if self._pad is not None:
                    os.pwrite(self._fd, struct.pack("<Q", start - 37 - self._pad - 9), self._pad + 1)
                os.ftruncate(self._fd, start)
            except OSError:
                pass
            raise
        self._pad, self._offset = at, end
        return at + 9 + body

    def _layout(self, size: int, tail: int) -> tuple[bytes, int, int]:
        """After ``size`` more bytes of records: the FILL record before the new PAD (or nothing), the
        PAD's offset and its zero bytes: PAD's length field in one page, and the footer and the
        magic at the end of a ``tail`` after it in one page."""
        at, fill = self._offset + size, b""
        if (at + 1) // PAGE != (at + 8) // PAGE:
            at, fill = at + 9, struct.pack("<BQ", PAD, 0)
        body = 0
        while (at + 9 + body + tail - 37) // PAGE != (at + 9 + body + tail - 1) // PAGE:
            body += 1
        return fill, at, body

    def _write(self, buffers: list, offset: int) -> None:
        total = sum(len(b) for b in buffers)
        written = os.pwritev(self._fd, buffers, offset)
        if written < total:   # short write: the rest as one piece
            rest = b"".join(bytes(b) for b in buffers)[written:]
            while rest:
                n = os.pwrite(self._fd, rest, offset + written)
                written += n
                rest = rest[n:]

    def append(self, frames: np.ndarray, t_ns: np.ndarray, frame: cdr.Frame, blocks: Lz4Steps | None = None) -> None:
        """The steps ``frames`` logged at ``t_ns`` (T,), as chunks of at most ``CHUNK_BYTES`` of
        records with their message indexes: (T, frame.size) uint8 records from ``Frame.fill``, or
        with ``blocks`` (the file's compression ``lz4``) (T, blocks.size) from ``blocks.fill``, each
        step's records already as an LZ4 block."""
        if blocks is not None and self._compression != "lz4":
            raise ValueError(f"LZ4 blocks given to a file of {self._compression or 'uncompressed'} chunks")
        per_chunk = max(1, CHUNK_BYTES // frame.size)
        for start in range(0, len(frames), per_chunk):   # a commit per chunk: its message indexes are reused
            self._commit(self._chunk(frames[start:start + per_chunk], t_ns[start:start + per_chunk], frame,
                                     blocks is not None))

    def _chunk(self, frames: np.ndarray, t_ns: np.ndarray, frame: cdr.Frame, compressed: bool = False) -> tuple:
        """The chunk record of ``frames`` and its message indexes, as pieces to write in order."""
        T = len(frames)
        if compressed:
            packed = Lz4Steps.chunk(frames)
            packed_size, raw_size = sum(len(p) if isinstance(p, bytes) else p.nbytes for p in packed), T * frame.size
        else:
            raw = np.ascontiguousarray(frames).reshape(-1).data
            packed = [self._compress(raw)]
            packed_size, raw_size = len(packed[0]), len(raw)
        start, end = int(t_ns[0]), int(t_ns[-1])
        compression = self._compression.encode()
        body = (np.array([start, end, raw_size], "<u8").tobytes() + np.uint32(0).tobytes()
                + np.uint32(len(compression)).tobytes() + compression + np.uint64(packed_size).tobytes())
        head = bytes([0x06]) + np.uint64(len(body) + packed_size).tobytes() + body
        chunk_length = len(head) + packed_size
        chunk_start = self._offset
        index, ids = self._message_indexes(frame, T)
        index["entries"][:, :, 0] = t_ns
        indexes = index.reshape(-1).view(np.uint8)   # written from here: valid until the next chunk
        record_size = index.dtype.itemsize
        index_start = chunk_start + chunk_length
        offsets = np.zeros(len(ids), dtype=np.dtype([("channel", "<u2"), ("offset", "<u8")]))
        offsets["channel"] = ids
        offsets["offset"] = index_start + np.arange(len(ids), dtype=np.uint64) * np.uint64(record_size)
        self._chunk_indexes.append(_record(0x08, np.array([start, end, chunk_start, chunk_length], "<u8").tobytes()
                                           + struct.pack("<I", offsets.nbytes) + offsets.tobytes()
                                           + struct.pack("<QI", indexes.nbytes, len(compression)) + compression
                                           + struct.pack("<QQ", packed_size, raw_size)))
        self._counts += T
        self._start = start if self._start is None else self._start
        self._end = end
        return (head, *packed, indexes)

    def _message_indexes(self, frame: cdr.Frame, T: int) -> tuple[np.ndarray, np.ndarray]:
        """The MessageIndex records of a chunk of ``T`` steps of ``frame`` (every channel has one
        message a step, at the same place in each step's records), kept per ``T``: only their log
        times change from chunk to chunk. And the channel ids, in the records' order."""
        key = (id(frame), T)
        if key not in self._indexes:
            ids = np.array(list(frame.offsets), dtype=np.uint16)
            where = np.array(list(frame.offsets.values()), dtype=np.uint64)
            index = np.zeros(len(ids), dtype=np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"),
                                                      ("size", "<u4"), ("entries", "<u8", (T, 2))]))
            index["op"] = 0x07
            index["length"] = 2 + 4 + 16 * T
            index["channel"] = ids
            index["size"] = 16 * T
            index["entries"][:, :, 1] = where[:, None] + np.arange(T, dtype=np.uint64)[None] * np.uint64(frame.size)
            self._indexes = {k: v for k, v in self._indexes.items() if k[0] == id(frame) and k[1] != T}
            self._indexes[key] = (index, ids, frame)   # the frame kept: its id stays its own
        index, ids, _ = self._indexes[key]
        return index, ids

    def close(self) -> None:
        """Write the summary and the footer; the file then has its final length."""
        if self._fd is None:
            return
        records = self._records
        b = self._Builder()
        records.DataEnd(data_section_crc=0).write(b)
        data_end = b.end()
        groups = [(opcode, data) for opcode, data in ((0x03, self._groups[0x03]), (0x04, self._groups[0x04]),
                                                      (0x0B, self._statistics()),
                                                      (0x08, b"".join(self._chunk_indexes))) if data]
        size = len(data_end) + sum(len(data) for _, data in groups) + 26 * len(groups) + 29 + 8
        _, at, body = self._layout(0, size)
        summary_start = at + 9 + body + len(data_end)
        parts, offsets, where = [], [], summary_start
        for opcode, data in groups:
            parts.append(data)
            offsets.append(_record(0x0E, struct.pack("<BQQ", opcode, where, len(data))))
            where += len(data)
        summary = b"".join(parts + offsets)
        footer_head = bytes([0x02]) + np.uint64(20).tobytes() + np.array([summary_start, where], "<u8").tobytes()
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        # the summary as records after the data (a scanning reader reads them as such), then the
        # footer that points to it, one write inside the page _layout kept the footer in
        footer_at = self._commit([], data_end + summary + self._tail()[13:]) + len(data_end) + len(summary)
        os.pwrite(self._fd, footer_head[9:] + np.uint32(crc).tobytes(), footer_at + 9)
        os.close(self._fd)
        self._fd = None

    def _statistics(self) -> bytes:
        """The Statistics record."""
        counts = np.zeros(len(self._channels), dtype=np.dtype([("channel", "<u2"), ("count", "<u8")]))
        counts["channel"] = [c.id for c in self._channels]
        counts["count"] = self._counts
        return _record(0x0B, struct.pack("<QHIIIIQQI", int(self._counts.sum()), len(self._schemas), len(self._channels),
                                         0, 0, len(self._chunk_indexes), self._start or 0, self._end or 0,
                                         counts.nbytes) + counts.tobytes())

    def abandon(self) -> None:
        """Close without a summary: the file stays as its last append left it."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class RecordWriter:
    """A run's channels and step layout, and an ``McapFile`` fed ``RunRecord``s of its steps.

    With ``compression="lz4"`` the steps are laid out as LZ4 blocks (``testbed.interop.lz4_steps``:
    no compressor runs; larger files than zstd's); otherwise a chunk's records are laid out, then
    compressed."""

    def __init__(self, path, scene: Scene, *, payload: bool, safety: bool, faults: bool, compression: str = "zstd",
                 level: int = 1):
        self.channel_list = channels(scene, payload=payload, safety=safety, faults=faults)
        self.frame = step_frame(scene, self.channel_list)
        self.blocks = Lz4Steps.of(self.frame, SAME_VALUES) if compression == "lz4" else None
        self.file = McapFile(path, self.channel_list, compression=compression, level=level)
        self.steps = 0

    def write(self, record: RunRecord) -> None:
        T = record.steps
        if T == 0:
            return
        values = slot_values(record, self.steps)
        t_ns = np.round(record.t * 1e9).astype(np.uint64)
        if self.blocks is not None:
            self.file.append(self.blocks.fill(values, T), t_ns, self.frame, self.blocks)
        else:   # a chunk at a time: its records stay in cache for the compressor
            per_chunk = max(1, CHUNK_BYTES // self.frame.size)
            for a in range(0, T, per_chunk):
                n = min(per_chunk, T - a)
                frames = self.frame.fill({key: value[a:a + n] for key, value in values.items()}, n)
                self.file.append(frames, t_ns[a:a + n], self.frame)
        self.steps += T

    def close(self) -> None:
        self.file.close()


def write_mcap(record: RunRecord, path: str | Path, *, compression: str = "zstd") -> Path:
    """``record`` as an MCAP file at ``path`` (written to ``path`` + ``.tmp`` and renamed)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    writer = RecordWriter(tmp, record.scene, payload=record.payload_pose is not None,
                          safety=record.safety_active is not None, faults=record.fault_active is not None,
                          compression=compression)
    try:
        writer.write(record)
        writer.close()
    except BaseException:
        writer.file.abandon()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    return path


def flush_steps(frame: cdr.Frame) -> int:
    """The steps of one append of ``McapRecorder``: as many as fill a chunk, at most ``MAX_FLUSH_STEPS``."""
    return int(np.clip(CHUNK_BYTES // frame.size, 1, MAX_FLUSH_STEPS))


class McapRecorder:
    """Observer writing ``run.mcap`` while the run goes (``recorder.mcap: true``).

    It follows the logger, which must come before it in the observers. The file is written by a
    process of its own (``testbed.interop.mcap_writer``), started in ``on_start``, which waits
    until the file is open. Every ``flush_steps`` steps (as many as fill one chunk of
    ``CHUNK_BYTES`` of records, at most ``MAX_FLUSH_STEPS``: 87 at 100 robots, 256 at 3), the
    loop's thread queues views of those rows in the logger's blocks (``Logger.arrays`` without
    the derived columns, ``views=True``: no copy) and a sender thread sends them down a pipe
    from where they lie (so the loop never waits on a full pipe); the writer lays them out as LZ4 blocks
    (``testbed.interop.lz4_steps``: no compressor runs) and appends them as one chunk, readable at
    once. ``on_end`` sends the rest and waits for the summary.

    A run killed with SIGKILL leaves ``run.mcap`` readable with every step of the writer's last
    append, a whole number of flushes: the writer finishes the rows it had read and writes the
    summary; if it is killed too, the file ends at that append without one (still valid). That
    may be ahead of the log's last checkpoint or behind it. The chunks fall on the same steps in
    every run, so a run's ``run.mcap`` is the same bytes each time. The recorder reads, never
    changes, what the loop computed: a run gives the same log with or without it.

    A write that fails (a full disk) stops the recording, not the run: ``error`` says why, the
    file keeps what its last append wrote.
    """

    def __init__(self, setup, directory: str | Path, logger, *, compression: str = "lz4", level: int = 1):
        _mcap()
        self.setup = setup
        self.path = Path(directory) / "run.mcap"
        self.logger = logger
        self.compression = compression
        self.level = level
        self.error: str | None = None
        self.steps = 0          # steps in the file (the writer's last append, known at the end)
        self.writer_cpu_s = 0.0  # the writer process's CPU time from the file's opening to its end
        self.flush_steps = 1
        self._handed = 0        # steps handed to the sender thread
        self._process: subprocess.Popen | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._sender: threading.Thread | None = None
        self._sender_failed = False

    @property
    def writer_pid(self) -> int | None:
        """The writer process's id while it runs (None before ``on_start`` and after the end)."""
        return self._process.pid if self._process is not None else None

    def on_start(self, sim) -> None:
        from multiprocessing.connection import Connection

        scene = Scene.of(self.setup)
        columns = self.logger.arrays(0, 0, derived=False)
        options = dict(payload="payload_pose" in columns, safety="safety_active" in columns,
                       faults="fault_active" in columns, compression=self.compression, level=self.level)
        frame = step_frame(scene, channels(scene, payload=options["payload"], safety=options["safety"],
                                           faults=options["faults"]))
        self.flush_steps = flush_steps(frame)
        data_read, data_write = os.pipe()
        reply_read, reply_write = os.pipe()
        if hasattr(fcntl, "F_SETPIPE_SZ"):   # Linux: a flush's rows fit, a send does not wait for the writer
            try:
                fcntl.fcntl(data_write, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
            except OSError:
                pass
        self._process = subprocess.Popen([sys.executable, "-m", "testbed.interop.mcap_writer", str(data_read),
                                          str(reply_write)], pass_fds=(data_read, reply_write))
        os.close(data_read)
        os.close(reply_write)
        self._data, self._replies = Connection(data_write, readable=False), Connection(reply_read, writable=False)
        edges, lengths = shape_edges(self.setup)
        self._send({"path": str(self.path.resolve()), "scene": scene, "edges": edges, "lengths": lengths,
                    "options": options})
        reply = self._reply()
        if reply is None or reply[0] != "ready":
            self.error = reply[1] if reply is not None else self.error
            self._stop()
            return
        self._sender = threading.Thread(target=self._send_all, name="mcap-sender", daemon=True)
        self._sender.start()

    def on_step(self, step) -> None:
        if self.logger.rows - self._handed >= self.flush_steps and self._process is not None:
            self._hand_over(self._handed + self.flush_steps)

    def on_end(self, sim, outcome) -> None:
        if self._process is None:
            return
        while self._handed < self.logger.rows and self._process is not None:
            self._hand_over(min(self.logger.rows, self._handed + self.flush_steps))
        if self._process is None:
            return
        self._queue.put(None)
        self._sender.join()
        if self._sender_failed:
            self._gone()
            return
        reply = self._reply()
        if reply is not None:   # the file is closed: the writer's own exit is not waited for
            _, self.steps, self.error, self.writer_cpu_s = reply
            self._stop(wait=False)
        self._stop()

    def _hand_over(self, stop: int) -> None:
        """The rows up to ``stop`` to the sender thread: views of the log's blocks, which the log
        never writes again (no copy here; a full pipe makes the sender wait, not the loop)."""
        if self._sender_failed:
            self._gone()
            return
        self._queue.put((stop, self.logger.arrays(self._handed, stop, derived=False, views=True)))
        self._handed = stop

    def _send(self, message) -> bool:
        try:
            send(self._data, message)
            return True
        except OSError:   # the writer is gone
            self._gone()
            return False

    def _send_all(self) -> None:
        """The sender thread: each queued message down the pipe, until None (sent too)."""
        while True:
            message = self._queue.get()
            try:
                send(self._data, message)
            except OSError:   # the writer is gone: the loop's thread says so
                self._sender_failed = True
                return
            if message is None:
                return

    def _reply(self):
        try:
            return self._replies.recv()
        except (EOFError, OSError):
            self._gone()
            return None

    def _gone(self) -> None:
        code = self._process.wait() if self._process is not None else None
        self.error = self.error or f"{self.path}: the writer process ended (exit code {code}) before the run"
        self._stop()

    def _stop(self, wait: bool = True) -> None:
        if self._process is None:
            return
        if self._sender is not None and self._sender.is_alive():   # it ends at None, or at once if the writer is gone
            self._queue.put(None)
            self._sender.join()
        self._data.close()
        self._replies.close()
        if wait:
            self._process.wait()
        else:   # reaped beside the run (an interpreter's exit takes tens of ms)
            threading.Thread(target=self._process.wait, name="mcap-writer-exit", daemon=True).start()
        self._process = None
