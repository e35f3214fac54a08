"""metrics.json fields on logs where every row and coordinate differs (testbed.metrics): test data
with zero poses or constant rows would hide a sign, an index or a boundary; here each field is
computed again from its definition, and the thresholds are met exactly. The helpers are
test_metrics's."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from test_metrics import DT, _metrics as metrics, _quiet_log as robot_rows, _setup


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
