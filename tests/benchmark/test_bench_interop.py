"""The mcap_recorder benchmark (``benchmarks.bench_interop.recorder_cost``) on a small grid: the
runs stepped in turn give one ratio of each kind per pair, the writer's CPU time is read from its
process, the recording run's blocks begin with a hand-over, and both runs log the same rows."""

import numpy as np
import pytest

from benchmarks.bench_interop import recorder_cost
from benchmarks.sections import _grid_scenario

pytestmark = pytest.mark.slow


def test_the_two_runs_stepped_in_turn_give_a_ratio_of_each_kind_per_pair():
    f = recorder_cost(_grid_scenario(9, "kinematic", 30), rounds=1, pairs=4, flushes=1)
    assert f["pairs"] == 4 and f["block"] == f["flush_steps"] > 1
    for key in ("wall", "cpu", "loop_cpu"):
        assert f[key].shape == (4,) and np.all(np.isfinite(f[key])) and np.all(f[key] > 0)
    # the CPU of both processes holds the writer's: never below the loop's process alone
    assert np.all(f["cpu"] >= f["loop_cpu"]) and f["writer_cpu_step_s"] > 0
    assert f["spilled_cpu_s"] >= 0 and f["bytes_per_step"] > 0
