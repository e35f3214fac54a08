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
from testbed.scenario import load_scenario
from tests.interop.bags import read_mcap
from tests.interop.conftest import SCENE, make_run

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
    """Appended as the run goes (LZ4 blocks laid out once, testbed.interop.lz4_steps) or written at once
    from log.npz (zstd chunks): the same messages, byte for byte."""
    from testbed.interop.mcap import write_mcap
    from testbed.interop.record import load_run

    exported = write_mcap(load_run(scene_run.directory), tmp_path / "run.mcap")
    assert _raw(scene_run.directory / "run.mcap") == _raw(exported)


def test_the_file_is_the_same_bytes_whenever_the_log_checkpoints(tmp_path, monkeypatch):
    """The recorder appends on steps, not on the log's wall-clock checkpoints: a run checkpointing
    every step and one never checkpointing write the same file, byte for byte (here an append
    every 5 steps)."""
    from testbed.interop import mcap

    monkeypatch.setattr(mcap, "CHUNK_BYTES", 5 * mcap.CHUNK_BYTES // flush_steps(load_scenario(
        "carry_triangle", {**SCENE, "recorder.mcap": True})))
    often = make_run(tmp_path / "often", overrides={"recorder.mcap": True, "duration": 1.5}, checkpoint_s=0.0)
    once = make_run(tmp_path / "once", overrides={"recorder.mcap": True, "duration": 1.5}, checkpoint_s=1e9)
    assert (often.directory / "run.mcap").read_bytes() == (once.directory / "run.mcap").read_bytes()
    assert len(_raw(once.directory / "run.mcap")[topics.CLOCK]) == len(once.log["t"])


KILLED = {"backend": "kinematic", "recorder.video": False, "path.points": [[0, 0], [10000, 0]]}


def flush_steps(scenario) -> int:
    """The steps of one append of the live recorder (testbed.interop.mcap.flush_steps)."""
    from testbed import build
    from testbed.interop import mcap
    from testbed.interop.record import Scene

    scene = Scene.of(build.prepare(scenario))
    options = dict(payload=False, safety=scenario.safety.type != "none", faults=bool(scenario.faults))
    return mcap.flush_steps(mcap.step_frame(scene, mcap.channels(scene, **options)))


def _cli_run(out, *settings, **popen) -> subprocess.Popen:
    command = [sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic", "--no-video",
               "--quiet", "--set", "recorder.mcap=true", *[a for s in settings for a in ("--set", s)], "--out", str(out)]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **popen)


def _wait_for_an_append(path, deadline: float, running) -> bool:
    """Until the live ``run.mcap`` has grown past the size it had when first seen (its header and
    channels, written when the writer opens it; each append adds a chunk): True once it has."""
    first = None
    while time.monotonic() < deadline and running():
        size = path.stat().st_size if path.exists() else 0
        if size and first is None:
            first = size
        elif first is not None and size > first:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("kill", ["run", "group"])
def test_a_killed_run_leaves_an_mcap_rosbags_reads_with_every_step_up_to_its_last_flush(tmp_path, kill):
    """SIGKILL to the run's process (its writer finishes the rows it read and writes the summary)
    or to its whole process group (the writer too: the file ends at its last append, even when
    the kill lands inside one: tests/interop/test_mcap_commit.py); ``export --to mcap --force``
    also rebuilds the file from the log's chunks."""
    from testbed.runner import run

    out = tmp_path / "killed"
    # a path too long to finish before the kill
    command = [sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic", "--no-video",
               "--quiet", "--set", "recorder.mcap=true", "--set", "duration=100000", "--set",
               "path.points=[[0, 0], [10000, 0]]", "--checkpoint", "0.2", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    parts = out / "log.parts"
    try:
        deadline = time.monotonic() + 120
        while len(list(parts.glob("*.npz"))) < 3 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        assert process.poll() is None, process.stderr.read().decode()
        assert len(list(parts.glob("*.npz"))) >= 3, "no checkpoints written in time"
        # and at least one append of the writer, a process of its own that a loaded machine may
        # leave waiting for a core (at load 15-20 it had appended nothing after 3 checkpoints)
        assert _wait_for_an_append(out / "run.mcap", deadline, lambda: process.poll() is None), \
            "the writer appended nothing in time"
        time.sleep(0.13)   # somewhere between two checkpoints
        if kill == "run":
            os.kill(process.pid, signal.SIGKILL)
        else:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:   # the writer, left alone, finishes and exits
            try:
                os.killpg(process.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            raise AssertionError("the writer process did not end")
    finally:
        if process.poll() is None:
            process.kill()
    assert not (out / "log.npz").exists() and (out / "run.mcap").exists()
    log = load_log(out / "log.npz")   # the chunks
    m = log["pose"].shape[1]
    messages, counts = read_mcap(out / "run.mcap", only={topics.CLOCK, *(topics.odom(i) for i in range(m))})
    steps = counts[topics.CLOCK]
    # the writer's last append: a whole number of flushes, which may be ahead of the log's last
    # checkpoint or behind it (on a loaded machine the writer may wait its turn for a core)
    flush = flush_steps(load_scenario("carry_triangle", KILLED))
    assert steps > 0 and steps % flush == 0 and flush > 1
    assert set(counts.values()) == {steps}
    if kill == "run":   # the writer, left alone, wrote the summary: the mcap library's reader seeks with it
        from mcap.reader import make_reader

        with open(out / "run.mcap", "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None and set(summary.statistics.channel_message_counts.values()) == {steps}
    # every one of those steps is the run's: the same scenario run again in-process (runs are
    # deterministic) logs what the killed one logged, and the file holds its first `steps` steps
    dt = 1.0 / load_scenario("carry_triangle", KILLED).rates.control_hz
    again = run(scenario=load_scenario("carry_triangle", {**KILLED, "duration": (max(steps, len(log["t"])) + 1) * dt}),
                plots=False).log
    rows = len(log["t"])
    assert np.array_equal(again["pose"][:rows], log["pose"]) and len(again["t"]) >= steps
    stamps = [t for t, _ in messages[topics.CLOCK]]
    assert stamps == list(np.round(again["t"][:steps] * 1e9).astype(int))
    for i in range(m):
        xy = np.array([[o.pose.pose.position.x, o.pose.pose.position.y] for _, o in messages[topics.odom(i)]])
        assert np.abs(xy - again["pose"][:steps, i, :2]).max() <= 1e-9

    _exported_from_the_chunks(out, log)


def _exported_from_the_chunks(out, log):
    """The killed run exports from its chunks: every checkpointed row, whatever the live file holds."""
    from testbed.cli import main

    assert main(["export", str(out), "--to", "mcap", "--force"]) == 0
    _, counts = read_mcap(out / "run.mcap", only=())
    assert set(counts.values()) == {len(log["t"])}


def test_ctrl_c_ends_the_run_in_order_and_the_file_holds_every_logged_step(tmp_path):
    """SIGINT to the run's whole process group, as a terminal's Ctrl-C: the writer ignores it, the
    run stops in order, and run.mcap gets its summary with every step of log.npz."""
    from mcap.reader import make_reader

    out = tmp_path / "interrupted"
    process = subprocess.Popen([sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic",
                                "--no-video", "--quiet", "--set", "recorder.mcap=true", "--set", "duration=100000",
                                "--set", "path.points=[[0, 0], [10000, 0]]", "--checkpoint", "0.2", "--out", str(out)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "log.parts").glob("*.npz"))) < 2 and time.monotonic() < deadline \
                and process.poll() is None:
            time.sleep(0.05)
        assert process.poll() is None, process.stderr.read().decode()
        os.killpg(process.pid, signal.SIGINT)
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    rows = len(load_log(out / "log.npz")["t"])
    with open(out / "run.mcap", "rb") as f:   # the summary is there: the mcap library's reader seeks with it
        summary = make_reader(f).get_summary()
    assert summary is not None and set(summary.statistics.channel_message_counts.values()) == {rows}
    _, counts = read_mcap(out / "run.mcap", only=())
    assert set(counts.values()) == {rows}


def test_a_full_disk_stops_the_recording_not_the_run(tmp_path):
    """Files may not grow past three quarters of the whole run's run.mcap (RLIMIT_FSIZE: a write past
    it fails, EFBIG, as on a full disk): the run ends as it would with all of its log, metrics say what
    happened, and run.mcap keeps the appends before the failed one, which rosbags reads."""
    import json
    import resource

    settings = ("duration=12",)
    whole = _cli_run(tmp_path / "whole", *settings)
    assert whole.wait(timeout=120) == 0, whole.stderr.read().decode()
    size = (tmp_path / "whole" / "run.mcap").stat().st_size
    limit = int(0.75 * size)
    assert (tmp_path / "whole" / "log.npz").stat().st_size < limit / 2   # the log itself fits

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "full"
    capped = _cli_run(out, *settings, preexec_fn=cap)
    assert capped.wait(timeout=120) == 0, capped.stderr.read().decode()
    metrics = json.loads((out / "metrics.json").read_text())
    report, total = metrics["mcap"], len(load_log(out / "log.npz")["t"])
    assert metrics["end_reason"] == "duration" and total == len(load_log(tmp_path / "whole" / "log.npz")["t"])
    assert "File too large" in report["error"] and 0 < report["steps"] < total
    assert report["steps"] % flush_steps(load_scenario("carry_triangle", {"backend": "kinematic"})) == 0
    _, counts = read_mcap(out / "run.mcap", only=())
    assert set(counts.values()) == {report["steps"]}
