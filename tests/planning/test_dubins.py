"""``testbed.planning.dubins``: Dubins curves whose shortest length is known in closed form; on
random poses the curve ends at the goal, no other word is shorter, and its length is OMPL's
(``DubinsStateSpace.distance``, an independent implementation). The OMPL comparison is also in
test_planning.py, which the mutation selection leaves out (its planner runs take long): a slip in
a word's formula only drops a candidate, which only a reference length can catch."""

import math

import numpy as np
import pytest
from ompl import base as ob

from testbed.planning.dubins import _integrate, _words, dubins_segments, segments_length

R = 0.7


def _end(start, segments):
    return np.array(_integrate(tuple(start), segments))


def test_a_goal_straight_ahead_is_one_straight_segment():
    segments = dubins_segments((1.0, 2.0, math.pi / 2), (1.0, 5.0, math.pi / 2), R)
    assert segments == [(pytest.approx(3.0), 0.0)]


@pytest.mark.parametrize("side, kappa", [(1.0, 1 / R), (-1.0, -1 / R)])
def test_a_u_turn_onto_the_parallel_lane_two_radii_over_is_half_a_circle(side, kappa):
    segments = dubins_segments((0.0, 0.0, 0.0), (0.0, side * 2 * R, math.pi), R)
    assert len(segments) == 1 and segments[0][1] == pytest.approx(kappa)
    assert segments_length(segments) == pytest.approx(math.pi * R)


def test_a_quarter_turn_then_straight():
    """Start at the origin facing +x; goal (R, R + 2) facing +y: a left quarter circle, then 2 m."""
    segments = dubins_segments((0.0, 0.0, 0.0), (R, R + 2.0, math.pi / 2), R)
    assert segments[0][0] == pytest.approx(0.5 * math.pi * R) and segments[0][1] == pytest.approx(1 / R)
    assert segments[1] == (pytest.approx(2.0), 0.0) and len(segments) == 2


def test_integrate_follows_arcs_and_lines():
    np.testing.assert_allclose(_end((0, 0, 0), [(math.pi * R, 1 / R)]), [0.0, 2 * R, math.pi], atol=1e-12)
    np.testing.assert_allclose(_end((1, 1, math.pi / 2), [(2.0, 0.0)]), [1.0, 3.0, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(_end((0, 0, 0), [(0.5 * math.pi * R, -1 / R)]), [R, -R, -math.pi / 2], atol=1e-12)


def test_random_curves_end_at_the_goal_with_the_shortest_valid_word():
    rng = np.random.default_rng(5)
    for _ in range(200):
        start, goal = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        segments = dubins_segments(start, goal, R)
        end = _end(start, segments)
        assert np.hypot(*(end[:2] - goal[:2])) < 1e-6 and abs(math.remainder(end[2] - goal[2], 2 * math.pi)) < 1e-6
        assert all(kappa in (0.0, 1 / R, -1 / R) for _, kappa in segments) and all(s > 0 for s, _ in segments)
        # every candidate word that also ends at the goal is at least as long
        dx, dy = goal[0] - start[0], goal[1] - start[1]
        phi = math.atan2(dy, dx)
        alpha, beta = (start[2] - phi) % (2 * math.pi), (goal[2] - phi) % (2 * math.pi)
        for word, t, p, q in _words(alpha, beta, math.hypot(dx, dy) / R):
            segs = [(n * R, {"L": 1 / R, "R": -1 / R, "S": 0.0}[c]) for c, n in zip(word, (t, p, q)) if n * R > 1e-12]
            e = _end(start, segs)
            if np.hypot(*(e[:2] - goal[:2])) < 1e-6 and abs(math.remainder(e[2] - goal[2], 2 * math.pi)) < 1e-6:
                assert segments_length(segments) <= segments_length(segs) + 1e-9
    assert isinstance(segments_length(segments), float)


@pytest.mark.parametrize("radius", [0.3, 1.0, 2.5])
def test_the_length_is_omplss_for_every_kind_of_pose_pair(radius):
    space = ob.DubinsStateSpace(radius)
    a, b = space.allocState(), space.allocState()
    rng = np.random.default_rng(int(radius * 10))
    poses = [(rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)) for _ in range(300)]
    poses += [(rng.uniform(-3, 3, 3), None) for _ in range(20)]      # close pairs: turns longer than the chord
    poses += [(np.array([1.0, 2.0, 0.3]), np.array([1.0, 2.0, 2.0])), (np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0]))]
    for start, goal in poses:
        if goal is None:
            goal = start + np.concatenate([rng.uniform(-0.5, 0.5, 2) * radius, rng.uniform(-np.pi, np.pi, 1)])
        for state, pose in ((a, start), (b, goal)):
            state.setX(float(pose[0]))
            state.setY(float(pose[1]))
            state.setYaw(float(pose[2]))
        segments = dubins_segments(start, goal, radius)
        assert segments_length(segments) == pytest.approx(space.distance(a, b), abs=1e-6), (start, goal)


@pytest.mark.parametrize("turn", [0.5 * math.pi, -0.5 * math.pi, 1.0, -2.5, 0.75 * math.pi],
                         ids=["quarter-left", "quarter-right", "1-rad-left", "2.5-rad-right", "three-eighths"])
@pytest.mark.parametrize("radius", [0.5, 1.0, 2.0])
def test_a_goal_one_arc_away_is_that_arc_alone(turn, radius):
    """With no straight between LSL's (or RSR's) turns, p² rounds to ±1e-16 and the straight's direction
    to noise; the goal at the end of one arc got a full circle added (or lost the word) before, and a
    curve five times OMPL's length won. The shortest is the arc itself: |turn| · r."""
    side = math.copysign(1.0, turn)
    start = (0.3, -0.2, 0.4)
    centre = (start[0] - side * radius * math.sin(start[2]), start[1] + side * radius * math.cos(start[2]))
    heading = start[2] + turn
    goal = (centre[0] + side * radius * math.sin(heading), centre[1] - side * radius * math.cos(heading), heading)
    segments = dubins_segments(start, goal, radius)
    assert len(segments) == 1 and segments[0][1] == pytest.approx(side / radius)
    assert segments_length(segments) == pytest.approx(abs(turn) * radius, rel=1e-9)
    end = _end(start, segments)
    assert np.hypot(*(end[:2] - goal[:2])) < 1e-9
