"""A failed robot (beyond the paper): F rebuilt over the robots left, and the others go round it."""

import math

import numpy as np
import pytest

from testbed.build import prepare
from testbed.realism.faults import DETOUR_MARGIN, DETOUR_STEP_RAD, FAILED_REACH_M, FaultSchedule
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
    references = np.array([[1.2, 0.0], [0.0, 0.0], [1.0, 0.0]])     # the back one must pass it, the front one not
    out = s.detour(references, positions, keep_out_m=1.0)
    np.testing.assert_array_equal(out[2], references[2])
    assert np.hypot(*out[0]) == pytest.approx(1.0)                       # inside the circle: a point on it
    angle = math.atan2(out[0, 1], out[0, 0])
    # a step round short enough that its way leads outwards: arccos(0.6 / 1.0) − 0.1
    assert abs(math.remainder(angle - math.pi, 2 * math.pi)) == pytest.approx(math.acos(0.6) - 0.1)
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


def test_a_robot_straight_behind_goes_round_on_the_formations_side():
    """Robot 1 is straight behind the failed one, its reference straight ahead beyond it: it goes
    round on the side of the other robots' references (below, then above), π/3 round on its own
    circle (0.6 from the failed robot, outside the 0.5 keep-out). Alone, it goes counter-clockwise."""
    p1, r1 = C + [-0.6, 0.0], C + [0.7, 0.0]
    for side in (-1.0, 1.0):
        s, positions = _around(p1, C + [0.0, 3.0 * side])
        out = s.detour(np.array([C, r1, C + [0.5, 3.0 * side]]), positions, keep_out_m=0.5)
        np.testing.assert_allclose(out[1], _on_circle(math.pi - side * math.pi / 3, 0.6), atol=1e-12)
    s, positions = _around(p1)
    np.testing.assert_allclose(s.detour(np.array([C, r1]), positions, keep_out_m=0.5)[1],
                               _on_circle(math.pi + math.pi / 3, 0.6), atol=1e-12)


def test_a_detour_point_is_a_bounded_step_the_short_way_round_when_the_reference_is_not_across():
    """References less than π/2 round (from the robot, about the failed one) are reached the short
    way, whatever side the formation is on: a step of π/3, or less when the reference's direction is
    nearer. Outside the keep-out the point is on the robot's own circle, at most 1.5 keep-outs out;
    inside, on the keep-out circle. (Robot 3, across, goes the formation's way.) Integer references come back as floats; the input is not changed."""
    p1, r1 = C + [-0.6, 0.0], C + [-0.1, 0.6]        # 80.5° round clockwise: a π/3 step, on its circle
    p2, r2 = C + [-0.2, -0.3], C + [0.4, -0.4]       # inside: 0.36 out, its reference 47° round
    p3, r3 = C + [-1.0, 0.1], C + [0.6, 0.3]         # 1.005 out, across: on the circle of 0.75, the formation's side
    s, positions = _around(p1, p2, p3, C + [0.0, -3.0])
    references = np.array([C, r1, r2, r3, C + [0.0, -3.0]])
    out = s.detour(references, positions, keep_out_m=0.5)
    np.testing.assert_array_equal(out[0], C)                                  # the failed robot's own, as given
    np.testing.assert_allclose(out[1], _on_circle(math.pi - math.pi / 3, 0.6), atol=1e-12)
    here2 = math.atan2(-0.3, -0.2)
    step2 = min(DETOUR_STEP_RAD, max(math.pi / 6, math.acos(math.hypot(0.2, 0.3) / 0.5) - 0.1))
    there2 = math.atan2(-0.4, 0.4)
    assert abs(math.remainder(there2 - here2, 2 * math.pi)) < math.pi / 2
    np.testing.assert_allclose(out[2], _on_circle(here2 + min(step2, math.remainder(there2 - here2, 2 * math.pi))),
                               atol=1e-12)
    here3 = math.atan2(0.1, -1.0)
    np.testing.assert_allclose(out[3], _on_circle(here3 + math.pi / 3, 0.75), atol=1e-12)   # the others are below
    np.testing.assert_array_equal(references[1], r1)
    ints = s.detour(np.array([[1, 2], [1, 3], [1, 2], [1, 3], [1, -1]]), positions, keep_out_m=0.5)
    assert ints.dtype == float


def test_a_reference_inside_the_keep_out_goes_to_the_circle_point_it_is_heading_for():
    """Without velocities, straight out from the failed robot (a reference on it: towards the robot);
    with them, where the reference's motion points (a held reference, velocity 0: straight out)."""
    s, positions = _around(C + [2.0, 2.0], C + [-2.0, 1.0], C + [3.0, 3.0])
    references = np.array([C, C + [0.0, 0.2], C, C + [3.0, 3.0]])
    out = s.detour(references, positions, keep_out_m=0.5)
    np.testing.assert_allclose(out[1], C + [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(out[2], C + 0.5 * np.array([-2.0, 1.0]) / math.sqrt(5.0), atol=1e-12)
    np.testing.assert_array_equal(out[3], references[3])                     # outside: as it was
    velocities = np.array([[0.0, 0.0], [0.3, 0.0], [0.0, 0.0], [0.0, 0.0]])
    ahead = s.detour(references, positions, keep_out_m=0.5, velocities=velocities)
    np.testing.assert_allclose(ahead[1], C + [0.5, 0.0], atol=1e-12)           # heading +x: out on that side
    np.testing.assert_allclose(ahead[2], out[2], atol=1e-12)


def test_no_detour_unless_the_failed_robot_lies_strictly_between_and_strictly_within_the_keep_out():
    """Each case untouched, then one robot behind it that is sent round (so one untouched robot does not
    stop the others being checked): at along = 0 exactly, beyond the reference (along 1.25), a
    straight way passing exactly keep_out from the failed robot."""
    cases = [(C + [0.0, 0.6], C + [1.0, 0.6]),       # along = 0: the failed robot beside the start
             (C + [-1.5, 0.1], C + [-0.7, 0.1]),     # along = 1.25: the reference short of it
             (C + [-1.0, 0.5], C + [1.0, 0.5])]      # the way passes exactly 0.5 off it
    for start, reference in cases:
        behind, behind_ref = C + [-0.6, 0.0], C + [-0.1, 0.6]
        s, positions = _around(start, behind)
        out = s.detour(np.array([C, reference, behind_ref]), positions, keep_out_m=0.5)
        np.testing.assert_array_equal(out[1], reference)
        np.testing.assert_allclose(out[2], _on_circle(math.pi - math.pi / 3, 0.6), atol=1e-12)


def test_blocked_are_the_robots_whose_reference_is_strictly_inside_the_keep_out_of_a_failed_one():
    s, positions = _around(C + [3.0, 0.0], C + [3.0, 1.0], C + [3.0, 2.0], C + [10.0, 0.0])
    s.failed[4] = True
    positions[4, :2] = C + [10.0, 0.0]                                     # a second failed robot, far off
    references = np.array([C, C + [0.3, 0.3], C + [0.5, 0.0], C + [10.0, 0.4], C + [0.1, 0.0]])
    assert s.blocked(references, positions, keep_out_m=0.5).tolist() == [False, True, False, True, False]


def test_the_keep_out_is_the_detour_margin_times_where_the_brake_near_a_failed_robot_acts():
    s = _schedule()
    assert DETOUR_MARGIN > 1.0

    class Tracker:
        obstacle_distance, robot_radius = 0.6, 0.12                          # the scene's d_OA plays no part

    assert s.keep_out_m(Tracker()) == DETOUR_MARGIN * (FAILED_REACH_M + 0.12 + 0.15)
    assert s.keep_out_m(object()) == DETOUR_MARGIN * (FAILED_REACH_M + 0.15 + 0.15)   # a plug-in tracker
    assert isinstance(s.keep_out_m(object()), float)


def test_the_keep_out_boundary_and_a_robot_on_the_failed_one():
    """A reference exactly on the keep-out circle is not inside it: it stays, even with a velocity that
    would move an inside one. A robot beside the failed one (along = 0 exactly) within the keep-out is
    not sent round: the failed one is not ahead. A robot on the failed one's very spot, its reference
    there too and no velocity, has no direction to go out in: its reference stays (finite)."""
    on_circle = C + [0.5, 0.0]
    beside, beside_ref = C + [0.0, 0.3], C + [1.0, 0.3]
    s, positions = _around(C + [3.0, 3.0], beside, C)
    references = np.array([C, on_circle, beside_ref, C])
    velocities = np.array([[0.0, 0.0], [0.0, 0.3], [0.0, 0.0], [0.0, 0.0]])
    with np.errstate(all="raise"):
        out = s.detour(references, positions, keep_out_m=0.5, velocities=velocities)
    np.testing.assert_array_equal(out[1:], references[1:])


def _polar(angle, radius):
    return C + radius * np.array([math.cos(angle), math.sin(angle)])


@pytest.mark.parametrize("here", [2.0, 2.9], ids=["within-the-half-turn", "across-the-pi-cut"])
def test_a_reference_less_than_a_step_round_is_the_detour_points_direction(here):
    """Robot and reference 0.55 from the failed one (outside the 0.5 keep-out), 50° apart
    counter-clockwise: the straight way passes 0.498 from it, so the robot goes round, and the
    reference's direction is nearer than a step (π/3): the point is there, on the robot's circle.
    From 2.9 rad the reference's bearing is past π (atan2 gives −2.51): still 50° the short way."""
    turn = math.radians(50.0)
    s, positions = _around(_polar(here, 0.55), C + [0.0, -3.0])
    out = s.detour(np.array([C, _polar(here + turn, 0.55), C + [0.2, -3.0]]), positions, keep_out_m=0.5)
    np.testing.assert_allclose(out[1], _polar(here + turn, 0.55), atol=1e-12)


def test_across_the_side_is_the_one_nearer_the_others_references_as_points():
    """Straight across (robot behind, reference ahead), the others' references far ahead and below:
    round below, nearer their centroid as a point in the plane (not by its mean coordinate)."""
    s, positions = _around(C + [-0.6, 0.0], C + [10.0, -2.0])
    out = s.detour(np.array([C, C + [0.7, 0.0], C + [10.0, -2.0]]), positions, keep_out_m=0.5)
    np.testing.assert_allclose(out[1], _on_circle(math.pi + math.pi / 3, 0.6), atol=1e-12)


def test_a_reference_exactly_a_quarter_turn_round_is_reached_the_short_way_whatever_the_formation():
    """|turn| = π/2 exactly is not across: clockwise (the short way) to the reference above, a π/3 step,
    though the others' references are below."""
    s, positions = _around(C + [-0.6, 0.0], C + [0.0, -3.0])
    out = s.detour(np.array([C, C + [0.0, 0.6], C + [0.0, -3.0]]), positions, keep_out_m=0.5)
    np.testing.assert_allclose(out[1], _on_circle(math.pi - math.pi / 3, 0.6), atol=1e-12)


def test_a_lone_robot_goes_the_short_way_even_when_it_is_most_of_a_half_turn():
    """No other robot: its reference 2.5 rad round clockwise (the short way, over 2.14 rad) is reached
    clockwise, a π/3 step on its own circle."""
    s, positions = _around(C + [-0.6, 0.0])
    out = s.detour(np.array([C, _polar(math.pi - 2.5, 0.7)]), positions, keep_out_m=0.5)
    np.testing.assert_allclose(out[1], _on_circle(math.pi - math.pi / 3, 0.6), atol=1e-12)
