"""A formation given by pair distances (``formation.shape: distances``, ``testbed.shapes``): its rows
are checked naming the row and column, a complete set is realized by MDS and an incomplete one by
descent on F from seeded starts (refused when F cannot reach 0), and F is built from the distances
given with the scenario's weights, not re-read off the configuration found."""

import numpy as np
import pytest

import controllers as C
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario
from testbed.shapes import build_formation, formation_offsets

TRIANGLE = [[0, 1, 3.0], [1, 2, 4.0], [0, 2, 5.0]]
# a rhombus of unit sides with one unit diagonal (robots 1 and 3 the apexes; their distance unknown)
RHOMBUS = [[0, 1, 1.0], [1, 2, 1.0], [0, 2, 1.0], [0, 3, 1.0], [2, 3, 1.0]]


def _scenario(rows, leader, **formation):
    return load_scenario("paper_fig2", {"robots.count": len(leader), "formation": {
        "shape": "distances", "distances": rows, "leader_distances": leader, **formation}})


def _pair_distances(offsets, rows):
    return [float(np.hypot(*(offsets[int(i)] - offsets[int(j)]))) for i, j, _ in rows]


def test_complete_distances_are_realized_with_every_distance_and_f_is_built_from_them():
    scenario = _scenario(TRIANGLE, [2.5, 2.5, 2.5], pair_weight=0.5, leader_weight=3.0)
    offsets, edges, distances = formation_offsets(scenario)
    np.testing.assert_allclose(_pair_distances(offsets, TRIANGLE), [3.0, 4.0, 5.0], atol=1e-9)
    np.testing.assert_allclose(np.hypot(*offsets.T), 2.5, atol=1e-9)     # the leader at the origin
    assert edges.tolist() == [[0, 1], [1, 2], [0, 2]] and distances.tolist() == [3.0, 4.0, 5.0]
    f = build_formation(scenario, offsets, edges, distances)
    want = C.rigid_body(edges, distances, [2.5, 2.5, 2.5], num_robots=3, offsets=offsets, pair_weight=0.5,
                        leader_weight=3.0)
    for name in ("edges", "edge_weight", "edge_sq_length", "leader_weight", "leader_sq_distance", "offsets"):
        np.testing.assert_array_equal(getattr(f, name), getattr(want, name), err_msg=name)
    assert f.evaluate(offsets).value == pytest.approx(0.0, abs=1e-18)


def test_an_incomplete_set_is_realized_by_descent_with_every_distance():
    scenario = _scenario(RHOMBUS, [0.5, np.sqrt(3) / 2, 0.5, np.sqrt(3) / 2])   # leader at the diagonal's middle
    offsets, edges, distances = formation_offsets(scenario, np.random.default_rng(3))
    np.testing.assert_allclose(_pair_distances(offsets, RHOMBUS), 1.0, atol=1e-4)
    np.testing.assert_allclose(np.hypot(*offsets.T), [0.5, np.sqrt(3) / 2, 0.5, np.sqrt(3) / 2], atol=1e-4)
    np.testing.assert_array_equal(distances, [1.0] * 5)


def test_distances_no_plane_configuration_has_are_refused_with_the_best_shape_error():
    """The rhombus's four corners are not on one circle, so no leader is 0.8 m from all of them;
    every triangle holds, so only the descent can tell (best shape error 0.04 m, 40× the 1 mm allowed)."""
    with pytest.raises(ScenarioError) as caught:
        formation_offsets(_scenario(RHOMBUS, [0.8] * 4))
    assert caught.value.field_path == "formation.distances"
    assert caught.value.message.startswith("no planar configuration found with these distances (best shape error 0.04")


@pytest.mark.parametrize("rows, leader, field, message", [
    ([[0, 3, 1.0]], [1.0] * 3, "formation.distances.0.1", "robot index must be 0..2, got 3"),
    ([[0, 1, 1.0], [-1, 2, 1.0]], [1.0] * 3, "formation.distances.1.0", "robot index must be 0..2, got -1"),
    ([[0, 1.5, 1.0]], [1.0] * 3, "formation.distances.0.1", "robot index must be 0..2, got 1.5"),
    ([[0, 1, 1.0], [2, 2, 1.0]], [1.0] * 3, "formation.distances.1", "joins robot 2 to itself"),
    ([[0, 1, 0.0]], [1.0] * 3, "formation.distances.0.2", "distance must be > 0, got 0"),
    ([[0, 1, -2.0]], [1.0] * 3, "formation.distances.0.2", "distance must be > 0, got -2"),
    ([], [1.0] * 3, "formation.distances", "shape: distances needs rows [i, j, d_ij]"),
    ([[0, 1, 1.0]], [1.0] * 2, "formation.leader_distances", "shape: distances needs 3 leader distances, got 2"),
    ([[0, 1, 1.0]], None, "formation.leader_distances", "shape: distances needs 3 leader distances, got 0"),
], ids=["index_past_the_end", "negative_index", "fractional_index", "self_pair", "zero", "negative", "no_rows",
        "short_leader", "no_leader"])
def test_a_bad_row_is_refused_naming_its_row_and_column(rows, leader, field, message):
    formation = {"shape": "distances", "distances": rows, "leader_distances": leader}
    scenario = load_scenario("paper_fig2", {"robots.count": 3, "formation": formation})
    with pytest.raises(ScenarioError) as caught:
        formation_offsets(scenario)
    assert (caught.value.field_path, caught.value.message) == (field, message)
