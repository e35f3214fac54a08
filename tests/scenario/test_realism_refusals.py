"""Where exit 2 is promised there is no traceback (issue 23, item 4): a sensing noise whose
variance overflows, a fault that starts at or after the end of the run."""

import subprocess
import sys

import pytest
import yaml

from testbed.scenario import ScenarioError, load_scenario


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "testbed", *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=120)


@pytest.mark.slow
@pytest.mark.parametrize("fields,field", [
    ({"sensing": {"estimator": "ekf", "fix_noise": 1e200}}, "sensing.fix_noise"),
    ({"sensing": {"estimator": "ekf", "odometry_noise": 1e300}}, "sensing.odometry_noise"),
    ({"faults": [{"type": "stall", "robot": 0, "at": 6.0}]}, "faults.0.at"),
])
def test_validate_and_run_refuse_in_one_line_with_exit_2(tmp_path, fields, field):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "backend": "kinematic", "duration": 6.0, **fields}))
    for command in (["validate", path], ["run", path, "--no-video", "--out", tmp_path / "out"]):
        proc = _cli(*command, cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert lines[0].startswith(f"error: {path}: {field}: "), proc.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("at,refused", [(9.99, False), (10.0, True), (25.0, True)])
def test_a_fault_at_or_after_the_duration_is_refused_naming_its_at(at, refused):
    faults = [{"type": "wheel_noise", "robot": 1, "std": 0.1}, {"type": "stall", "robot": 0, "at": at}]
    if not refused:
        assert load_scenario("carry_triangle", {"duration": 10.0, "faults": faults}).faults[1].at == at
        return
    with pytest.raises(ScenarioError) as info:
        load_scenario("carry_triangle", {"duration": 10.0, "faults": faults})
    assert info.value.field_path == "faults.1.at" and "duration 10 s" in info.value.message


def test_the_largest_noise_allowed_has_a_finite_variance():
    from testbed.scenario.validate import MAX_NOISE_STD

    assert MAX_NOISE_STD ** 2 < float("inf")
    assert load_scenario("paper_fig2", {"sensing.estimator": "ekf", "sensing.fix_noise": MAX_NOISE_STD})
