"""A robot node's one-row tracker call gives the batched call's numbers bit for bit, and the world's
odometry decodes to its own numbers exactly (what makes a lockstep run equal the in-process run)."""

import copy
import math

import numpy as np
import pytest

from testbed import build
from testbed.ros2.encoding import heading_quaternion, to_world, yaw
from testbed.ros2.rows import RowTracker
from testbed.scenario import load_scenario

TRACKERS = [
    ("paper_fig2", []),                                   # the paper's tracker, a round obstacle in reach
    ("carry_doorway", []),                                # the paper's tracker, box obstacles (walls)
    ("carry_triangle", ["tracker.type=kanayama"]),
    ("carry_triangle", ["tracker.type=proportional"]),
    ("carry_square_obstacles", ["tracker.type=kanayama", "tracker.obstacle_distance=0.6"]),
]


@pytest.mark.parametrize("name, overrides", TRACKERS)
def test_one_row_calls_equal_the_batched_rows(name, overrides):
    """Each robot node holds its own tracker (a stateful one, like Kanayama's, keeps its own row's
    state) and calls it on its row every step: over a run of steps, the same numbers bit for bit."""
    scenario = load_scenario(name, overrides)
    batched = build.prepare(scenario, np.random.default_rng(scenario.seed)).tracker
    m = 12
    rows = [RowTracker(copy.deepcopy(batched), i) for i in range(m)]
    rng = np.random.default_rng(7)
    pose = np.column_stack([rng.uniform(-1, 5, (m, 2)), rng.uniform(-math.pi, math.pi, m)])
    for _ in range(20):
        pose = pose + np.column_stack([rng.normal(0, 0.05, (m, 2)), rng.normal(0, 0.1, m)])
        pose[:, 2] = np.remainder(pose[:, 2] + math.pi, 2 * math.pi) - math.pi
        velocity, ref_velocity = rng.normal(0, 0.3, (m, 2)), rng.normal(0, 0.3, (m, 2))
        ref_position = pose[:, :2] + rng.normal(0, 0.5, (m, 2))
        v, omega = (np.asarray(a) for a in batched.command(pose, velocity, ref_position, ref_velocity))
        for i, row in enumerate(rows):
            got = row.command(pose[i], velocity[i], ref_position[i], ref_velocity[i])
            assert got == (v[i], omega[i]), (i, got, (v[i], omega[i]))


def test_every_wrapped_heading_has_an_exact_quaternion():
    rng = np.random.default_rng(3)
    headings = [*rng.uniform(-math.pi, math.pi, 3000), math.pi, -math.pi, 0.0, 1e-300, -1e-12, math.pi / 2]
    for theta in headings:
        (x, y, z, w), exact = heading_quaternion(theta)
        assert exact and yaw(x, y, z, w) == theta
        assert abs(math.hypot(x, y, z, w) - 1.0) < 1e-15 and abs(y) < 2e-8   # a unit, planar quaternion


def test_a_heading_outside_pi_is_sent_nearest_and_marked_inexact():
    (x, y, z, w), exact = heading_quaternion(math.pi + 0.25)
    assert not exact
    assert yaw(x, y, z, w) == pytest.approx(-math.pi + 0.25, abs=1e-12)


def test_body_twist_turns_into_the_world_frame():
    assert to_world(math.pi / 2, 1.0, 0.0) == pytest.approx((0.0, 1.0), abs=1e-15)
    assert to_world(0.3, 0.0, 2.0) == pytest.approx((-2.0 * math.sin(0.3), 2.0 * math.cos(0.3)))
