"""metrics.json says what the injected faults did: each fault as run with its window and its
effects while active, warnings for faults that did nothing or never came, and the run's worst
shape error and payload offset (a run that ends a success after a fault broke the formation)."""

from __future__ import annotations

import numpy as np
import pytest

from testbed import build
from testbed.metrics import payload_offset
from testbed.runner import run
from testbed.scenario import load_scenario


def _metrics(faults, duration=8.0, **overrides):
    scenario = load_scenario("carry_triangle", {"duration": duration, "recorder.video": False, "faults": faults,
                                                **overrides})
    return run(scenario=scenario, plots=False).metrics


def test_the_payload_offset_is_zero_under_rigid_motion_and_the_slide_otherwise():
    """Robots and plate turned and moved together: offset 0; the plate moved 0.1 m more: 0.1 m."""
    setup = build.prepare(load_scenario("carry_triangle"))
    start = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]])
    plate = np.array([0.5, 0.3])
    angles = np.linspace(0.0, 2.0, 5)
    rotation = np.stack([np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) for a in angles])
    shift = np.c_[np.linspace(0, 3, 5), np.linspace(0, -1, 5)]
    robots = np.einsum("tij,nj->tni", rotation, start) + shift[:, None, :]
    plates = np.einsum("tij,j->ti", rotation, plate) + shift
    pose = np.c_[robots, np.zeros((5, 3, 1))]
    log = {"pose": pose, "payload_pose": np.c_[plates, np.zeros((5, 4)) + [0.3, 0, 0, 1]]}
    assert np.allclose(payload_offset(log, setup), 0.0, atol=1e-12)
    log["payload_pose"][3, :2] += [0.06, -0.08]
    assert np.isclose(payload_offset(log, setup)[3], 0.1)


def test_once_a_robot_failed_the_payload_offset_follows_the_robots_left():
    """Four robots and the plate turn and move together, but robot 0 fails at row 2 and stays
    there: the plate rides the decks of the three left, offset 0 (on all four robots' Kabsch motion
    it would be off by a good part of the 3 m the others went on); then it slides 0.1 m: 0.1 m."""
    setup = build.prepare(load_scenario("carry_square_obstacles", {
        "faults": [{"type": "stall", "robot": 1, "at": 50.0, "duration": 1.0}, {"type": "fail", "robot": 0, "at": 1.0}]}))
    start = np.array([[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]])
    plate = np.array([0.1, -0.05])
    angles = np.linspace(0.0, 1.0, 6)
    rotation = np.stack([np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) for a in angles])
    shift = np.c_[np.linspace(0, 3, 6), np.linspace(0, 1, 6)]
    robots = np.einsum("tij,nj->tni", rotation, start) + shift[:, None, :]
    robots[2:, 0] = robots[2, 0]                                          # failed at row 2: it stays
    plates = np.einsum("tij,j->ti", rotation, plate) + shift
    log = {"pose": np.c_[robots, np.zeros((6, 4, 1))], "payload_pose": np.c_[plates, np.zeros((6, 4)) + [0, 0, 0, 1]],
           "fault_active": np.c_[np.zeros(6, bool), np.arange(6) >= 2]}
    assert np.allclose(payload_offset(log, setup), 0.0, atol=1e-12)
    log["payload_pose"][4, :2] += [0.06, -0.08]
    assert np.isclose(payload_offset(log, setup)[4], 0.1)
    everyone = {**log, "fault_active": np.zeros((6, 2), bool)}              # as if no robot had failed
    assert payload_offset(everyone, setup)[5] > 0.3


@pytest.mark.slow
def test_a_stall_that_breaks_the_formation_is_listed_with_its_window_and_effects():
    """A 3 s stall of robot 1 on carry_triangle under the paper's law (no waiting rule: with
    carry_triangle's hold_error the leader waits and the break stays under 8 cm): the fault as
    run (type, robot, window, 3 s active), the formation broken by more than 10 cm while it
    lasted (≈ 37 cm measured) and the plate slid more than 5 cm (≈ 14 cm); the run's worst
    figures at least those; a fault
    starting after the run's last control step (7.979 s at 48 Hz; one at or after the end is
    refused at validation) is reported never active."""
    m = _metrics([{"type": "stall", "robot": 1, "at": 2.0, "duration": 3.0},
                  {"type": "stall", "robot": 0, "at": 7.99, "duration": 1.0}], **{"coordinator.hold_error": None})
    stall, late = m["faults"]
    assert (stall["type"], stall["robot"], stall["label"], stall["at"], stall["until"]) == ("stall", 1, "stall r1", 2.0,
                                                                                            5.0)
    assert abs(stall["active_s"] - 3.0) <= 1.0 / 48 + 1e-9
    assert stall["shape_error_rise"] > 0.10 and stall["payload_offset_max"] > 0.05 and stall["rho_max"] > 0.10
    assert m["shape_error_max"] >= stall["shape_error_max"] and m["payload_offset_max"] >= stall["payload_offset_max"]
    assert late["active_s"] == 0.0 and late["shape_error_max"] is None
    assert m["warnings"] == ["fault 1 (stall r0) was never active: it starts at 7.99 s and the run ended at "
                             f"{m['sim_time']:g} s"]   # 8 s; shorter under pytest --margins


@pytest.mark.slow
def test_a_push_below_the_friction_limit_is_warned_about():
    """10 N on the 2 kg plate (friction 0.8: ≈ 15.7 N to slide it): nothing moves, and the
    warning says so and names the limit."""
    m = _metrics([{"type": "push", "at": 2.0, "duration": 1.0, "force": [10.0, 0.0, 0.0]}], duration=4.0)
    (push,) = m["faults"]
    assert push["force"] == [10.0, 0.0, 0.0] and push["payload_offset_rise"] < 0.01
    (warning,) = m["warnings"]
    assert "push payload" in warning and "no effect" in warning and "friction limit" in warning and "15.7 N" in warning
