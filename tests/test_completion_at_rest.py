"""The payload's rest condition of completion (testbed.completion) at its exact edge: at rest means
a speed over the step of at most ``completion.payload_speed`` — equal to it still counts."""

import numpy as np
import pytest

from testbed import build
from testbed.completion import CompletionCheck
from testbed.scenario import load_scenario
from testbed.worlds import RobotStates


class World:
    """Robots at ``position`` (headings 0, at rest); the payload at ``payload`` (or none)."""

    def __init__(self, position, payload=None):
        self.position = np.asarray(position, dtype=float)
        self.payload = None if payload is None else np.asarray(payload, dtype=float)

    def sense(self):
        m = len(self.position)
        return RobotStates(np.column_stack([self.position, np.zeros(m)]), np.zeros((m, 2)), np.zeros(m))

    def payload_pose(self):
        return self.payload


class Step:
    def __init__(self, payload_pose):
        self.payload_pose = payload_pose


@pytest.mark.parametrize("moved, done", [(0.0625, True), (np.nextafter(0.0625, 1.0), False)])
def test_a_payload_moving_exactly_at_the_rest_speed_is_at_rest(moved, done):
    """At 8 Hz (dt = 1/8 s, exact in binary) a 0.0625 m move is 0.5 m/s, exactly payload_speed."""
    setup = build.prepare(load_scenario("carry_triangle", {"completion.payload_speed": 0.5, "rates.control_hz": 8}))
    setup.coordinator.s0 = setup.path.length    # the leader at the path end, robots on their references
    before = np.array([0.0, 2.0, 0.1, 0.0, 0.0, 0.0, 1.0])   # x = 0: the move is added without rounding
    after = before.copy()
    after[0] += moved
    check = CompletionCheck(setup, World(setup.coordinator.positions(), after))
    assert check(Step(before)) is done
