"""Every refusal of the cross-field checks (``testbed.scenario.validate``) as its whole line: the
field and the message with the values it quotes (a count, a rate, an index range, a limit), so a
check that named the right field with a wrong number in its message is caught too; and the
boundary each check leaves open."""

import pytest

from testbed.errors import ScenarioError
from testbed.scenario import scenario_from_dict

PLAIN = "must be a plain name of letters, digits, '.', '_' or '-' (it names the results directory), got "
FIXED = "camera: fixed needs both recorder.eye and recorder.target"
ROUND_OR_BOX = "an obstacle is round (at, radius) or a box (box), one of the two"
PLANNED = "type: planned needs the leader's start and goal [x, y, heading]"
BOUNDS = "must be [x_min, y_min, x_max, y_max] with min < max"
PLAN = {"type": "planned", "start": [0, 0, 0], "goal": [1, 1, 0]}

CASES = {
    "name_path": ({"name": "a/b"}, "name", PLAIN + "'a/b'"),
    "name_dotdot": ({"name": ".."}, "name", PLAIN + "'..'"),
    "rate": ({"rates": {"physics_hz": 240, "control_hz": 50}}, "rates.control_hz", "must divide physics_hz (240), got 50"),
    "too_many": ({"robots": {"count": 1_000_001}}, "robots.count",
                 "at most 1,000,000 robots (every per-robot array is built before the run), got 1,000,001"),
    "start_count": ({"robots": {"count": 3, "start": [[0, 0, 0], [1, 1, 0]]}}, "robots.start", "has 2 poses for 3 robots"),
    "fixed_no_eye": ({"recorder": {"camera": "fixed", "target": [0, 0, 0]}}, "recorder.eye", FIXED),
    "fixed_no_target": ({"recorder": {"camera": "fixed", "eye": [0, 0, 1]}}, "recorder.target", FIXED),
    "odd_width": ({"recorder": {"video": True, "width": 641}}, "recorder.width",
                  "must be even for video (4:2:0 codecs), got 641"),
    "odd_height": ({"recorder": {"video": True, "height": 481}}, "recorder.height",
                   "must be even for video (4:2:0 codecs), got 481"),
    "snapshot": ({"recorder": {"snapshots": [1.0, -0.5]}}, "recorder.snapshots", "times must be ≥ 0"),
    "neither": ({"obstacles": [{"at": [1, 1], "radius": 0.2}, {"radius": 0.2}]}, "obstacles.1.at", ROUND_OR_BOX),
    "both": ({"obstacles": [{"at": [1, 1], "box": {"center": [0, 0], "size": [1, 1]}}]}, "obstacles.0.box", ROUND_OR_BOX),
    "box_side": ({"obstacles": [{"box": {"center": [0, 0], "size": [1, -1]}}]}, "obstacles.0.box.size",
                 "side lengths must be > 0, got [1.0, -1.0]"),
    "planned_start": ({"path": {"type": "planned", "goal": [1, 1, 0]}}, "path.start", PLANNED),
    "planned_goal": ({"path": {"type": "planned", "start": [1, 1, 0]}}, "path.goal", PLANNED),
    "bounds_y": ({"path": {**PLAN, "bounds": [0, 0, 5, -1]}}, "path.bounds", BOUNDS),
    "bounds_x_equal": ({"path": {**PLAN, "bounds": [1, 0, 1, 5]}}, "path.bounds", BOUNDS),
    "bounds_y_equal": ({"path": {**PLAN, "bounds": [0, 2, 5, 2]}}, "path.bounds", BOUNDS),
    "fix_rate": ({"rates": {"physics_hz": 240, "control_hz": 24}, "sensing": {"estimator": "ekf", "fix_rate": 30}},
                 "sensing.fix_rate", "must be at most the control rate (24 Hz), got 30"),
    "fix_loss": ({"sensing": {"fix_loss": 1}}, "sensing.fix_loss", "must be below 1, got 1"),
    "noise": ({"sensing": {"estimator": "ekf", "gyro_noise": 1e151}}, "sensing.gyro_noise",
              "must be at most 1e+150 (its square is a variance, a finite number), got 1e+151"),
    "loss": ({"communication": {"loss": 1.5}}, "communication.loss", "must be below 1, got 1.5"),
    "burst": ({"communication": {"burst": 0.5}}, "communication.burst", "must be ≥ 1 message, got 0.5"),
    "fault_at": ({"duration": 10, "faults": [{"type": "stall", "robot": 0, "at": 10}]}, "faults.0.at",
                 "must be before the end of the run (duration 10 s), got 10 s: the fault would never act"),
    "fault_robot": ({"robots": {"count": 3}, "faults": [{"type": "stall", "robot": 3}]}, "faults.0.robot",
                    "robot index must be 0..2, got 3"),
    "fault_needs_robot": ({"faults": [{"type": "stall", "robot": 0}, {"type": "sensor_dropout"}]}, "faults.1.robot",
                          "a sensor_dropout fault needs the robot it applies to"),
    "fail_duration": ({"faults": [{"type": "fail", "robot": 0, "duration": 1}]}, "faults.0.duration",
                      "a failed robot stays failed: omit duration"),
    "bullet_only": ({"backend": "kinematic", "faults": [{"type": "wheel_slip", "robot": 0}]}, "faults.0.type",
                    "wheel_slip needs the pybullet backend (wheels, contact and forces), not kinematic"),
    "push_nothing": ({"backend": "pybullet", "payload": {"mode": "none"}, "faults": [{"type": "push", "force": [1, 0, 0]}]},
                     "faults.0.robot", "a push without a robot acts on the payload, and there is none"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_cross_field_refusal_is_its_whole_line(name):
    fields, field, message = CASES[name]
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(fields)
    assert (caught.value.field_path, caught.value.message) == (field, message)


def test_the_boundaries_the_checks_leave_open():
    assert scenario_from_dict({"path": {**PLAN, "bounds": [0, 0, 5, 5]}}).path.bounds == (0.0, 0.0, 5.0, 5.0)
    assert scenario_from_dict({"name": "a.b_c-1"}).name == "a.b_c-1"
    assert scenario_from_dict({"recorder": {"video": True, "width": 640, "height": 480}}).recorder.width == 640
    assert scenario_from_dict({"recorder": {"snapshots": [0.0]}}).recorder.snapshots == (0.0,)
    assert scenario_from_dict({"robots": {"count": 3, "start": [[0, 0, 0], [1, 1, 0], [2, 0, 0]]}}).robots.count == 3
    assert scenario_from_dict({"robots": {"count": 1}, "faults": [{"type": "stall", "robot": 0}]}).faults[0].robot == 0
    camera = {"camera": "fixed", "eye": [0, 0, 1], "target": [0, 0, 0]}
    assert scenario_from_dict({"recorder": camera}).recorder.camera == "fixed"
