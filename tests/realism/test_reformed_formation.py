"""F rebuilt over the robots left after a failure (``testbed.shapes.formation_over``): the terms it
keeps, not only the offsets it draws. The failed robots have no terms at all (moving them changes
nothing), and the survivors' terms are those of the new shape with the scenario's weights."""

import numpy as np
import pytest

import controllers as C
from testbed.build import prepare
from testbed.scenario import load_scenario
from testbed.shapes import formation_over


def _setup(name, over=None):
    return prepare(load_scenario(name, {"backend": "kinematic", **(over or {})}), np.random.default_rng(0))


@pytest.mark.parametrize("name, over, lone", [("push_line", {}, 1), ("carry_triangle", {"payload.mode": "none"}, 2)],
                         ids=["line", "polygon"])
def test_a_lone_survivor_is_held_at_the_formations_centre_with_unit_weight_and_the_others_count_for_nothing(name, over,
                                                                                                            lone):
    setup = _setup(name, over)
    whole = setup.formation.offsets
    f = formation_over(setup.scenario, setup.formation, [lone])
    centre = whole.mean(axis=0)
    np.testing.assert_allclose(f.anchor[lone], centre, atol=1e-12)
    x = whole.copy()
    x[lone] = centre
    assert f.evaluate(x).value == pytest.approx(0.0, abs=1e-15)
    x[lone] += [0.3, -0.4]                       # 0.5 m off the centre: κ ‖x − a‖² with κ = 1
    assert f.evaluate(x).value == pytest.approx(0.25, rel=1e-12)
    moved = x.copy()
    moved[np.arange(len(x)) != lone] += [4.0, 2.5]   # wherever the failed robots are
    assert f.evaluate(moved).value == pytest.approx(0.25, rel=1e-12)
    assert f.anchor_weight.tolist() == [1.0 if i == lone else 0.0 for i in range(len(x))]
    assert len(f.live_edges) == 0 and not f.leader_weight.any()


def test_a_formation_known_by_distances_only_keeps_the_survivors_leader_distances_and_anchors():
    """No offsets to draw the survivors' shape from (a formation given by its distances only): each
    survivor keeps its own distance to the leader and its anchor, the failed robot keeps neither."""
    setup = _setup("carry_triangle", {"payload.mode": "none"})
    whole = setup.formation
    anchor = np.array([[0.5, 0.0], [0.0, 0.5], [-0.5, 0.0]])
    blind = C.FormationConstraint(3, edges=whole.edges, edge_weight=whole.edge_weight,
                                  edge_sq_length=whole.edge_sq_length, leader_weight=[1.0, 2.0, 3.0],
                                  leader_sq_distance=[0.25, 0.5, 0.75], anchor_weight=[0.5, 0.25, 0.125],
                                  anchor=anchor)
    for survivors in ([0, 2], [2]):
        f = formation_over(setup.scenario, blind, survivors)
        keep = np.isin(np.arange(3), survivors)
        np.testing.assert_array_equal(f.leader_weight, np.where(keep, [1.0, 2.0, 3.0], 0.0))
        np.testing.assert_array_equal(f.leader_sq_distance, [0.25, 0.5, 0.75])
        np.testing.assert_array_equal(f.anchor_weight, np.where(keep, [0.5, 0.25, 0.125], 0.0))
        np.testing.assert_array_equal(f.anchor, anchor)
        assert len(f.live_edges) == 0 and f.offsets is None and f.num_robots == 3


@pytest.mark.parametrize("name", ["carry_triangle", "carry_square_obstacles"], ids=["polygon", "offsets"])
def test_with_no_robot_left_f_has_no_terms(name):
    """Every robot failed (survivors given as a plain empty list): nothing is left to keep in shape,
    F is zero wherever the robots are."""
    setup = _setup(name, {"payload.mode": "none"})
    f = formation_over(setup.scenario, setup.formation, [])
    x = np.random.default_rng(0).normal(size=(f.num_robots, 2))
    assert f.evaluate(x).value == 0.0 and len(f.live_edges) == 0
    assert not f.leader_weight.any() and not f.anchor_weight.any()


@pytest.mark.parametrize("axis", ["lateral", "along"])
def test_a_line_closes_up_along_its_own_axis_about_where_the_whole_line_was(axis):
    """Pushers sit behind the crate (the line's centre is off the leader): the two left close up to
    the spacing along the line's axis, centred where the three were."""
    setup = _setup("push_line", {"robots.count": 3, "formation.spacing": 0.45, "formation.axis": axis})
    whole = setup.formation.offsets
    assert abs(whole.mean(axis=0)).max() > 0.3                       # off the origin
    f = formation_over(setup.scenario, setup.formation, [0, 2])
    pair = f.offsets[[0, 2]]
    np.testing.assert_allclose(pair.mean(axis=0), whole.mean(axis=0), atol=1e-12)
    gap = pair[1] - pair[0]
    along_axis = 0 if axis == "along" else 1
    assert abs(gap[along_axis]) == pytest.approx(0.45) and gap[1 - along_axis] == pytest.approx(0.0, abs=1e-12)


def test_explicit_offsets_keep_the_pair_terms_among_the_survivors_only():
    setup = _setup("carry_square_obstacles", {"payload.mode": "none"})
    survivors = [0, 2, 3]
    f = formation_over(setup.scenario, setup.formation, survivors)
    assert {tuple(sorted(e)) for e in f.live_edges.tolist()} == {(0, 2), (0, 3), (2, 3)}
    x = setup.formation.offsets.copy()
    x[1] += [3.0, 1.0]                                   # the failed robot, anywhere
    assert f.evaluate(x).value == pytest.approx(0.0, abs=1e-20)
    x[3] += [0.1, 0.0]                                   # a survivor out of place: the pair terms see it
    assert f.evaluate(x).value > 1e-4


def test_the_survivors_keep_their_leader_terms_and_a_swap_keeps_its_anchors():
    square = _setup("carry_square_obstacles", {"payload.mode": "none"})
    whole = square.formation.offsets
    f = formation_over(square.scenario, square.formation, [0, 2, 3])
    want = C.from_offsets(whole[[0, 2, 3]])
    np.testing.assert_array_equal(f.leader_weight, [want.leader_weight[0], 0.0, *want.leader_weight[1:]])
    np.testing.assert_allclose(f.leader_sq_distance[[0, 2, 3]], (whole[[0, 2, 3]] ** 2).sum(axis=1), rtol=1e-12)
    shifted = whole + [0.2, 0.0]                         # the shape kept, off the leader: the leader terms see it
    assert f.evaluate(shifted).value > 1e-4
    lone = formation_over(square.scenario, square.formation, [2])
    np.testing.assert_array_equal(lone.offsets, whole)   # the slots drawn as they were
    assert lone.leader_weight.tolist() == [0.0, 0.0, square.formation.leader_weight[2], 0.0]

    swap = _setup("swap", {"robots.count": 4, "safety.type": "none"})
    f = formation_over(swap.scenario, swap.formation, [0, 1, 3])
    np.testing.assert_array_equal(f.anchor[[0, 1, 3]], swap.formation.anchor[[0, 1, 3]])
    assert f.anchor_weight.tolist() == [1.0, 1.0, 0.0, 1.0]
    x = swap.formation.anchor.copy()
    x[3] += [0.3, 0.4]                                   # 0.5 m off its slot: κ ‖x − a‖² = 0.25
    assert f.evaluate(x).value == pytest.approx(0.25, rel=1e-12)
