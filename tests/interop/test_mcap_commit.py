"""A writer killed inside an append or the summary leaves an MCAP that readers open with every
step of its appends before that one: the new bytes are never where a reader looks before all of
them are written (``McapFile._commit``).

A kill is simulated at every write of an append and of the close: the write is cut where a
killed process can cut it (the Linux page cache copies a write a page at a time and a kill stops
it between pages: nothing, one page or several of a long write; all or nothing of one that
stays inside a page), and the writer stops there. Read then with rosbags and with the mcap
library, the file holds exactly the steps of the earlier appends (all of them when the kill
comes in the close)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from testbed.interop import mcap
from testbed.interop.mcap import PAGE, RecordWriter
from testbed.interop.record import RunRecord, load_run
from testbed.log import load_log
from tests.interop.bags import read_mcap

pytestmark = pytest.mark.slow

APPENDS = 3


class Killed(BaseException):
    """The writer process died here."""


class CutWrites:
    """``os`` for testbed.interop.mcap, but its ``cut``-th write (from 1) is cut after ``pages``
    page boundaries of the file and the writer dies there; earlier writes are whole."""

    def __init__(self, cut: int, pages: int):
        self.cut, self.pages, self.calls, self.cuts = cut, pages, 0, []

    def __getattr__(self, name):
        return getattr(os, name)

    def pwrite(self, fd, data, offset):
        return self.pwritev(fd, [data], offset)

    def pwritev(self, fd, buffers, offset):
        self.calls += 1
        data = b"".join(bytes(memoryview(b).cast("B")) for b in buffers)
        if self.calls != self.cut:
            return os.pwrite(fd, data, offset)
        boundaries = [b - offset for b in range((offset // PAGE + 1) * PAGE, offset + len(data), PAGE)]
        keep = ([0] + boundaries)[min(self.pages, len(boundaries))]
        self.cuts.append((len(data), keep))
        os.pwrite(fd, data[:keep], offset)
        raise Killed


@pytest.fixture(scope="module")
def pieces(scene_run):
    """The scene run's record in APPENDS pieces (as the live recorder's flushes hand them over)."""
    record = load_run(scene_run.directory)
    log = load_log(scene_run.directory / "log.npz")
    bounds = np.linspace(0, len(log["t"]), APPENDS + 1).astype(int)
    out, previous = [], None
    for a, b in zip(bounds[:-1], bounds[1:]):
        rows = {key: value[a:b] for key, value in log.items() if key in ("t", "s0", "leader", "pose", "reference",
                                                                         "rho", "v", "omega", "formation_value",
                                                                         "shape_error", "safety_correction",
                                                                         "safety_active", "fault_active")}
        out.append(RunRecord.of(rows, record.scene, previous))
        previous = {"reference": rows["reference"][-1]}
    return out


def _writer(path, record: RunRecord) -> RecordWriter:
    return RecordWriter(path, record.scene, payload=False, safety=record.safety_active is not None,
                        faults=record.fault_active is not None, compression="lz4")


def _steps(path) -> tuple[set, int, bool]:
    """The message counts per topic rosbags finds; the /clock messages the mcap library reads, and
    whether its reader ended at a footer (not with EndOfFile)."""
    from mcap.exceptions import EndOfFile
    from mcap.reader import make_reader

    _, counts = read_mcap(path, only=())
    clock, clean = 0, True
    with open(path, "rb") as f:
        try:
            for _ in make_reader(f).iter_messages(topics=["/clock"], log_time_order=False):
                clock += 1
        except EndOfFile:
            clean = False
    return set(counts.values()), clock, clean


def _write_all(path, pieces, os_module) -> list[int]:
    """Write ``pieces`` and close, through ``os_module``: the writes made after the file's opening
    and after each append."""
    original = mcap.os
    mcap.os = os_module
    try:
        writer = _writer(path, pieces[0])
        marks = [os_module.calls]
        for piece in pieces:
            writer.write(piece)
            marks.append(os_module.calls)
        writer.close()
        marks.append(os_module.calls)
    finally:
        mcap.os = original
    return marks


@pytest.mark.parametrize("closing", [False, True], ids=["append", "close"])
def test_a_writer_killed_inside_a_write_leaves_the_steps_of_its_earlier_appends(pieces, tmp_path, closing):
    marks = _write_all(tmp_path / "whole.mcap", pieces, CutWrites(cut=0, pages=0))
    first, last = (marks[-2], marks[-1]) if closing else (marks[-3], marks[-2])   # the writes of the last append or of the close
    assert last - first >= 3
    expected = sum(p.steps for p in pieces) if closing else sum(p.steps for p in pieces[:-1])
    cases = 0
    for k in range(first + 1, last + 1):
        for pages in (0, 1, 3):
            path = tmp_path / f"cut_{k}_{pages}.mcap"
            cut = CutWrites(cut=k, pages=pages)
            with pytest.raises(Killed):
                _write_all(path, pieces, cut)
            (written, kept), = cut.cuts
            if pages and kept == 0:
                continue   # a write inside one page: whole or nothing (whole: the next write's case)
            cases += 1
            # between the first two writes of a commit (PAD's length set, the new end not yet
            # written: two calls in a row) the mcap library's reader ends with EndOfFile after the
            # last message; rosbags reads that file as any other
            clean = not (k == first + 2 and kept == 0)
            assert _steps(path) == ({expected}, expected, clean), (k, pages, written, kept)
    assert cases > last - first   # a long write was cut after a page too
