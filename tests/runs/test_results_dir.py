"""The results directory: claimed atomically, and a failed write stops the run in order (issue 16, items 1 and 3)."""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from testbed.log import load_log


def _run(out, seed, *extra):
    return subprocess.Popen([sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic",
                             "--set", "duration=4", "--seed", str(seed), "--out", str(out), "--quiet", "--no-video", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_two_runs_on_one_out_one_is_refused_and_the_other_is_consistent(tmp_path):
    out = tmp_path / "shared"
    out.mkdir()   # an existing empty directory: the case that used to be accepted by both
    runs = {seed: _run(out, seed) for seed in (1, 2)}
    results = {seed: (p.wait(timeout=120), p.stderr.read()) for seed, p in runs.items()}
    codes = sorted(code for code, _ in results.values())
    assert codes == [0, 2], results
    loser = next(err for code, err in results.values() if code == 2)
    assert len(loser.strip().splitlines()) == 1 and "--out" in loser
    winner = next(seed for seed, (code, _) in results.items() if code == 0)
    # every file is the winner's
    assert yaml.safe_load((out / "scenario.yaml").read_text())["seed"] == winner
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["seed"] == winner
    assert len(load_log(out / "log.npz")["t"]) == metrics["steps"]


def _limit_file_size(limit_bytes):
    def preexec():
        import resource
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return preexec


@pytest.mark.slow
def test_a_log_write_over_the_file_size_limit_stops_in_order_with_one_line(tmp_path):
    # every step a checkpoint chunk (a few kB each, under the limit); joining the 384 rows
    # into log.npz at the end (about 95 kB) exceeds it: EFBIG
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic",
                           "--set", "duration=8", "--checkpoint", "0", "--out", str(out), "--quiet", "--no-video"],
                          capture_output=True, text=True, timeout=300, preexec_fn=_limit_file_size(50_000))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 3, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and "log" in lines[0], lines
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "error" and "File too large" in metrics["end_detail"]
    log = load_log(out / "log.npz")   # no log.npz: the chunks, every row up to the end
    assert len(log["t"]) == metrics["steps"] == 384
    assert np.array_equal(log["t"], np.arange(384) * (1.0 / 48))
    assert not list(out.rglob("*.tmp"))


class _Ends:
    """An observer that notes on_end (stands for the video recorder: it must still be closed)."""

    def __init__(self):
        self.ended = None

    def on_start(self, sim):
        pass

    def on_step(self, step):
        pass

    def on_end(self, sim, outcome):
        self.ended = outcome.reason


def test_a_full_disk_at_a_checkpoint_stops_the_run_keeping_the_last_good_log(tmp_path, monkeypatch):
    import errno

    from testbed import log as log_module
    from testbed.runner import run
    from testbed.scenario import load_scenario

    real_savez, calls = np.savez, []

    def savez(file, **arrays):   # the fourth chunk meets a full disk
        calls.append(len(arrays["t"]))
        if len(calls) == 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        real_savez(file, **arrays)

    monkeypatch.setattr(log_module.np, "savez", savez)
    ends = _Ends()
    scenario = load_scenario("carry_triangle", ["duration=5", "recorder.video=false"], backend="kinematic")
    result = run(scenario=scenario, out=tmp_path / "run", plots=False, handle_signals=False, checkpoint_s=0,
                 observers=[ends])
    assert result.outcome.reason == "error" and "No space left" in result.outcome.detail
    assert result.outcome.steps == 4          # stopped after the step whose checkpoint failed
    assert ends.ended == "error"              # the other observers were still finished
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["end_reason"] == "error"
    log = load_log(tmp_path / "run" / "log.npz")
    assert len(log["t"]) == 3                 # the three good checkpoints
    assert not list((tmp_path / "run").rglob("*.tmp"))


def _read_only_mount(path):
    """Mount a read-only tmpfs on ``path`` (root in a sandbox can; chmod cannot stop root), or None."""
    path.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(path)], capture_output=True)
    return path if proc.returncode == 0 else None


def test_out_an_existing_empty_directory_on_a_read_only_mount_is_one_line_exit_2(tmp_path):
    mounted = _read_only_mount(tmp_path / "ro")
    if mounted is None:
        import pytest

        pytest.skip("cannot mount here; test_claiming_a_directory_that_refuses_the_claim_file_names_it covers the path")
    try:
        proc = subprocess.run([sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic",
                               "--set", "duration=1", "--no-video", "--quiet", "--out", str(mounted)],
                              capture_output=True, text=True, timeout=120)
    finally:
        subprocess.run(["umount", str(mounted)], check=True)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"error: --out: {mounted}: cannot write scenario.yaml: Read-only file system")


def test_claiming_a_directory_that_refuses_the_claim_file_names_it(tmp_path, monkeypatch):
    """The same path without a mount (an OSError other than 'exists' on creating scenario.yaml)."""
    import builtins
    import errno

    import pytest

    from testbed.runner import ResultsDirectoryError, claim_directory

    real_open = builtins.open

    def refusing(file, mode="r", *args, **kwargs):
        if mode == "x":
            raise OSError(errno.EROFS, "Read-only file system")
        return real_open(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", refusing)
    (tmp_path / "empty").mkdir()
    for target in (tmp_path / "empty", tmp_path / "new"):
        with pytest.raises(ResultsDirectoryError) as info:
            claim_directory(target, unique=False, claim="name: x\n")
        assert str(info.value) == f"{target}: cannot write scenario.yaml: Read-only file system"
    assert not (tmp_path / "new").exists()   # a directory it made for the run is taken back
