"""What the coordinator does after a fault (beyond the paper): the waiting rule does not wait for a
robot a failed one keeps off (``hold_exempt``), a new F is descended from where the virtual
vehicles are (``reform``), and a new path puts the leader on it at s0 (``replan``)."""

import numpy as np
import pytest

import controllers as C
from controllers.coordinator import RESUME_FRACTION

DT = 1 / 48


def _held(hold_error=0.1, **kwargs):
    return C.Coordinator(C.paper_triangle(), C.straight([0, 0], [10, 0]), hold_error=hold_error, **kwargs)


def test_a_robot_kept_off_by_a_failed_one_is_not_waited_for():
    coord = _held(0.1)
    coord.hold_exempt = np.array([False, True, False])
    far_behind = np.array([0.0, 0.5, 0.05])                  # only the exempt robot is past hold_error
    assert not coord.holds(far_behind)
    reference = coord.reference(far_behind)
    assert not reference.holding and reference.s0_dot > 0.0   # the leader goes on (slowed by ρ as the paper's)
    assert coord.holds(np.array([0.0, 0.0, 0.1 + 1e-9]))      # a robot not exempt still holds it
    coord.holding = True                                       # held: resumes when the others are back
    assert coord.holds(np.array([0.0, 0.5, RESUME_FRACTION * 0.1]))
    assert not coord.holds(np.array([0.0, 0.5, 0.999 * RESUME_FRACTION * 0.1]))


def test_every_robot_exempt_or_none_exempt():
    coord = _held(0.1)
    coord.hold_exempt = np.ones(3, bool)                       # no robot to wait for: never held
    assert not coord.holds(np.array([1.0, 1.0, 1.0]))
    coord.holding = True
    assert not coord.holds(np.array([1.0, 1.0, 1.0]))
    coord.holding = False
    coord.hold_exempt = np.zeros(3, bool)                      # none exempt: the rule as without a fault
    assert coord.holds(np.array([0.0, 0.2, 0.0])) and not coord.holds(np.array([0.1, 0.1, 0.1]))
    assert coord.holds(np.array([0.2, 0.0, 0.0]))              # the worst of all three, wherever it is


def test_reform_descends_the_new_formation_from_where_the_virtual_vehicles_are():
    coord = C.Coordinator(C.paper_triangle(), C.straight([0, 0], [10, 0]))
    start = coord.offsets.copy()
    wider = C.regular_polygon(3, 1.5)
    coord.reform(wider)
    assert coord.formation is wider and np.array_equal(coord.offsets, start)      # the vehicles have not moved
    assert coord.formation_value == wider.evaluate(start).value > 0.0             # F is the new one's, there
    before = coord.formation_value
    coord.advance(np.zeros(3), DT)
    assert coord.formation_value < before                                         # and it is descended
    with pytest.raises(ValueError, match="the new formation has 4 robots, the coordinator 3"):
        coord.reform(C.regular_polygon(4, 1.0))
    assert coord.formation is wider


def test_replan_puts_the_leader_on_the_new_path_at_s0_clamped_to_it():
    coord = C.Coordinator(C.paper_triangle(), C.straight([0, 0], [10, 0]), frame="path", s0=2.0)
    offsets = coord.offsets.copy()
    assert np.allclose(coord.leader(), [2.0, 0.0])             # the frame is cached at s0 = 2 on the old path
    north = C.straight([1.0, 1.0], [1.0, 4.0])                 # 3 m long, heading +y
    coord.replan(north, 2.0)                                   # the same s0 on another path
    assert coord.path is north and coord.s0 == 2.0
    assert np.allclose(coord.leader(), [1.0, 3.0], atol=1e-12)  # not the old path's point at s0 = 2
    assert np.allclose(coord.rotation(), [[0.0, -1.0], [1.0, 0.0]], atol=1e-12)
    assert np.array_equal(coord.offsets, offsets)              # the virtual vehicles keep their offsets
    coord.replan(north, 7.5)
    assert coord.s0 == 3.0 and coord.at_end                    # past its end: at its end
    coord.replan(north, -1.0)
    assert coord.s0 == 0.0 and np.allclose(coord.leader(), [1.0, 1.0], atol=1e-12)
    coord.replan(C.straight([0, 0], [5, 0]))                   # s0 defaults to the new path's start
    assert coord.s0 == 0.0 and isinstance(coord.s0, float)


def test_a_single_error_is_every_robots_error():
    """reference(ρ) with one number: each robot's ρ_i is it (ρ_a = m ρ slows the leader, as the rates do)."""
    for hold_error in (None, 0.1):
        coord = _held(hold_error, c0=0.3, initial_offsets=0.9 * C.paper_triangle().offsets)
        one, each = coord.reference(0.05), coord.reference(np.full(3, 0.05))
        assert one.s0_dot == each.s0_dot == 0.3 * np.exp(-3 * 0.05)
        assert np.array_equal(one.s_dot, each.s_dot) and np.array_equal(one.velocity, each.velocity)
        assert one.holding is each.holding is False
        assert coord.reference(0.2).holding is (hold_error is not None)   # past hold_error: every robot is
