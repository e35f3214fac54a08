"""recorder.mcap: true writes run.mcap while the run goes, as an observer: the log is unchanged, and
a run killed with SIGKILL leaves a file rosbags opens with every step up to its last append."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from testbed.interop import topics
from testbed.log import load_log
from tests.interop.bags import read_mcap
from tests.interop.conftest import make_run

pytestmark = pytest.mark.slow


def _raw(path) -> dict:
    """{topic: [(log time, message bytes), ...]} as rosbags reads them."""
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([Path(path)]) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, bytes(raw)))
    return out


def test_a_run_with_the_recorder_logs_exactly_what_a_run_without_it_logs(scene_run, tmp_path):
    plain = make_run(tmp_path / "plain")
    assert not (plain.directory / "run.mcap").exists()
    with np.load(scene_run.directory / "log.npz") as a, np.load(plain.directory / "log.npz") as b:
        assert a.files == b.files
        for key in a.files:
            assert a[key].tobytes() == b[key].tobytes(), key
    assert scene_run.metrics["mcap"] == {"file": "run.mcap", "steps": len(plain.log["t"]), "error": None}


def test_the_live_file_holds_the_messages_an_export_of_the_log_writes(scene_run, tmp_path):
    """Appended at checkpoints (lz4 chunks) or written at once from log.npz (zstd): the same bytes."""
    from testbed.interop.mcap import write_mcap
    from testbed.interop.record import load_run

    exported = write_mcap(load_run(scene_run.directory), tmp_path / "run.mcap")
    assert _raw(scene_run.directory / "run.mcap") == _raw(exported)


def test_appends_at_every_checkpoint_give_the_same_messages(tmp_path):
    """A checkpoint every control step (every wall second 0): many small chunks, the same file content."""
    often = make_run(tmp_path / "often", overrides={"recorder.mcap": True, "duration": 1.5}, checkpoint_s=0.0)
    once = make_run(tmp_path / "once", overrides={"recorder.mcap": True, "duration": 1.5}, checkpoint_s=1e9)
    assert _raw(often.directory / "run.mcap") == _raw(once.directory / "run.mcap")
    assert len(_raw(once.directory / "run.mcap")[topics.CLOCK]) == len(once.log["t"])


def _chunk_rows(parts: Path) -> list[int]:
    """Rows in the log's chunks, cumulated: the step counts a checkpoint can leave."""
    rows, total = [0], 0
    for part in sorted(parts.glob("*.npz")):
        with np.load(part) as data:
            total += len(data["t"])
        rows.append(total)
    return rows


def test_a_killed_run_leaves_an_mcap_rosbags_reads_up_to_its_last_append(tmp_path):
    out = tmp_path / "killed"
    # a path too long to finish before the kill
    command = [sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic", "--no-video",
               "--quiet", "--set", "recorder.mcap=true", "--set", "duration=100000", "--set",
               "path.points=[[0, 0], [10000, 0]]", "--checkpoint", "0.2", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    parts = out / "log.parts"
    try:
        deadline = time.monotonic() + 120
        while len(list(parts.glob("*.npz"))) < 3 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        assert process.poll() is None, process.stderr.read().decode()
        assert len(list(parts.glob("*.npz"))) >= 3, "no checkpoints written in time"
        time.sleep(0.13)   # somewhere between two checkpoints
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert not (out / "log.npz").exists() and (out / "run.mcap").exists()
    log = load_log(out / "log.npz")   # the chunks
    m = log["pose"].shape[1]
    messages, counts = read_mcap(out / "run.mcap", only={topics.CLOCK, *(topics.odom(i) for i in range(m))})
    steps = counts[topics.CLOCK]
    # the writer thread's last append: the log's last checkpoint, or an earlier one while the thread was
    # still at work on the rows handed over (on a loaded machine it may wait its turn for a core)
    assert steps > 0 and steps in _chunk_rows(parts)[-3:]
    assert set(counts.values()) == {steps}
    stamps = [t for t, _ in messages[topics.CLOCK]]
    assert stamps == list(np.round(log["t"][:steps] * 1e9).astype(int))
    for i in range(m):
        xy = np.array([[o.pose.pose.position.x, o.pose.pose.position.y] for _, o in messages[topics.odom(i)]])
        assert np.abs(xy - log["pose"][:steps, i, :2]).max() <= 1e-9

    # and the killed run exports from its chunks: every checkpointed row
    from testbed.cli import main

    assert main(["export", str(out), "--to", "mcap", "--force"]) == 0
    _, counts = read_mcap(out / "run.mcap", only=())
    assert set(counts.values()) == {len(log["t"])}


def test_a_failed_write_stops_the_recording_not_the_run(tmp_path, monkeypatch):
    """The disk fills after the first append: the run ends as it would, metrics say what happened,
    run.mcap keeps that first append and rosbags reads it."""
    import errno

    real, calls = os.pwritev, []

    def pwritev(fd, buffers, offset):
        calls.append(offset)
        if len(calls) > 2:   # the header, then one append
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, buffers, offset)

    monkeypatch.setattr(os, "pwritev", pwritev)
    result = make_run(tmp_path / "full", overrides={"recorder.mcap": True, "duration": 1.5}, checkpoint_s=0.0)
    report = result.metrics["mcap"]
    steps = len(result.log["t"])
    assert result.outcome.reason == "duration" and result.outcome.steps == steps
    assert "No space left on device" in report["error"] and 0 < report["steps"] < steps
    _, counts = read_mcap(result.directory / "run.mcap", only=())
    assert set(counts.values()) == {report["steps"]}
