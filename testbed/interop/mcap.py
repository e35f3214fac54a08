"""A run as an MCAP file of ROS 2 messages (CDR), for Foxglove, ``ros2 bag`` and rosbags.

``write_mcap(record, path)`` writes a finished record (``formation-testbed export RUN_DIR --to
mcap``); ``McapRecorder`` writes ``run.mcap`` while the run goes (``recorder.mcap: true``). The
topics and types are ``testbed.interop.topics``'s; log time = publish time = header stamps = sim
time (ns from the run's start); one message per topic per control step.

The file is readable after every append, not only at its end: each append writes its chunk and
the chunk's message indexes and then, in the same ``pwrite``, a provisional end (DataEnd, a
footer without summary, the closing magic) that the next append writes over. A run killed
between two checkpoints leaves a file that rosbags and the mcap library read to its last
append by scanning (an MCAP without summary is still valid); ``close`` writes the summary
(schemas, channels, statistics, chunk indexes) that lets a reader seek.

Needs the ``[export]`` extra (the ``mcap`` library's record writers; zstd or lz4 for chunks).
The messages are laid out by ``testbed.interop.cdr`` (numpy fills all steps at once); no ROS
installation is needed.
"""

from __future__ import annotations

import os
import queue
import threading
import zlib
from pathlib import Path

import numpy as np

from testbed.interop import cdr, topics
from testbed.interop.msgdefs import definition
from testbed.interop.record import RunRecord, Scene, yaw_quaternion

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "formation-testbed"
CHUNK_BYTES = 4 << 20   # uncompressed bytes per chunk (at least one step)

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
    for i in range(scene.m):
        entries.append(dict(ns="robots", marker_id=i, kind="CYLINDER", pose_slot="marker.robot", scale=(2 * r, 2 * r, h),
                            color=ROBOT_COLOR))
    if payload:
        entries.append(dict(ns="payload", marker_id=0, kind="CUBE", pose_slot="marker.payload",
                            scale=tuple(scene.payload_size_m), color=PAYLOAD_COLOR))
    z = 0.5 * OBSTACLE_HEIGHT_M
    for k, (x, y, radius) in enumerate(scene.obstacles):
        entries.append(dict(ns="obstacles", marker_id=k, kind="CYLINDER", pose_value=(x, y, z, 0, 0, 0, 1),
                            scale=(2 * radius, 2 * radius, OBSTACLE_HEIGHT_M), color=OBSTACLE_COLOR))
    for k, (x, y, lx, ly, yaw) in enumerate(scene.boxes):
        entries.append(dict(ns="boxes", marker_id=k, kind="CUBE", pose_value=(x, y, z, *yaw_quaternion(yaw)),
                            scale=(lx, ly, OBSTACLE_HEIGHT_M), color=OBSTACLE_COLOR))
    path = np.column_stack([scene.path, np.full(len(scene.path), 0.005)])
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
            cdr.odometry(c, "payload", "payload.pose", "payload.twist", world)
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
                cdr.odometry(c, robot, "odom.pose", "odom.twist", world)
            elif kind == "reference":
                cdr.odometry(c, world, "reference.pose", "reference.twist", world)
            elif kind == "cmd_vel":
                cdr.twist(c, "cmd_vel")
            elif kind == "rho":
                cdr.vector3_stamped(c, "rho", world)
            else:
                raise ValueError(f"no message layout for {topic}")
        frame.add(cid, c, kind)
    return frame


def slot_values(record: RunRecord, first_step: int = 0) -> dict[str, np.ndarray]:
    """The values of every slot of ``step_frame`` for the record's steps (T leading)."""
    T, m = record.steps, record.scene.m
    t_ns = np.round(record.t * 1e9).astype(np.int64)
    stamp = np.column_stack([t_ns // 1_000_000_000, t_ns % 1_000_000_000]).astype(np.uint32)[:, None, :]
    zeros = np.zeros((T, m))
    pose = record.pose
    heading_q = yaw_quaternion(pose[:, :, 2])
    odom_pose = np.concatenate([pose[:, :, :2], zeros[..., None], heading_q], axis=2)
    marker_pose = odom_pose.copy()
    marker_pose[:, :, 2] = 0.5 * record.scene.robot_height_m
    ref_v = record.reference_velocity
    ref_heading = np.where(np.hypot(ref_v[..., 0], ref_v[..., 1]) > 0, np.arctan2(ref_v[..., 1], ref_v[..., 0]), 0.0)
    values = {
        "sequence": (first_step + np.arange(T, dtype=np.uint32))[:, None, None],
        "time": np.repeat(t_ns.astype(np.uint64)[:, None], 2, axis=1)[:, None, :],
        "stamp": stamp,
        "odom.pose": odom_pose,
        "odom.twist": np.stack([record.v, zeros, zeros, zeros, zeros, record.omega], axis=2),
        "reference.pose": np.concatenate([record.reference, zeros[..., None], yaw_quaternion(ref_heading)], axis=2),
        "reference.twist": np.concatenate([ref_v, np.zeros((T, m, 4))], axis=2),
        "cmd_vel": np.stack([record.v, zeros, zeros, zeros, zeros, record.omega], axis=2),
        "rho": np.stack([record.rho, zeros, zeros], axis=2),
        "marker.robot": marker_pose,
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
        self._chunk_indexes = []
        self._counts = np.zeros(len(channel_list), dtype=np.int64)
        self._start = self._end = None
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._offset = 0   # bytes written for good; the provisional end follows them
        b = self._Builder()
        records.Header(profile="ros2", library=LIBRARY).write(b)
        for record in (*self._schemas, *self._channels):
            record.write(b)
        self._commit([MAGIC + b.end()])

    def _tail(self) -> bytes:
        b = self._Builder()
        self._records.DataEnd(data_section_crc=0).write(b)
        self._records.Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
        return b.end() + MAGIC

    def _commit(self, parts: list, tail: bytes | None = None) -> None:
        """Write ``parts`` (bytes-like, in order) and after them the provisional end, in one
        pwritev (the file is never without an end the readers accept, except inside that call)."""
        buffers = [memoryview(part).cast("B") for part in parts] + [memoryview(self._tail() if tail is None else tail)]
        size = sum(len(b) for b in parts)
        total = size + len(buffers[-1])
        written = os.pwritev(self._fd, buffers, self._offset)
        if written < total:   # short write: the rest as one piece
            rest = b"".join(bytes(b) for b in buffers)[written:]
            while rest:
                n = os.pwrite(self._fd, rest, self._offset + written)
                written += n
                rest = rest[n:]
        self._offset += size

    def append(self, frames: np.ndarray, t_ns: np.ndarray, frame: cdr.Frame) -> None:
        """The steps ``frames`` ((T, frame.size) uint8 from ``Frame.fill``) logged at ``t_ns`` (T,),
        as chunks of at most ``CHUNK_BYTES`` with their message indexes."""
        per_chunk = max(1, CHUNK_BYTES // frame.size)
        parts, pending = [], 0
        for start in range(0, len(frames), per_chunk):
            for part in self._chunk(frames[start:start + per_chunk], t_ns[start:start + per_chunk], frame, pending):
                parts.append(part)
                pending += len(part)
        if parts:
            self._commit(parts)

    def _chunk(self, frames: np.ndarray, t_ns: np.ndarray, frame: cdr.Frame, pending: int) -> tuple[bytes, ...]:
        """The chunk record of ``frames`` and its message indexes, as pieces to write in order."""
        T = len(frames)
        raw = np.ascontiguousarray(frames).reshape(-1).data
        packed = self._compress(raw)
        start, end = int(t_ns[0]), int(t_ns[-1])
        compression = self._compression.encode()
        body = (np.array([start, end, len(raw)], "<u8").tobytes() + np.uint32(0).tobytes()
                + np.uint32(len(compression)).tobytes() + compression + np.uint64(len(packed)).tobytes())
        head = bytes([0x06]) + np.uint64(len(body) + len(packed)).tobytes() + body
        chunk_length = len(head) + len(packed)
        chunk_start = self._offset + pending
        # message indexes: every channel has one message per step, at the same place in each frame
        ids = np.array(list(frame.offsets), dtype=np.uint16)
        where = np.array(list(frame.offsets.values()), dtype=np.uint64)
        index = np.zeros(len(ids), dtype=np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"),
                                                  ("size", "<u4"), ("entries", "<u8", (T, 2))]))
        index["op"] = 0x07
        index["length"] = 2 + 4 + 16 * T
        index["channel"] = ids
        index["size"] = 16 * T
        index["entries"][:, :, 0] = t_ns.astype(np.uint64)
        index["entries"][:, :, 1] = where[:, None] + np.arange(T, dtype=np.uint64)[None] * np.uint64(frame.size)
        indexes = index.tobytes()
        record_size = index.dtype.itemsize
        index_start = chunk_start + chunk_length
        self._chunk_indexes.append(self._records.ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start, chunk_length=chunk_length,
            message_index_offsets={int(c): index_start + k * record_size for k, c in enumerate(ids)},
            message_index_length=len(indexes), compression=self._compression, compressed_size=len(packed),
            uncompressed_size=len(raw)))
        self._counts += T
        self._start = start if self._start is None else self._start
        self._end = end
        return head, packed, indexes

    def close(self) -> None:
        """Write the summary and the footer; the file then has its final length."""
        if self._fd is None:
            return
        records = self._records
        b = self._Builder()
        records.DataEnd(data_section_crc=0).write(b)
        data_end = b.end()
        summary_start = self._offset + len(data_end)
        s = self._Builder()
        offsets = []
        groups = ((0x03, self._schemas), (0x04, self._channels), (0x0B, [self._statistics()]),
                  (0x08, self._chunk_indexes))
        for opcode, group in groups:
            begin = s.count
            for record in group:
                record.write(s)
            if group:
                offsets.append(records.SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                                     group_length=s.count - begin))
        summary_offset_start = summary_start + s.count
        for record in offsets:
            record.write(s)
        summary = s.end()
        footer_head = bytes([0x02]) + np.uint64(20).tobytes() + np.array([summary_start, summary_offset_start],
                                                                          "<u8").tobytes()
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._commit([data_end, summary], footer_head + np.uint32(crc).tobytes() + MAGIC)
        os.ftruncate(self._fd, self._offset + 20 + 9 + 8)
        os.close(self._fd)
        self._fd = None

    def _statistics(self):
        return self._records.Statistics(
            message_count=int(self._counts.sum()), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0, metadata_count=0,
            chunk_count=len(self._chunk_indexes), message_start_time=self._start or 0,
            message_end_time=self._end or 0,
            channel_message_counts={c.id: int(n) for c, n in zip(self._channels, self._counts)})

    def abandon(self) -> None:
        """Close without a summary: the file stays as its last append left it."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class RecordWriter:
    """A run's channels and step layout, and an ``McapFile`` fed ``RunRecord``s of its steps."""

    def __init__(self, path, scene: Scene, *, payload: bool, safety: bool, faults: bool, compression: str = "zstd",
                 level: int = 1):
        self.channel_list = channels(scene, payload=payload, safety=safety, faults=faults)
        self.frame = step_frame(scene, self.channel_list)
        self.file = McapFile(path, self.channel_list, compression=compression, level=level)
        self.steps = 0

    def write(self, record: RunRecord) -> None:
        if record.steps == 0:
            return
        frames = self.frame.fill(slot_values(record, self.steps), record.steps)
        self.file.append(frames, np.round(record.t * 1e9).astype(np.uint64), self.frame)
        self.steps += record.steps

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


class McapRecorder:
    """Observer writing ``run.mcap`` while the run goes (``recorder.mcap: true``).

    It follows the logger, which must come before it in the observers: whenever the logger has
    written a checkpoint (``Logger.saved_rows`` grew), the rows since the last hand-over (the
    chunk's own rows, ``Logger.last_checkpoint``, else ``Logger.arrays``) go to a writer thread that
    lays them out, compresses them (zstd) and appends them to the file, in order. The loop's thread
    only hands the rows over; the work runs beside it (its CPU time is not gone: docs/logs.md gives
    both figures). ``on_end`` hands over the rest, waits for the thread and writes the summary. A
    killed run leaves ``run.mcap`` readable up to the last append the thread finished: the log's
    last checkpoint, or an earlier one while the thread is still at work on the rows handed over. It
    reads, never changes, what the loop computed: a run gives the same log with or without it.

    A write that fails (a full disk) stops the recording, not the run: ``error`` says why, the
    file keeps what its last append wrote.
    """

    def __init__(self, setup, directory: str | Path, logger, *, compression: str = "zstd", level: int = 1):
        _mcap()
        self.setup = setup
        self.path = Path(directory) / "run.mcap"
        self.logger = logger
        self.compression = compression
        self.level = level
        self.error: str | None = None
        self.steps = 0          # steps in the file (the thread's last append)
        self._handed = 0        # steps handed to the thread
        self._writer = None
        self._previous = None
        self._queue: queue.SimpleQueue | None = None
        self._thread: threading.Thread | None = None

    def on_start(self, sim) -> None:
        self.scene = Scene.of(self.setup)
        columns = self.logger.arrays(0, 0)
        try:
            self._writer = RecordWriter(self.path, self.scene, payload="payload_pose" in columns,
                                        safety="safety_active" in columns, faults="fault_active" in columns,
                                        compression=self.compression, level=self.level)
        except OSError as exc:
            self._failed(exc)
            return
        self._queue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._work, name="mcap-recorder", daemon=True)
        self._thread.start()

    def on_step(self, step) -> None:
        if self.logger.saved_rows > self._handed and self._thread is not None:
            self._hand_over(self.logger.saved_rows)

    def on_end(self, sim, outcome) -> None:
        if self._thread is None:
            return
        self._hand_over(self.logger.rows)
        self._queue.put(None)
        self._thread.join()
        self._thread = None
        if self._writer is not None:
            try:
                self._writer.close()
            except OSError as exc:
                self._failed(exc)

    def _hand_over(self, stop: int) -> None:
        last = self.logger.last_checkpoint   # the chunk just written: its rows, not computed again
        if last is not None and last[0] == self._handed and len(last[1].get("t", ())) == stop - self._handed:
            rows = last[1]
        else:
            rows = self.logger.arrays(self._handed, stop)
        self._queue.put((stop, rows))
        self._handed = stop

    def _work(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._writer is None:   # failed: the rest is dropped
                continue
            stop, rows = item
            try:
                self._writer.write(RunRecord.of(rows, self.scene, self._previous))
            except OSError as exc:
                self._failed(exc)
                continue
            except Exception as exc:   # a bug must not pass silently: the recording stops, saying why
                self._failed(exc)
                continue
            if stop > self.steps:
                self._previous = {key: rows[key][-1] for key in ("reference", "payload_pose") if key in rows}
            self.steps = stop

    def _failed(self, exc: Exception) -> None:
        what = exc.strerror if isinstance(exc, OSError) and exc.strerror else f"{type(exc).__name__}: {exc}"
        self.error = f"{self.path}: {what} (kept up to step {self.steps})"
        if self._writer is not None:
            self._writer.file.abandon()
        self._writer = None
