"""The results directory: claimed atomically, and a failed write stops the run in order (issue 16, items 1 and 3)."""

import json
import os
import subprocess
import sys

import numpy as np
import yaml

from testbed.log import load_log


def _run(out, seed, *extra):
    return subprocess.Popen([sys.executable, "-m", "testbed", "run", "carry_triangle", "--backend", "kinematic",
                             "--set", "duration=4", "--seed", str(seed), "--out", str(out), "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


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
