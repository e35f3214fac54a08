"""The two simulator-free plants in detail: what the ideal world's robots face and report when their
references stay or move (headings wrapped, speeds along the heading), what the kinematic world's
odometry says, and that neither hands out its own state to be changed by a caller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.angles import wrap_angle
from testbed.worlds import IdealWorld, KinematicWorld, unicycle_step
from testbed.worlds.kinematic import RobotStates


def test_an_ideal_robot_whose_reference_stays_keeps_its_heading_and_one_that_moves_faces_its_way():
    world = IdealWorld(np.array([[0.0, 0.0, 0.3], [1.0, 1.0, -2.0], [0.0, 5.0, 1.0], [0.0, 7.0, 1.0]]), 0.1)
    # robot 0 stays; robot 1 moves 1 mm down (−y); robot 2 by 1e-13 m (not a move), robot 3 by 1e-11 m (one)
    target = np.array([[0.0, 0.0], [1.0, 1.0 - 1e-3], [1e-13, 5.0], [1e-11, 7.0]])
    world.actuate(np.zeros(4), np.zeros(4), target)
    world.advance()
    state = world.sense()
    np.testing.assert_allclose(state.heading, [0.3, -0.5 * math.pi, 1.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(state.velocity, [[0.0, 0.0], [0.0, -1e-2], [1e-12, 0.0], [1e-10, 0.0]], rtol=1e-12,
                               atol=1e-18)
    np.testing.assert_allclose(state.omega, [0.0, (2.0 - 0.5 * math.pi) / 0.1, 0.0, -1.0 / 0.1], rtol=1e-12)
    # the speed along the heading: the way robot 1 went, forward; robot 2 sideways to a tiny step
    np.testing.assert_allclose(world.odometry_speed(), [0.0, 1e-2, 1e-12 * math.cos(1.0), 1e-10], rtol=1e-12, atol=1e-18)


def test_an_ideal_robot_turning_across_pi_reports_the_short_way_round():
    world = IdealWorld(np.array([[0.0, 0.0, 3.0]]), 0.5)
    world.actuate(np.zeros(1), np.zeros(1), [[math.cos(-3.0), math.sin(-3.0)]])   # 2π − 6 rad to the left
    world.advance()
    assert world.sense().omega[0] == pytest.approx(wrap_angle(-6.0) / 0.5, rel=1e-12)
    assert world.sense().omega[0] > 0


def test_the_kinematic_odometry_is_the_commanded_speed_and_a_flat_start_is_one_row_per_robot():
    world = KinematicWorld([0.0, 0.0, 0.0, 1.0, 2.0, 0.5], 1)
    assert world.num_robots == 2 and world.control_dt == 1.0 and type(world.control_dt) is float
    world.actuate(np.array([0.2, -0.1]), np.array([0.0, 0.5]), None)
    world.advance()
    np.testing.assert_array_equal(world.odometry_speed(), [0.2, -0.1])
    state = world.sense()
    np.testing.assert_array_equal(state.omega, [0.0, 0.5])
    np.testing.assert_allclose(state.velocity[1], -0.1 * np.array([math.cos(1.0), math.sin(1.0)]), rtol=1e-15)


@pytest.mark.parametrize("make", [KinematicWorld, IdealWorld], ids=["kinematic", "ideal"])
def test_what_a_world_hands_out_is_a_copy_and_it_carries_no_payload(make):
    world = make(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), 0.1)
    v, omega = np.array([0.1, 0.2]), np.array([0.3, 0.4])
    world.actuate(v, omega, np.array([[0.01, 0.0], [1.02, 0.0]]))
    v[:], omega[:] = 9.0, 9.0                      # the caller's arrays change after actuate
    world.advance()
    state = world.sense()
    expected = (state.pose.copy(), state.velocity.copy(), state.omega.copy(), world.odometry_speed())
    state.pose[:] = 5.0
    state.velocity[:] = 5.0
    state.omega[:] = 5.0
    world.odometry_speed()[:] = 5.0
    again = world.sense()
    for before, now in zip(expected, (again.pose, again.velocity, again.omega, world.odometry_speed())):
        np.testing.assert_array_equal(before, now)
    assert np.all(np.abs(again.pose[:, 0] - [0.01, 1.02]) < 0.02)       # moved by its own commands, not by 9
    assert (world.payload_pose(), world.payload_contacts(), world.payload_dropped()) == (None, None, None)
    world.close()


def test_robot_states_name_the_columns_of_the_pose():
    state = RobotStates(np.array([[1.0, 2.0, 0.5], [3.0, 4.0, -0.5]]), np.zeros((2, 2)), np.zeros(2))
    assert state.position.tolist() == [[1.0, 2.0], [3.0, 4.0]] and state.heading.tolist() == [0.5, -0.5]


def test_an_integer_start_pose_moves_by_fractions_of_a_metre():
    """A start given in whole metres must not make the plant's state integer (each step would round)."""
    world = KinematicWorld([[0, 0, 0], [1, 2, 0]], 0.1)
    world.actuate(np.array([0.3, 0.2]), np.array([0.0, 0.0]), None)
    world.advance()
    np.testing.assert_allclose(world.sense().pose[:, 0], [0.03, 1.02], rtol=1e-14)


def test_a_turn_of_exactly_two_radians_in_one_step_stays_on_its_circle():
    """ω dt / 2 = 1 exactly: the chord factor is sin(1) / 1 there, like anywhere but at 0."""
    pose = unicycle_step(np.array([[0.0, 0.0, 0.0]]), np.array([2.0]), np.array([4.0]), 0.5)
    # radius v / ω = 0.5 m about (0, 0.5); after 2 rad the robot is at 0.5 (sin 2, 1 − cos 2)
    np.testing.assert_allclose(pose[0, :2], [0.5 * math.sin(2.0), 0.5 * (1.0 - math.cos(2.0))], rtol=0, atol=1e-15)
    assert pose[0, 2] == pytest.approx(2.0, abs=1e-15)


def test_an_ideal_world_before_its_first_target_holds_its_robots_still():
    world = IdealWorld(np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, -0.5]]), 0.1)
    state = world.sense()
    assert state.velocity.shape == (2, 2) and not state.velocity.any() and not state.omega.any()
    world.advance()                                 # no target yet: each stays where it started
    np.testing.assert_array_equal(world.sense().pose, [[1.0, 2.0, 0.5], [-1.0, 0.0, -0.5]])


def test_a_step_of_exactly_the_threshold_is_not_a_move():
    world = IdealWorld(np.array([[0.0, 0.0, 1.0]]), 0.1)
    world.actuate(np.zeros(1), np.zeros(1), [[1e-12, 0.0]])
    world.advance()
    assert world.sense().heading[0] == 1.0


def test_a_kinematic_world_before_its_first_command_stands_still():
    world = KinematicWorld(np.array([[1.0, 2.0, 0.5], [-1.0, 0.0, -0.5]]), 0.1)
    state = world.sense()
    assert state.velocity.shape == (2, 2) and not state.velocity.any() and not state.omega.any()
    assert not world.odometry_speed().any()
    world.advance()
    np.testing.assert_array_equal(world.sense().pose, [[1.0, 2.0, 0.5], [-1.0, 0.0, -0.5]])
