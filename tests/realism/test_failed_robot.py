"""A failed robot (beyond the paper): F rebuilt over the robots left, and the others go round it."""

import math

import numpy as np
import pytest

from testbed.build import prepare
from testbed.realism.faults import FaultSchedule
from testbed.scenario import Fault, load_scenario
from testbed.shapes import formation_over


def _setup(name, over):
    return prepare(load_scenario(name, {"backend": "kinematic", "payload.mode": "none", **over}),
                   np.random.default_rng(0))


def test_a_polygon_of_five_reforms_as_a_square_of_the_same_side_over_the_four_left():
    setup = _setup("carry_triangle", {"robots.count": 5})
    survivors = np.array([0, 1, 3, 4])
    f = formation_over(setup.scenario, setup.formation, survivors)
    square = f.offsets[survivors]
    assert f.evaluate(f.offsets).value == pytest.approx(0.0, abs=1e-12)
    sides = np.sort(np.hypot(*(square - np.roll(square, 1, axis=0)).T))
    np.testing.assert_allclose(sides, 1.0, atol=1e-9)                          # formation.side
    np.testing.assert_allclose(square.mean(axis=0), setup.formation.offsets.mean(axis=0), atol=1e-9)
    assert 2 not in f.live_edges and f.leader_weight[2] == 0 and f.anchor_weight[2] == 0   # robot 2 is out of F
    x = f.offsets.copy()
    x[2] += [5.0, -3.0]                                                         # wherever it is
    assert f.evaluate(x).value == pytest.approx(0.0, abs=1e-12) and f.shape_error(x) < 1e-9


def test_pushers_close_up_behind_the_crate_and_explicit_offsets_keep_the_survivors_places():
    push = prepare(load_scenario("push_line", {"backend": "kinematic"}), np.random.default_rng(0))
    f = formation_over(push.scenario, push.formation, np.array([1]))
    np.testing.assert_allclose(f.offsets[1], push.formation.offsets.mean(axis=0), atol=1e-12)  # behind the centre
    line = _setup("push_line", {"robots.count": 3, "formation.spacing": 0.45})
    f = formation_over(line.scenario, line.formation, np.array([0, 2]))
    assert np.hypot(*(f.offsets[0] - f.offsets[2])) == pytest.approx(0.45)   # closed up to the spacing
    square = _setup("carry_square_obstacles", {})
    f = formation_over(square.scenario, square.formation, np.array([0, 2, 3]))
    np.testing.assert_array_equal(f.offsets[[0, 2, 3]], square.formation.offsets[[0, 2, 3]])


def _schedule(m=3):
    s = FaultSchedule((Fault(type="fail", robot=1, at=0.0),), m, 0.03, 0.2, 0.15, np.random.default_rng(0))
    s.failed[1] = True
    return s


def test_only_a_robot_with_the_failed_one_between_it_and_its_reference_is_sent_round_it():
    s = _schedule()
    positions = np.array([[-0.6, 0.0], [0.0, 0.0], [0.6, 0.0]])     # a column along +x, the middle one failed
    references = np.array([[0.7, 0.0], [0.0, 0.0], [1.0, 0.0]])     # the back one must pass it, the front one not
    out = s.detour(references, positions, keep_out_m=1.0)
    np.testing.assert_array_equal(out[2], references[2])
    assert np.hypot(*out[0]) == pytest.approx(1.0)                       # on the circle round the failed robot
    angle = math.atan2(out[0, 1], out[0, 0])
    assert abs(math.remainder(angle - math.pi, 2 * math.pi)) == pytest.approx(math.pi / 3)   # a step round it
    blocked = s.blocked(np.array([[-0.3, 0.0], [0.0, 0.0], [1.5, 0.0]]), positions, keep_out_m=1.0)
    assert blocked.tolist() == [True, False, False]                      # the failed robot itself is not "blocked"


C = np.array([1.0, 2.0])   # the failed robot, off the origin on both axes


def _around(*robots, m=None):
    """A schedule with robot 0 failed at C and the others at ``robots`` (x, y, heading: the loop's poses)."""
    s = _schedule(m or len(robots) + 1)
    s.failed[:] = False
    s.failed[0] = True
    positions = np.array([[*C, 0.3], *[[x, y, 0.0] for x, y in robots]])
    return s, positions


def _on_circle(angle, radius=0.5):
    return C + radius * np.array([math.cos(angle), math.sin(angle)])


def test_a_detour_point_is_on_the_keep_out_circle_a_bounded_step_round_from_the_robot_towards_its_reference():
    """Three robots must pass the failed one (it lies between each and its reference, closer than the
    keep-out to the straight way): the first, whose reference is nearly straight across, steps π/3
    clockwise (its reference's side); the second, straight across, steps π/3 counter-clockwise (the
    tie's side); the third, whose reference lies less than π/3 round, goes straight to the circle
    point in its reference's direction. Integer references come back as floats."""
    p1, r1 = C + [-1.0, 0.1], C + [1.0, 0.3]
    p2, r2 = C + [-0.6, 0.0], C + [0.7, 0.0]
    p3, r3 = C + [-0.1, 0.49], C + [0.1, 0.49]
    s, positions = _around(p1, p2, p3)
    references = np.array([C, r1, r2, r3])
    out = s.detour(references, positions, keep_out_m=0.5)
    np.testing.assert_array_equal(out[0], C)                                  # the failed robot's own, as given
    here1 = math.atan2(0.1, -1.0)
    np.testing.assert_allclose(out[1], _on_circle(here1 - math.pi / 3), atol=1e-12)
    np.testing.assert_allclose(out[2], _on_circle(math.pi + math.pi / 3), atol=1e-12)
    np.testing.assert_allclose(out[3], _on_circle(math.atan2(0.49, 0.1)), atol=1e-12)
    np.testing.assert_array_equal(references[1], r1)                          # the input is not changed
    # the bearings 3.9 rad apart, more than π one way: the short way round is clockwise
    p4, r4 = _on_circle(-2.9, 1.0), _on_circle(1.0, 1.0)
    s4, positions4 = _around(p4)
    out4 = s4.detour(np.array([C, r4]), positions4, keep_out_m=0.5)
    np.testing.assert_allclose(out4[1], _on_circle(-2.9 - math.pi / 3), atol=1e-12)
    ints = s.detour(np.array([[1, 2], [3, 2], [3, 2], [3, 2]]), positions, keep_out_m=0.5)
    assert ints.dtype == float and not np.array_equal(ints[2], [3.0, 2.0])


def test_no_detour_unless_the_failed_robot_lies_strictly_between_and_strictly_within_the_keep_out():
    """Each case untouched, then one robot behind it that is sent round (so one untouched robot does not
    stop the others being checked): at along = 0 and = 1 exactly, beyond the reference (along 1.25), a
    straight way passing exactly keep_out from the failed robot, a robot on its reference."""
    cases = [(C + [0.0, 0.3], C + [1.0, 0.3]),       # along = 0: the failed robot beside the start
             (C + [-1.0, 0.3], C + [0.0, 0.3]),      # along = 1: beside the reference
             (C + [-1.0, 0.1], C + [-0.2, 0.1]),     # along = 1.25: the reference short of it
             (C + [-1.0, 0.5], C + [1.0, 0.5]),      # the way passes exactly 0.5 off it
             (C + [-0.3, 0.0], C + [-0.3, 0.0])]     # at its reference: no way at all
    for start, reference in cases:
        behind, behind_ref = C + [-0.6, 0.0], C + [0.7, 0.0]
        s, positions = _around(start, behind)
        out = s.detour(np.array([C, reference, behind_ref]), positions, keep_out_m=0.5)
        np.testing.assert_array_equal(out[1], reference)
        np.testing.assert_allclose(out[2], _on_circle(math.pi + math.pi / 3), atol=1e-12)


def test_blocked_are_the_robots_whose_reference_is_strictly_inside_the_keep_out_of_a_failed_one():
    s, positions = _around(C + [3.0, 0.0], C + [3.0, 1.0], C + [3.0, 2.0], C + [10.0, 0.0])
    s.failed[4] = True
    positions[4, :2] = C + [10.0, 0.0]                                     # a second failed robot, far off
    references = np.array([C, C + [0.3, 0.3], C + [0.5, 0.0], C + [10.0, 0.4], C + [0.1, 0.0]])
    assert s.blocked(references, positions, keep_out_m=0.5).tolist() == [False, True, False, True, False]


def test_the_keep_out_is_the_detour_margin_times_where_the_avoidance_acts():
    from testbed.realism.faults import DETOUR_MARGIN

    s = _schedule()
    assert DETOUR_MARGIN > 1.0

    class Tracker:
        obstacle_distance, robot_radius = 0.4, 0.12

    assert s.keep_out_m(Tracker()) == DETOUR_MARGIN * (0.4 + 0.12 + 0.15)
    Tracker.obstacle_distance = 0.0                                         # no avoidance: two radii
    assert s.keep_out_m(Tracker()) == DETOUR_MARGIN * (2 * 0.15 + 0.12 + 0.15)
    Tracker.obstacle_distance = -1.0
    assert s.keep_out_m(Tracker()) == DETOUR_MARGIN * (2 * 0.15 + 0.12 + 0.15)
    assert s.keep_out_m(object()) == DETOUR_MARGIN * (2 * 0.15 + 0.15 + 0.15)   # a plug-in tracker
    assert isinstance(s.keep_out_m(object()), float)
