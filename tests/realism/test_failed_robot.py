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
