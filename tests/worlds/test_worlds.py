"""The simulator-free worlds and the package boundary."""

import math
import subprocess
import sys

import numpy as np
import pytest

from testbed.worlds import IdealWorld, KinematicWorld, unicycle_step


def test_controllers_import_without_pybullet():
    code = "import sys, controllers, controllers.tracking, controllers.coordinator; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_unicycle_step_is_the_exact_integral_for_constant_commands():
    rng = np.random.default_rng(0)
    pose = np.column_stack([rng.normal(size=(50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    v, omega = rng.normal(0, 0.5, 50), np.concatenate([rng.normal(0, 2.0, 45), np.zeros(5)])
    dt = 0.2
    exact = unicycle_step(pose, v, omega, dt)
    fine = pose.copy()
    n = 20000
    for _ in range(n):   # midpoint rule with tiny steps converges to the true integral
        mid = fine[:, 2] + 0.5 * omega * dt / n
        fine[:, 0] += v * dt / n * np.cos(mid)
        fine[:, 1] += v * dt / n * np.sin(mid)
        fine[:, 2] += omega * dt / n
    assert np.allclose(exact[:, :2], fine[:, :2], atol=1e-9)
    assert np.allclose(np.cos(exact[:, 2] - fine[:, 2]), 1.0)


def test_unicycle_arc_stays_on_its_circle():
    pose = np.array([[0.0, 0.0, 0.0]])
    for _ in range(100):
        pose = unicycle_step(pose, np.array([0.5]), np.array([1.0]), 0.1)
        # v/ω = 0.5 m radius about (0, 0.5)
        assert np.hypot(pose[0, 0], pose[0, 1] - 0.5) == pytest.approx(0.5, abs=1e-12)


def test_kinematic_world_reports_the_velocity_it_moves_with():
    world = KinematicWorld(np.array([[0.0, 0.0, np.pi / 2]]), 0.1)
    world.actuate(np.array([0.3]), np.array([0.0]), None)
    world.advance()
    state = world.sense()
    assert np.allclose(state.velocity, [[0.0, 0.3]], atol=1e-12)
    assert np.allclose(state.position, [[0.0, 0.03]])


def test_ideal_world_puts_robots_exactly_on_their_targets():
    world = IdealWorld(np.zeros((2, 3)), 0.5)
    target = np.array([[1.0, 0.0], [0.0, -2.0]])
    world.actuate(np.zeros(2), np.zeros(2), target)
    world.advance()
    state = world.sense()
    assert np.array_equal(state.position, target)
    assert np.allclose(state.heading, [0.0, -np.pi / 2])
    assert np.allclose(state.velocity, target / 0.5)


def test_unicycle_step_without_turning_is_a_straight_line_and_takes_scalars():
    pose = np.array([[1.0, 2.0, 0.7]])
    straight = unicycle_step(pose, np.array([0.5]), np.array([0.0]), 0.2)
    assert np.array_equal(straight[0, :2], [1.0 + 0.1 * math.cos(0.7), 2.0 + 0.1 * math.sin(0.7)])
    assert np.array_equal(unicycle_step(pose, 0.5, 0.0, 0.2), straight)
    tiny = unicycle_step(pose, np.array([0.5]), np.array([1e-12]), 0.2)
    assert np.allclose(tiny[0, :2], straight[0, :2], rtol=0, atol=1e-13)   # turned by ω dt / 2 = 1e-13 rad
