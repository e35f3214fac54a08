"""metrics' payload_offset once robots fail (``testbed.metrics.payload_offset``): each row is taken
on the robots left at that row, robots failing one after another change it row by row, and with
every robot failed it is the offset on all of them (no robot is left to carry: none is dropped)."""

from __future__ import annotations

import numpy as np

from testbed import build
from testbed.metrics import payload_offset
from testbed.scenario import load_scenario

START = np.array([[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]])
PLATE = np.array([0.1, -0.05])


def _rigid(rows=8):
    """Four robots and the plate turning and moving together: (T, 4, 2) robots, (T, 2) plate."""
    angles = np.linspace(0.0, 1.2, rows)
    rotation = np.stack([np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) for a in angles])
    shift = np.c_[np.linspace(0, 3, rows), np.linspace(0, 1, rows)]
    return np.einsum("tij,nj->tni", rotation, START) + shift[:, None, :], np.einsum("tij,j->ti", rotation, PLATE) + shift


def _log(robots, plate, active):
    rows = len(plate)
    return {"pose": np.c_[robots, np.zeros((rows, 4, 1))], "payload_pose": np.c_[plate, np.zeros((rows, 4)) + [0, 0, 0, 1]],
            "fault_active": active}


def _setup(failing):
    return build.prepare(load_scenario("carry_square_obstacles", {
        "faults": [{"type": "stall", "robot": 3, "at": 50.0, "duration": 1.0}]
        + [{"type": "fail", "robot": r, "at": 1.0 + r} for r in failing]}))


def test_robots_failing_one_after_another_are_left_out_from_their_row_on():
    robots, plate = _rigid()
    robots[2:, 0] = robots[2, 0]           # robot 0 fails at row 2 and stays there
    robots[5:, 1] = robots[4, 1]           # robot 1 stops after row 4, failed from row 5
    active = np.zeros((8, 3), dtype=bool)  # the stall (column 0) never comes
    active[2:, 1] = True
    active[5:, 2] = True
    setup = _setup([0, 1])
    assert np.allclose(payload_offset(_log(robots, plate, active), setup), 0.0, atol=1e-12)
    late = active.copy()
    late[5:6, 2] = False                   # robot 1 reported failed one row late: that row is off
    offset = payload_offset(_log(robots, plate, late), setup)
    assert offset[5] > 0.01 and np.allclose(np.delete(offset, 5), 0.0, atol=1e-12)


def test_with_every_robot_failed_the_offset_is_taken_on_all_of_them():
    robots, plate = _rigid()
    active = np.zeros((8, 5), dtype=bool)
    active[3:, 1:] = True                  # all four fail at row 3 (and the robots go on rigidly)
    log = _log(robots, plate, active)
    assert np.allclose(payload_offset(log, _setup([0, 1, 2, 3])), 0.0, atol=1e-12)
    log["payload_pose"][6, :2] += [0.06, -0.08]
    offset = payload_offset(log, _setup([0, 1, 2, 3]))
    assert np.isclose(offset[6], 0.1) and np.allclose(np.delete(offset, 6), 0.0, atol=1e-12)
