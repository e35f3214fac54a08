"""metrics.json from a log built by hand: each field equals the quantity its definition in
testbed.metrics names, computed here from the same rows another way."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from testbed import build
from testbed.loop import Outcome
from testbed.metrics import compute_metrics, finite_json, longest_run, quaternion_tilt_rad
from testbed.scenario import load_scenario

DT = 0.1   # control_hz 10


def _setup(name, **overrides):
    return build.prepare(load_scenario(name, {"rates.control_hz": 10, **overrides}))


def _metrics(log, setup, reason="completed", *, dropped=None, wall_time=2.0, s0=1.0):
    steps = len(log.get("t", ()))
    return compute_metrics(log, setup, Outcome(reason, steps * DT, steps), wall_time=wall_time,
                           payload_dropped=dropped, formation_value_final=0.25, s0_final=s0)


def _robot_log(m=3, rows=6):
    """Shape error falling through the tolerance (0.05) at row 3, rising again at row 5."""
    rho = np.arange(rows * m, dtype=float).reshape(rows, m) / 100.0
    return {"t": np.arange(rows) * DT,
            "shape_error": np.array([0.3, 0.2, 0.06, 0.05, 0.01, 0.04]),
            "rho": rho,
            "separation": np.array([1.0, 0.9, 0.7, 0.8, 0.95, 1.0]),
            "clearance": np.array([2.0, 1.5, 0.4, 0.9, 1.1, 1.2])}


def test_the_robot_fields_are_their_definitions():
    setup = _setup("paper_fig2")
    log = _robot_log()
    m = _metrics(log, setup, wall_time=0.3, s0=0.5 * setup.path.length)
    # settled: the first step with shape error ≤ tolerance (row 3, shape 0.05 == tolerance counts)
    assert m["settled_time"] == pytest.approx(3 * DT)
    assert m["shape_error_max_settled"] == 0.05        # max of rows 3.. : 0.05, 0.01, 0.04
    assert m["shape_error_final"] == 0.04
    assert m["tracking_error_max"] == pytest.approx(0.17) and m["tracking_error_mean"] == pytest.approx(0.085)
    assert m["min_robot_separation"] == 0.7 and m["min_obstacle_clearance"] == 0.4
    assert m["leader_progress"] == pytest.approx(0.5)
    assert m["formation_error_final"] == 0.25
    assert m["steps"] == 6 and m["sim_time"] == pytest.approx(0.6)
    assert m["real_time_factor"] == pytest.approx(2.0)          # 0.6 s simulated in 0.3 s
    assert m["num_robots"] == setup.scenario.robots.count and m["backend"] == setup.scenario.backend
    assert m["completed"] is True and m["interrupted"] is False and m["end_reason"] == "completed"
    assert m["success"] is True                                  # completed, no payload
    assert m["payload"]["mode"] == "none" and m["payload"]["in_goal"] is None


def test_a_formation_that_never_settles_has_no_settled_fields_and_no_wall_time_no_rate():
    setup = _setup("paper_fig2")
    log = _robot_log()
    log["shape_error"] = log["shape_error"] + 1.0
    m = _metrics(log, setup, "duration", wall_time=0.0)
    assert m["settled_time"] is None and m["shape_error_max_settled"] is None
    assert m["real_time_factor"] is None
    assert m["completed"] is False and m["success"] is False


def test_an_interrupted_run_is_neither_completed_nor_successful():
    m = _metrics(_robot_log(), _setup("paper_fig2"), "interrupted")
    assert m["interrupted"] is True and m["completed"] is False and m["success"] is False


def test_an_empty_log_reports_nothing_measured():
    m = _metrics({"t": np.zeros(0), "shape_error": np.zeros(0), "rho": np.zeros((0, 3)),
                  "separation": np.zeros(0), "clearance": np.zeros(0), "pose": np.zeros((0, 3, 3))},
                 _setup("paper_fig2"), "error")
    assert m["steps"] == 0
    for key in ("shape_error_final", "tracking_error_max", "tracking_error_mean", "min_robot_separation",
                "min_obstacle_clearance", "estimation_error_mean", "estimation_error_max", "settled_time"):
        assert m[key] is None, key


def test_estimation_error_is_the_mean_and_max_distance_of_estimate_to_truth():
    setup = _setup("paper_fig2")
    log = _robot_log(rows=2)
    log["shape_error"] = log["shape_error"][:2]
    pose = np.zeros((2, 3, 3))
    estimate = pose.copy()
    estimate[0, 0, :2] = (3.0, 4.0)       # 5 m off
    estimate[1, 2, :2] = (0.0, -1.0)      # 1 m off
    estimate[1, 1, 2] = 2.0               # heading only: not a position error
    log.update(pose=pose, estimate=estimate)
    m = _metrics(log, setup)
    assert m["estimation_error_max"] == 5.0 and m["estimation_error_mean"] == pytest.approx(6.0 / 6)
    del log["estimate"]
    m = _metrics(log, setup)
    assert m["estimation_error_mean"] == 0.0 and m["estimation_error_max"] == 0.0


def _quiet_log(rows, m):
    """Settled from the start, robots 1 m apart."""
    return {"t": np.arange(rows) * DT, "shape_error": np.zeros(rows), "rho": np.zeros((rows, m)),
            "separation": np.ones(rows)}


def _yaw_quaternion(rows, tilt_rad=0.0):
    """Rotations about x by ``tilt_rad`` (xyzw)."""
    q = np.zeros((rows, 4))
    q[:, 0] = math.sin(tilt_rad / 2)
    q[:, 3] = math.cos(tilt_rad / 2)
    return q


def test_the_carried_payload_fields():
    setup = _setup("carry_triangle")
    goal = setup.goal
    rows = 5
    pose = np.zeros((rows, 7))
    pose[:, :2] = goal + np.array([0.1, 0.0])          # 0.1 m from its goal all along...
    pose[0, :2] = goal - np.array([0.0, 0.5])          # ...after starting 0.5 m + from there
    pose[:, 3:] = _yaw_quaternion(rows, math.radians(10.0))
    pose[2, 3:] = _yaw_quaternion(1, math.radians(25.0))[0]
    log = _robot_log(rows=rows)
    log["shape_error"] = log["shape_error"][:rows]
    log["payload_pose"] = pose
    p = _metrics(log, setup, dropped=False)["payload"]
    assert p["final_position_error"] == pytest.approx(0.1)
    assert p["in_goal"] is (0.1 <= setup.scenario.payload.goal_radius)
    assert p["max_tilt_deg"] == pytest.approx(25.0)
    assert p["distance_moved"] == pytest.approx(math.hypot(0.1, 0.5))
    assert p["moved"] is True and p["dropped"] is False
    assert p["max_contact_loss_s"] is None and p["contact_fraction"] is None


@pytest.mark.parametrize("offset, in_goal, success", [(0.149, True, True), (0.151, False, False)])
def test_success_needs_the_payload_inside_the_goal_radius(offset, in_goal, success):
    setup = _setup("carry_triangle", **{"payload.goal_radius": 0.15})
    pose = np.zeros((2, 7))
    pose[:, :2] = setup.goal + np.array([0.0, offset])
    pose[:, 3:] = _yaw_quaternion(2)
    log = {**_quiet_log(2, 3), "payload_pose": pose}
    m = _metrics(log, setup, dropped=False)
    assert m["payload"]["in_goal"] is in_goal and m["success"] is success
    assert m["payload"]["moved"] is False and m["payload"]["distance_moved"] == 0.0


def test_a_dropped_payload_is_no_success_even_when_completed():
    setup = _setup("carry_triangle")
    pose = np.zeros((2, 7))
    pose[:, :2] = setup.goal
    pose[:, 3:] = _yaw_quaternion(2)
    log = {**_quiet_log(2, 3), "payload_pose": pose}
    m = _metrics(log, setup, dropped=True)
    assert m["payload"]["dropped"] is True and m["completed"] is True and m["success"] is False


def test_pushing_contact_loss_and_contact_fraction():
    setup = _setup("push_line")
    m_robots = setup.scenario.robots.count
    rows = 10
    contact = np.ones((rows, m_robots), dtype=bool)
    contact[:2] = False                  # nobody touches before row 2
    contact[4:7, 0] = False              # robot 0 loses contact for 3 steps
    contact[8, -1] = False               # the last robot for 1 step
    pose = np.zeros((rows, 7))
    pose[:, :2] = setup.goal
    pose[:, 3:] = _yaw_quaternion(rows)
    log = {**_quiet_log(rows, m_robots), "payload_pose": pose, "payload_contact": contact}
    p = _metrics(log, setup)["payload"]
    assert p["max_contact_loss_s"] == pytest.approx(3 * DT)
    # of the 8 rows from the first contact, every robot touched in 8 − 3 − 1 = 4
    assert p["contact_fraction"] == pytest.approx(4 / 8)
    contact[:] = False
    p = _metrics(log, setup)["payload"]
    assert p["contact_fraction"] == 0.0 and p["max_contact_loss_s"] == pytest.approx(rows * DT)


def test_a_robot_that_never_touches_counts_the_whole_run_as_lost():
    setup = _setup("push_line")
    m_robots = setup.scenario.robots.count
    contact = np.ones((6, m_robots), dtype=bool)
    contact[:, 1] = False
    pose = np.zeros((6, 7))
    pose[:, 3:] = _yaw_quaternion(6)
    log = {**_quiet_log(6, m_robots), "payload_pose": pose, "payload_contact": contact}
    p = _metrics(log, setup)["payload"]
    assert p["max_contact_loss_s"] == pytest.approx(6 * DT) and p["contact_fraction"] == 0.0


def test_safety_fields_count_the_filter_steps():
    setup = _setup("paper_fig2")
    log = _robot_log()
    log["safety_active"] = np.array([0, 1, 1, 0, 0, 1], dtype=bool)
    log["safety_infeasible"] = np.array([0, 0, 1, 0, 0, 1], dtype=bool)
    m = _metrics(log, setup)
    assert m["safety_active_fraction"] == pytest.approx(0.5) and m["safety_infeasible_steps"] == 2
    m = _metrics(_robot_log(), setup)
    assert m["safety_active_fraction"] is None and m["safety_infeasible_steps"] is None


def test_non_finite_values_become_null_and_the_report_is_strict_json():
    setup = _setup("paper_fig2")
    log = _robot_log()
    log["rho"][2, 1] = np.nan
    log["shape_error"][-1] = np.inf
    m = _metrics(log, setup, "diverged")
    assert m["tracking_error_max"] is None and m["shape_error_final"] is None
    json.dumps(m, allow_nan=False)
    assert finite_json({"a": [1.0, float("nan"), (2, float("-inf"))], "b": "x"}) == {"a": [1.0, None, [2, None]], "b": "x"}


@pytest.mark.parametrize("mask, run", [([], 0), ([0, 0], 0), ([1], 1), ([1, 1, 0, 1], 2), ([0, 1, 1, 1], 3),
                                       ([1, 0, 1, 1, 1, 0, 1, 1], 3)])
def test_longest_run_of_true(mask, run):
    assert longest_run(np.array(mask, dtype=bool)) == run


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0.6, 0.8, 0)])
@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 90.0, 170.0])
def test_tilt_is_the_rotation_angle_about_a_horizontal_axis(axis, angle_deg):
    half = math.radians(angle_deg) / 2
    q = np.array([*(math.sin(half) * np.array(axis)), math.cos(half)])
    assert quaternion_tilt_rad(q) == pytest.approx(math.radians(angle_deg), abs=1e-7)
    # a turn about z adds no tilt
    qz = np.array([0.0, 0.0, math.sin(0.7), math.cos(0.7)])
    assert quaternion_tilt_rad(qz) == pytest.approx(0.0, abs=1e-7)


# -- every row and coordinate differs ---------------------------------------------------------------
# metrics.json fields on logs where every row and coordinate differs (testbed.metrics): test data
# with zero poses or constant rows would hide a sign, an index or a boundary; here each field is
# computed again from its definition, and the thresholds are met exactly.


metrics = _metrics
robot_rows = _quiet_log


def test_estimation_error_is_the_planar_distance_of_estimate_to_truth_anywhere_on_the_floor():
    rng = np.random.default_rng(8)
    setup = _setup("paper_fig2")
    pose = np.concatenate([rng.uniform(-5.0, 5.0, (4, 3, 2)), rng.uniform(-3.0, 3.0, (4, 3, 1))], axis=2)
    estimate = pose + np.concatenate([rng.normal(0.0, 0.3, (4, 3, 2)), rng.normal(0.0, 1.0, (4, 3, 1))], axis=2)
    log = {**robot_rows(4, 3), "pose": pose, "estimate": estimate}
    m = metrics(log, setup)
    error = np.linalg.norm(estimate[..., :2] - pose[..., :2], axis=-1)    # headings do not count
    assert m["estimation_error_mean"] == pytest.approx(error.mean(), rel=1e-12)
    assert m["estimation_error_max"] == pytest.approx(error.max(), rel=1e-12)


def carried(rows=6):
    """A plate sliding a different way each row, ending off its goal; level (identity quaternions)."""
    setup = _setup("carry_triangle")
    pose = np.zeros((rows, 7))
    pose[:, 3:] = (0.0, 0.0, 0.0, 1.0)
    pose[:, 0] = setup.goal[0] + np.array([-0.9, -0.5, 0.6, -0.2, 0.3, 0.07])[:rows]
    pose[:, 1] = setup.goal[1] + np.array([0.4, -0.3, 0.1, 0.5, -0.2, 0.05])[:rows]
    return setup, pose


def test_the_payload_error_is_the_last_row_s_and_the_distance_moved_is_from_the_first():
    setup, pose = carried()
    p = metrics({**robot_rows(6, 3), "payload_pose": pose}, setup, dropped=False)["payload"]
    assert p["final_position_error"] == pytest.approx(math.hypot(0.07, 0.05), rel=1e-9)
    assert p["distance_moved"] == pytest.approx(max(math.dist(pose[k, :2], pose[0, :2]) for k in range(6)), rel=1e-12)


def test_a_plate_exactly_at_the_goal_radius_is_in_its_goal():
    setup, pose = carried()
    error = float(np.hypot(*(pose[-1, :2] - setup.goal)))
    setup = _setup("carry_triangle", **{"payload.goal_radius": error})
    p = metrics({**robot_rows(6, 3), "payload_pose": pose}, setup, dropped=False)["payload"]
    assert p["in_goal"] is True


def test_a_plate_that_moved_exactly_the_tolerance_has_not_moved():
    setup, pose = carried()
    moved = float(np.hypot(*(pose[:, :2] - pose[0, :2]).T).max())
    setup = _setup("carry_triangle", **{"completion.tolerance": moved})
    p = metrics({**robot_rows(6, 3), "payload_pose": pose}, setup, dropped=False)["payload"]
    assert p["moved"] is False and p["distance_moved"] == moved


def test_a_drop_not_judged_is_reported_as_unknown():
    setup, pose = carried()
    assert metrics({**robot_rows(6, 3), "payload_pose": pose}, setup, dropped=None)["payload"]["dropped"] is None


def test_contact_lost_right_after_the_first_touch_counts():
    """Robot 0 touches at row 1, loses it for rows 2–5, touches again from row 6: a 4-step loss."""
    setup = _setup("push_line")
    m_robots = setup.scenario.robots.count
    rows = 10
    contact = np.ones((rows, m_robots), dtype=bool)
    contact[0] = False
    contact[2:6, 0] = False
    pose = np.zeros((rows, 7))
    pose[:, :2] = setup.goal
    pose[:, 3:] = (0.0, 0.0, 0.0, 1.0)
    log = {**robot_rows(rows, m_robots), "payload_pose": pose, "payload_contact": contact}
    assert metrics(log, setup)["payload"]["max_contact_loss_s"] == pytest.approx(4 * DT)


def test_two_robots_report_their_separation():
    setup = _setup("paper_fig2", **{"robots.count": 2})
    assert metrics(robot_rows(5, 2), setup)["min_robot_separation"] == 1.0


def test_a_log_with_no_rows_and_no_columns_reports_nothing_measured_and_warns_of_nothing():
    setup = _setup("paper_fig2")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = metrics({}, setup)
    assert m["steps"] == 0
    for field in ("shape_error_final", "shape_error_max_settled", "settled_time", "tracking_error_max",
                  "tracking_error_mean", "min_robot_separation", "estimation_error_mean"):
        assert m[field] is None, field


def test_a_half_turn_about_a_diagonal_axis_tilts_by_pi_not_nan():
    """q = (√½, √½, 0, 0) turns the body z axis to −z. In floating point √½² = 0.5000000000000001,
    so 1 − 2 (x² + y²) is −1.0000000000000004: without the clip at −1, arccos gives NaN."""
    h = math.sqrt(0.5)
    assert 1.0 - 2.0 * (h * h + h * h) < -1.0              # the rounding the clip is there for
    tilt = quaternion_tilt_rad(np.array([[h, h, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]]))
    assert tilt.tolist() == [math.pi, 0.0, math.pi]
