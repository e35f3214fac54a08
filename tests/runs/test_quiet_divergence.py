"""Huge sensing noise ends the run ``diverged`` with at most one line on stderr, not a numpy
RuntimeWarning per operation the overflow passes through (issue 23, item 4)."""

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_a_huge_sensing_noise_prints_at_most_one_line(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "paper_fig2", "--backend", "kinematic", "--no-video",
                           "--quiet", "--set", "duration=3", "--set", "sensing.estimator=ekf", "--set", "sensing.odometry_noise=1e150",
                           "--out", str(out)], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 1 and "Warning" not in proc.stderr, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "diverged" and metrics["end_detail"] == "measured.pose"
