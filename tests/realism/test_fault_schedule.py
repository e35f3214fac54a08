"""``testbed.realism.faults.FaultSchedule`` on its own, without a world or a run: when each fault is
active, what a failed robot reports and how the others see it, what the wheels get. The runs
that show the faults' effects on a plant are in test_faults.py and tests/runs/."""

import numpy as np
import pytest

from testbed.realism.faults import FaultSchedule, fault_label
from testbed.scenario import Fault, ScenarioError


def schedule(*faults, m=3, seed=0):
    return FaultSchedule(tuple(faults), num_robots=m, wheel_radius_m=0.05, track_width_m=0.2, robot_radius_m=0.15,
                         rng=np.random.default_rng(seed))


class World:
    """Records the pybullet-only fault calls."""

    def __init__(self):
        self.calls = []

    def set_wheel_slip(self, robot, wheel, friction):
        self.calls.append(("slip", robot, wheel, friction))

    def set_motor_torque(self, robot, torque):
        self.calls.append(("torque", robot, torque))

    def set_push(self, robot, force):
        self.calls.append(("push", robot, None if force is None else tuple(force)))


def test_labels_name_the_type_and_the_robot_or_the_payload():
    assert fault_label(Fault(type="stall", robot=1, at=0.0)) == "stall r1"
    assert fault_label(Fault(type="push", at=0.0, force=(1.0, 0.0, 0.0))) == "push payload"
    assert fault_label(Fault(type="push", robot=2, at=0.0, force=(1.0, 0.0, 0.0))) == "push r2"
    assert schedule(Fault(type="stall", robot=0, at=1.0)).labels == ["stall r0"]


def test_a_fault_is_active_from_at_until_at_plus_duration_with_step_times_a_hair_off():
    s = schedule(Fault(type="stall", robot=0, at=2.0, duration=1.0))
    dt = 1 / 30
    t60 = sum([dt] * 60)             # ≈ 2.0 in floating point, a few ulp off
    assert not s.update(2.0 - 1e-6, None)[0]
    assert s.update(t60, None)[0] and s.update(2.0, None)[0] and s.update(2.999, None)[0]
    assert not s.update(3.0, None)[0] and not s.update(3.0 - 1e-10, None)[0]   # ends at at + duration
    forever = schedule(Fault(type="stall", robot=0, at=1.0))                    # no duration: to the end
    assert forever.update(1e6, None)[0]
    assert not bool(schedule()) and bool(forever)


def test_a_failed_robot_stays_failed_after_its_duration_and_reports_zero():
    s = schedule(Fault(type="fail", robot=1, at=1.0, duration=0.5))
    rho = np.array([0.1, 0.2, 0.3])
    assert not s.update(0.5, None).any() and s.reports(rho) is rho   # nothing failed: ρ as it is
    s.update(1.0, None)
    assert s.update(5.0, None)[0]                  # a fail is for good, whatever its duration
    assert s.failed.tolist() == [False, True, False]
    np.testing.assert_array_equal(s.reports(rho), [0.1, 0.0, 0.3])
    np.testing.assert_array_equal(rho, [0.1, 0.2, 0.3])       # the measured ρ untouched


def test_the_loop_is_told_once_per_failure_with_the_mask_of_every_robot_failed_so_far():
    """``on_fail`` (the formation re-forms over the robots left) gets the failed mask, a copy, once
    at each robot's failure."""
    s = schedule(Fault(type="fail", robot=1, at=1.0), Fault(type="fail", robot=2, at=2.0))
    told = []
    s.on_fail = told.append
    for t in (0.5, 1.0, 1.5, 2.0, 3.0):
        s.update(t, None)
    assert [mask.tolist() for mask in told] == [[False, True, False], [False, True, True]]
    s.failed[0] = True
    assert told[1].tolist() == [False, True, True]                  # a copy, not the schedule's own


def test_the_others_are_braked_only_as_they_near_a_failed_robot_within_its_reach():
    """The tracker's approach brake, within FAILED_REACH_M of the failed robot's rim (not the scene's
    d_OA): robot 0 heads at it 0.05 m off its rim and is slowed to (0.05 − 0.02) / (0.1 − 0.02) of
    v; robot 1 as close but heading away, and robot 3 heading at it from 0.2 m, keep their v; the
    failed robot's own v is left (its wheels are held by ``actuation``). A second failure brakes too."""
    from testbed.realism.faults import FAILED_REACH_M

    assert FAILED_REACH_M == pytest.approx(0.1)
    s = schedule(Fault(type="fail", robot=2, at=0.0), Fault(type="fail", robot=4, at=1.0), m=5)
    positions = np.array([[-0.35, 0.0], [0.35, 0.0], [0.0, 0.0], [0.0, 0.5], [5.0, 5.0]])
    pose = np.column_stack([positions, [0.0, 0.0, 0.0, -0.5 * np.pi, 0.0]])
    v = np.array([1.0, 1.0, 0.7, 1.0, 0.4])
    s.update(0.0, None)
    out = s.brake(pose, v, positions)
    np.testing.assert_allclose(out, [0.375, 1.0, 0.7, 1.0, 0.4], atol=1e-12)
    np.testing.assert_array_equal(v, [1.0, 1.0, 0.7, 1.0, 0.4])          # the input untouched
    pose[1, :2] = positions[1] = [5.0, 5.35]
    pose[1, 2] = -0.5 * np.pi                                             # heading at robot 4, 0.05 m off
    s.update(1.0, None)
    assert s.brake(pose, v, positions)[1] == pytest.approx(0.375)


def test_a_sensor_dropout_masks_only_its_robot_while_active():
    s = schedule(Fault(type="sensor_dropout", robot=1, at=1.0, duration=1.0), Fault(type="stall", robot=0, at=0.0))
    s.update(0.5, None)
    assert s.dropout() is None
    s.update(1.5, None)
    assert s.dropout().tolist() == [False, True, False]


def test_stall_and_fail_hold_the_commands_at_zero_the_others_untouched():
    s = schedule(Fault(type="stall", robot=0, at=0.0), Fault(type="fail", robot=2, at=0.0, duration=None))
    v, omega = np.array([0.3, 0.2, 0.1]), np.array([1.0, -1.0, 0.5])
    s.update(0.0, None)
    v2, w2 = s.actuation(v, omega)
    np.testing.assert_array_equal(v2, [0.0, 0.2, 0.0])
    np.testing.assert_array_equal(w2, [0.0, -1.0, 0.0])
    np.testing.assert_array_equal(v, [0.3, 0.2, 0.1])          # the tracker's arrays untouched
    idle = schedule(Fault(type="stall", robot=0, at=5.0))
    idle.update(0.0, None)
    assert idle.actuation(v, omega)[0] is v                      # nothing active: the same arrays


def test_wheel_noise_scales_each_wheel_by_one_plus_bias_plus_std_times_a_draw():
    v, omega = np.array([0.3, 0.2]), np.array([1.0, -0.5])
    biased = schedule(Fault(type="wheel_noise", robot=1, at=0.0, bias=0.1, std=0.0), m=2)
    biased.update(0.0, None)
    v2, w2 = biased.actuation(v, omega)
    assert v2[0] == 0.3 and w2[0] == 1.0
    assert v2[1] == pytest.approx(0.2 * 1.1) and w2[1] == pytest.approx(-0.5 * 1.1)
    noisy = schedule(Fault(type="wheel_noise", robot=0, at=0.0, bias=0.0, std=0.2), m=2, seed=7)
    noisy.update(0.0, None)
    v3, w3 = noisy.actuation(v, omega)
    n = np.random.default_rng(7).standard_normal(2)
    half, r = 0.1, 0.05
    left, right = (0.3 - 1.0 * half) / r * (1 + 0.2 * n[0]), (0.3 + 1.0 * half) / r * (1 + 0.2 * n[1])
    assert v3[0] == pytest.approx(0.5 * r * (left + right), rel=1e-12)
    assert w3[0] == pytest.approx(r * (right - left) / (2 * half), rel=1e-12)
    assert v3[1] == 0.2 and w3[1] == -0.5


def test_world_faults_are_switched_on_once_and_off_once():
    world = World()
    s = schedule(Fault(type="wheel_slip", robot=0, at=1.0, duration=1.0, wheel="left", friction=0.1),
                 Fault(type="motor_weak", robot=1, at=1.0, duration=1.0, torque=0.2),
                 Fault(type="push", at=1.5, duration=0.5, force=(5.0, 0.0, 0.0)))
    for t in (0.0, 1.0, 1.2, 1.5, 1.8, 2.0, 2.5):
        s.update(t, world)
    assert world.calls == [("slip", 0, "left", 0.1), ("torque", 1, 0.2), ("push", None, (5.0, 0.0, 0.0)),
                           ("slip", 0, "left", None), ("torque", 1, None), ("push", None, None)]


def test_a_world_fault_on_a_world_without_it_is_refused_naming_faults():
    s = schedule(Fault(type="motor_weak", robot=0, at=0.0, torque=0.2))
    with pytest.raises(ScenarioError) as info:
        s.update(0.0, object())
    assert info.value.field_path == "faults" and "set_motor_torque" in info.value.message


def test_the_masks_are_boolean_and_two_dropouts_mask_both_robots():
    s = schedule(Fault(type="sensor_dropout", robot=0, at=0.0), Fault(type="sensor_dropout", robot=2, at=0.0))
    active = s.update(0.0, None)
    assert active.dtype == bool and s.active.dtype == bool
    mask = s.dropout()
    assert mask.dtype == bool and mask.tolist() == [True, False, True]


def test_an_inactive_fault_listed_first_does_not_hide_an_active_one():
    s = schedule(Fault(type="stall", robot=0, at=5.0), Fault(type="sensor_dropout", robot=1, at=0.0),
                 Fault(type="stall", robot=1, at=0.0))
    s.update(0.0, None)
    v, omega = s.actuation(np.array([0.3, 0.2, 0.1]), np.array([1.0, -1.0, 0.5]))
    assert v.tolist() == [0.3, 0.0, 0.1] and omega.tolist() == [1.0, 0.0, 0.5]


def test_wheel_noise_on_integer_commands_is_not_truncated():
    s = schedule(Fault(type="wheel_noise", robot=0, at=0.0, bias=0.1), m=2)
    s.update(0.0, None)
    v, omega = s.actuation(np.array([1, 0]), np.array([2, 0]))
    assert v[0] == pytest.approx(1.1) and omega[0] == pytest.approx(2.2)


def test_a_push_on_a_robot_names_the_robot():
    world = World()
    schedule(Fault(type="push", robot=2, at=0.0, force=(0.0, 3.0, 0.0))).update(0.0, world)
    assert world.calls == [("push", 2, (0.0, 3.0, 0.0))]


def test_the_brake_takes_integer_commands_and_poses_as_the_failed_robots_places():
    """v = [1, 1, 0] (integers) is braked to a fraction, not truncated or refused; the places may be
    the poses (m, 3), as ``detour`` takes them: the heading column is not a coordinate."""
    s = schedule(Fault(type="fail", robot=2, at=0.0), m=3)
    positions = np.array([[-0.35, 0.0], [3.0, 3.0], [0.0, 0.0]])
    pose = np.column_stack([positions, [0.0, 0.0, 2.0]])
    s.update(0.0, None)
    out = s.brake(pose, np.array([1, 1, 0]), positions)
    assert out.dtype == float and out[0] == pytest.approx(0.375) and out[1] == 1.0
    np.testing.assert_array_equal(s.brake(pose, np.array([1, 1, 0]), pose), out)


def test_a_detour_point_outside_or_on_the_keep_out_is_a_full_step_round_on_its_own_circle():
    """From d ≥ keep-out the point is DETOUR_STEP_RAD round at the robot's own distance (to 1.5 × the
    keep-out); inside, on the keep-out circle, a step under arccos(d / keep-out) − 0.1 that leads
    outwards, never under π/6 and never over DETOUR_STEP_RAD."""
    from testbed.realism.faults import DETOUR_STEP_RAD, FaultSchedule

    step = FaultSchedule._detour_step
    assert step(0.5, 0.5) == (0.5, 0.5, DETOUR_STEP_RAD)
    assert step(0.6, 0.5) == (0.6, 0.6, DETOUR_STEP_RAD) and step(1.0, 0.5) == (1.0, 0.75, DETOUR_STEP_RAD)
    assert step(0.495, 0.5) == (0.495, 0.5, pytest.approx(np.pi / 6))       # arccos(0.99) − 0.1 < π/6
    assert step(0.3, 0.5)[2] == pytest.approx(np.arccos(0.6) - 0.1)           # between the two
    assert step(0.01, 0.5)[2] == DETOUR_STEP_RAD                              # arccos(0.02) − 0.1 > π/3
