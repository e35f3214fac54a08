"""A plug-in that fails at run time ends the run in order (issue 23, item 2): the log, metrics.json
with ``end_reason: error`` and ``end_detail`` naming the section and the exception's one line,
one ``error:`` line on stderr, exit 4. A command of the wrong shape is refused the same way,
never broadcast to the robots."""

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from testbed.cli import EXIT_PLUGIN_FAILED
from testbed.log import load_log
from testbed.runner import run
from testbed.scenario import scenario_from_dict

FAILING = '''
import numpy as np
from testbed.factories import paper_tracker


class Failing:
    """The paper's tracker until step ``after``, then ``how`` goes wrong."""

    def __init__(self, inner, after, how):
        self.inner, self.after, self.how, self.calls = inner, after, how, 0

    def command(self, pose, velocity, ref_position, ref_velocity):
        self.calls += 1
        v, omega = self.inner.command(pose, velocity, ref_position, ref_velocity)
        if self.calls <= self.after:
            return v, omega
        if self.how == "raise":
            raise RuntimeError("the lab's calibration\\n  was lost")
        if self.how == "columns":
            return np.column_stack([v, v]), np.column_stack([omega, omega])
        if self.how == "one":
            return v[:1], omega[:1]
        if self.how == "text":
            return np.array(["fast"] * len(v)), omega
        return v


def make(*, after: int = 0, how: str = "raise", context):
    return Failing(paper_tracker(context=context), after, how)


class Brake:
    def filter(self, pose, velocity, v, omega):
        raise ZeroDivisionError("no margin")


def brake():
    return Brake()
'''

STEPS_BEFORE = 144   # 3 s at the default 48 Hz control rate


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "failing_lab.py").write_text(FAILING)
    monkeypatch.chdir(tmp_path)   # the working directory's modules are the user's own
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("failing_lab", None)   # the next test's is another file


def _scenario(**sections):
    return {"name": "fails", "backend": "kinematic", "duration": 6.0, **sections}


def test_a_tracker_raising_at_3_s_ends_the_run_in_order_with_one_error_line_and_exit_4(plugin_dir):
    path = plugin_dir / "fails.yaml"
    path.write_text(yaml.safe_dump(_scenario(tracker={"type": "failing_lab:make", "after": STEPS_BEFORE})))
    out = plugin_dir / "out"
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", str(path), "--no-video", "--quiet", "--out",
                           str(out)], capture_output=True, text=True, cwd=plugin_dir, timeout=120)
    assert proc.returncode == EXIT_PLUGIN_FAILED == 4, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith(f"error: {path}: tracker: RuntimeError: the lab's calibration was lost")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["end_reason"] == "error" and metrics["success"] is False
    assert metrics["end_detail"] == "tracker: RuntimeError: the lab's calibration was lost"
    assert metrics["sim_time"] == pytest.approx(3.0)
    log = load_log(out / "log.npz")
    assert len(log["t"]) == STEPS_BEFORE and np.isfinite(log["pose"]).all()   # every step before it, logged


@pytest.mark.parametrize("how,shape", [("columns", "(3, 2)"), ("one", "(1,)"), ("text", "<U4")])
def test_a_tracker_command_of_the_wrong_shape_or_type_is_refused_naming_the_tracker_and_both_shapes(plugin_dir, how,
                                                                                                   shape):
    result = run(scenario=scenario_from_dict(_scenario(tracker={"type": "failing_lab:make", "after": 10, "how": how})))
    assert result.outcome.reason == "error" and result.outcome.section == "tracker"
    detail = result.outcome.detail
    assert detail.startswith("tracker: command() v must be numbers of shape (3,)") and shape in detail, detail
    assert result.metrics["end_detail"] == detail and result.outcome.steps == 10


def test_a_safety_filter_that_raises_is_named_as_the_safety_section(plugin_dir):
    result = run(scenario=scenario_from_dict(_scenario(safety={"type": "failing_lab:brake"})))
    assert result.outcome.reason == "error" and result.outcome.steps == 0
    assert result.metrics["end_detail"] == "safety: ZeroDivisionError: no margin"
