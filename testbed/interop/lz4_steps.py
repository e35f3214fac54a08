"""A control step's MCAP records as an LZ4 block parsed once, so that live chunks cost no compressor.

Every step's records (``cdr.Frame``) are the template's bytes but for the slots. An LZ4 block is a
list of sequences: literal bytes, then a copy of ``length`` bytes of the output ``offset`` bytes
back. Which bytes can be copies and from where depends only on which bytes are equal, and for a
step that is known from the template alone: two bytes outside the slots are equal if the
template's are; the same byte of two messages' ``SHARED`` slots (sequence, log time, stamp: one
value per step) is equal; any other slot byte equals nothing. So a step is parsed once, at start,
on those keys (greedily, the longest of three candidate copies at each byte: ``parse``), and its block is then a template of
its own: fixed bytes (tokens, offsets, literal template bytes) and, where the literal slot bytes
go, slots. ``Lz4Steps.fill`` writes the blocks of many steps with one numpy assignment per run of
slots, like ``Frame.fill``; a chunk is an LZ4 frame of independent blocks, one per step, which any
LZ4 frame decoder reads (``lz4.frame``, rosbags, Foxglove).

A step's block copies only from inside the step (LZ4 reaches 64 KiB back; a step at 100 robots is
200 kB), so it compresses less than zstd, which also finds the previous step: the price of
costing the writer no compressor. At 100 robots a step's block is about an eighth of its bytes (23.1 of 191 kB).
"""

from __future__ import annotations

import struct

import numpy as np

from testbed.interop.cdr import Frame

SHARED = ("sequence", "time", "stamp")   # slots that hold one value per step, in every message
MAX_BLOCK = 4 << 20                        # LZ4 frame block maximum (BD 0x70)
MAX_OFFSET = 0xFFFF
MIN_MATCH = 4
END_LITERALS = 12                          # LZ4: the last match starts ≥ 12 bytes before the end
SLAB_BYTES = 1 << 20                       # steps filled together: within a core's L2 cache
# frame header: magic, FLG 0x60 (version 1, independent blocks, no checksums, no size), BD 0x70
# (4 MiB blocks), HC 0x73 (second byte of xxh32(FLG BD, seed 0)); the end mark after the blocks
FRAME_HEADER = bytes.fromhex("04224d18607073")
END_MARK = bytes(4)


def _length(n: int) -> bytes:
    """LZ4's extra length bytes for a nibble that overflowed (n = value - 15 ≥ 0)."""
    return b"\xff" * (n // 255) + bytes([n % 255])


def parse(keys: list, analog: np.ndarray | None = None) -> tuple[list[tuple[int, int, int, int]], int]:
    """LZ4 parse of ``keys`` (one hashable per byte; equal keys: equal bytes in every step): (literal
    start, literal end = match start, offset, match length) per sequence, and the start of the
    trailing literals (at least ``END_LITERALS`` of them).

    At each byte the longest of three candidate matches is taken: the last place its four keys
    were seen (LZ4's own fast parser takes only this one), the last match's offset again, and
    ``analog[p]``, the same byte of the previous record of its kind (-1: none). The last place
    alone breaks a record's long copy wherever a run of zeros or a repeated pattern was seen
    nearer, and every break costs a sequence (a token and an offset, 3 bytes); the record before
    covers a record's fixed bytes in one copy from one slot to the next."""
    n = len(keys)
    limit = n - END_LITERALS
    table: dict = {}
    sequences, anchor, p, last = [], 0, 0, 0
    while p + MIN_MATCH <= limit:
        gram = (keys[p], keys[p + 1], keys[p + 2], keys[p + 3])
        seen = table.get(gram)
        table[gram] = p
        best, length = -1, 0
        for q in (seen, p - last if last else None, int(analog[p]) if analog is not None else None):
            if q is None or q < 0 or q >= p or p - q > MAX_OFFSET or q == best:
                continue
            k = 0
            while p + k < limit and keys[p + k] == keys[q + k]:
                k += 1
            if k > length:
                best, length = q, k
        if length < MIN_MATCH:
            p += 1
            continue
        last = p - best
        sequences.append((anchor, p, last, length))
        for r in range(p + 1, min(p + length, limit - MIN_MATCH + 1)):   # later matches may copy from here
            table[(keys[r], keys[r + 1], keys[r + 2], keys[r + 3])] = r
        p += length
        anchor = p
    return sequences, anchor


class Lz4Steps:
    """The LZ4 blocks of ``frame``'s steps: ``size`` bytes a step (the block's 4-byte size and the
    block), ``fill(values, steps)`` → (steps, size) uint8, ``chunk(blocks)`` → the LZ4 frame of
    those steps' records. ``Lz4Steps.of(frame)`` is None when a step does not fit one block."""

    def __init__(self, frame: Frame, same: dict[str, str] | None = None):
        self.same = dict(same or {})   # slot name → the slot whose instance k always holds its instance k's value
        template = bytes(frame.template)
        n = len(template)
        keys: list = list(template)
        owner = np.full((n, 3), -1, dtype=np.int64)   # per byte in a slot: name index, instance, byte
        names: dict[str, tuple[np.dtype, int]] = {}
        first: dict[str, int] = {}
        unique = 256 + 1024
        named: dict[tuple[str, int, int], int] = {}   # (name, instance, byte) → key
        ordered = sorted(frame.slots.items(), key=lambda item: item[0][1] in self.same)   # the originals first
        for (kind, name), offsets in ordered:
            dtype, count = frame.kinds[(kind, name)]
            width = dtype.itemsize * count
            if names.setdefault(name, (dtype, count)) != (dtype, count):
                raise ValueError(f"slot {name}: {dtype}×{count} and {names[name]}")
            index = list(names).index(name)
            base = first.get(name, 0)
            first[name] = base + len(offsets)
            for k, offset in enumerate(offsets):
                owner[offset:offset + width] = np.column_stack([np.full(width, index), np.full(width, base + k),
                                                                np.arange(width)])
                if name in SHARED:
                    keys[offset:offset + width] = [256 + 64 * SHARED.index(name) + b for b in range(width)]
                elif name in self.same:   # equal to the original's bytes: copies of them where they are near
                    keys[offset:offset + width] = [named[(self.same[name], base + k, b)] for b in range(width)]
                else:
                    keys[offset:offset + width] = range(unique, unique + width)
                    for b in range(width):
                        named[(name, base + k, b)] = unique + b
                    unique += width
        # template bytes that differ between records of one kind and size (channel ids, robot
        # names) are literal in all of them: every record of the group then parses alike, and
        # each slot's literals lie at one distance from record to record (fewer, longer runs)
        groups: dict[tuple[str, int], list[int]] = {}
        for start, length, kind in frame.records:
            groups.setdefault((kind, length), []).append(start)
        raw = np.frombuffer(template, dtype=np.uint8)
        for (_, length), starts in groups.items():
            if len(starts) < 2:
                continue
            records = np.stack([raw[a:a + length] for a in starts])
            varying = np.flatnonzero((records != records[0]).any(axis=0) & (owner[starts[0]:starts[0] + length, 0] < 0))
            for a in starts:
                for b in a + varying:
                    keys[b] = unique
                    unique += 1
        self.names = names
        self.instances = first
        analog = np.full(n, -1, dtype=np.int64)   # the same byte of the previous record of its kind and size
        for (_, length), starts in groups.items():
            for before, a in zip(starts, starts[1:]):
                analog[a:a + length] = np.arange(before, before + length)
        sequences, tail = parse(keys, analog)
        block = bytearray()
        literal_at = np.full(n, -1, dtype=np.int64)   # where each literal byte of the step sits in the block

        def literals(a: int, b: int) -> None:
            literal_at[a:b] = 4 + len(block) + np.arange(b - a)
            block.extend(template[a:b])

        for a, b, offset, length in sequences:
            lit, match = b - a, length - MIN_MATCH
            block.append((min(lit, 15) << 4) | min(match, 15))
            if lit >= 15:
                block += _length(lit - 15)
            literals(a, b)
            block += struct.pack("<H", offset)
            if match >= 15:
                block += _length(match - 15)
        lit = n - tail
        block.append(min(lit, 15) << 4)
        if lit >= 15:
            block += _length(lit - 15)
        literals(tail, n)
        self.block_bytes = len(block)
        self.template = np.frombuffer(struct.pack("<I", len(block)) + bytes(block), dtype=np.uint8)
        self.size = len(self.template)
        self.runs = self._plan(owner, literal_at)
        self._buffer = np.empty((0, self.size), dtype=np.uint8)
        self._targets: dict[int, list[np.ndarray]] = {}

    @classmethod
    def of(cls, frame: Frame, same: dict[str, str] | None = None) -> "Lz4Steps | None":
        if frame.size > MAX_BLOCK or frame.size <= 2 * END_LITERALS:
            return None
        steps = cls(frame, same)
        return steps if steps.block_bytes <= MAX_BLOCK else None

    def _plan(self, owner: np.ndarray, literal_at: np.ndarray) -> list[tuple]:
        """(name, first instance, instances, first byte, bytes, block offset, distance) per run of
        literal slot bytes: the same bytes of consecutive instances at equal distances."""
        mine = (owner[:, 0] >= 0) & (literal_at >= 0)
        where = np.flatnonzero(mine)
        if not len(where):
            return []
        # segments: consecutive step bytes of one instance whose block bytes are consecutive too
        o, c = owner[where], literal_at[where]
        cut = np.ones(len(where), dtype=bool)
        cut[1:] = ((o[1:, 0] != o[:-1, 0]) | (o[1:, 1] != o[:-1, 1]) | (o[1:, 2] != o[:-1, 2] + 1)
                   | (c[1:] != c[:-1] + 1))
        starts = np.flatnonzero(cut)
        ends = np.append(starts[1:], len(where))
        segments = sorted((int(o[s, 0]), int(o[s, 2]), int(e - s), int(o[s, 1]), int(c[s]))
                          for s, e in zip(starts, ends))   # (name, first byte, bytes, instance, block offset)
        runs, names = [], list(self.names)
        k = 0
        while k < len(segments):
            name, lo, width, instance, at = segments[k]
            j, distance = k + 1, 0
            while j < len(segments):
                nxt = segments[j]
                if nxt[:3] != (name, lo, width) or nxt[3] != segments[j - 1][3] + 1:
                    break
                d = nxt[4] - segments[j - 1][4]
                if j == k + 1:
                    distance = d
                elif d != distance:
                    break
                j += 1
            runs.append((names[name], instance, j - k, lo, width, at, distance or width))
            k = j
        return runs

    def fill(self, values: dict[str, np.ndarray], steps: int) -> np.ndarray:
        """(steps, size) uint8: each step's block with its size; valid until the next call.

        The runs are written a slab of steps at a time, a slab small enough to stay in the
        core's cache while every run writes its bytes into it."""
        if len(self._buffer) < steps:
            self._buffer = np.empty((steps, self.size), dtype=np.uint8)
            self._buffer[:] = self.template
            self._targets = {}
        slab = max(1, SLAB_BYTES // self.size)
        if steps not in self._targets:   # per slab, a view per run: each slot's bytes as one (void) item
            self._targets[steps] = [
                (a, min(steps, a + slab), [np.ndarray((min(steps, a + slab) - a, n), dtype=np.dtype((np.void, width)),
                                                      buffer=self._buffer, offset=a * self.size + at,
                                                      strides=(self.size, distance))
                                           for _, _, n, _, width, at, distance in self.runs])
                for a in range(0, steps, slab)]
        as_bytes = {}
        used = {run[0] for run in self.runs}
        for name, (dtype, count) in self.names.items():
            if name in self.same and values[name] is not values[self.same[name]]:
                raise ValueError(f"slot {name}: laid out as copies of {self.same[name]}, given other values")
            if name not in used:
                continue
            value = np.asarray(values[name])
            instances = value.shape[1] if value.ndim == 3 else 1
            if instances > 1 and name in SHARED:
                raise ValueError(f"slot {name}: one value a step for all messages, got {instances}")
            value = np.broadcast_to(value, (steps, instances, count))
            if value.dtype != dtype or value.strides[-1] != dtype.itemsize:
                value = np.ascontiguousarray(value, dtype=dtype)
            as_bytes[name] = value.view(np.uint8)   # each slot's bytes in a row: views of strided values too
        sources = []
        for name, instance, n, lo, width, _, _ in self.runs:
            value = as_bytes[name]
            source = value[:, instance:instance + n] if value.shape[1] > 1 else value
            sources.append(source[:, :, lo:lo + width].view(np.dtype((np.void, width)))[:, :, 0])
        for a, b, targets in self._targets[steps]:
            for target, source in zip(targets, sources):
                target[...] = source[a:b]
        return self._buffer[:steps]

    @staticmethod
    def chunk(blocks: np.ndarray) -> list:
        """The LZ4 frame of steps ``blocks`` (rows of ``fill``'s result), as pieces to write in order."""
        return [FRAME_HEADER, np.ascontiguousarray(blocks).reshape(-1), END_MARK]
