"""Each formation shape's offsets, edges and pair distances (``testbed.shapes.formation_offsets``),
read from the scenario's own fields: the side, the spacing and axis, the grid's rows (by default the
largest divisor of the count up to its square root: as square as the count allows), the swap layout,
explicit offsets; the count checks that refuse a shape the robots cannot fill; and F over the graph
the scenario names (complete, nearest neighbours, the grid's own) with its weights."""

import numpy as np
import pytest

import controllers as C
from controllers.formation import grid_edges, grid_offsets, line_offsets, polygon_offsets
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario
from testbed.shapes import build_formation, formation_offsets, swap_layout


def _offsets(count, **formation):
    return formation_offsets(load_scenario("paper_fig2", {"robots.count": count, "formation": formation}))


@pytest.mark.parametrize("count, rows", [(12, 3), (16, 4), (7, 1), (18, 3), (2, 1)],
                         ids=["twelve", "sixteen", "prime", "eighteen", "two"])
def test_a_grid_without_rows_is_as_square_as_the_count_allows(count, rows):
    offsets, edges, distances = _offsets(count, shape="grid", spacing=0.7)
    np.testing.assert_array_equal(offsets, grid_offsets(rows, count // rows, 0.7))
    np.testing.assert_array_equal(edges, grid_edges(rows, count // rows))
    assert distances is None


def test_a_grid_of_given_rows_takes_them_or_is_refused_when_the_count_does_not_fill_them():
    offsets, edges, _ = _offsets(12, shape="grid", spacing=0.7, rows=2)
    np.testing.assert_array_equal(offsets, grid_offsets(2, 6, 0.7))
    np.testing.assert_array_equal(edges, grid_edges(2, 6))
    with pytest.raises(ScenarioError) as caught:
        _offsets(12, shape="grid", spacing=0.7, rows=5)
    assert (caught.value.field_path, caught.value.message) == ("formation.rows", "12 robots do not fill 5 rows")


@pytest.mark.parametrize("axis", ["lateral", "along"])
def test_a_line_polygon_and_swap_use_the_count_and_their_own_fields(axis):
    offsets, edges, distances = _offsets(5, shape="line", spacing=0.65, axis=axis)
    np.testing.assert_array_equal(offsets, line_offsets(5, 0.65, axis=axis))
    assert edges is None and distances is None
    np.testing.assert_array_equal(_offsets(5, shape="polygon", side=1.3)[0], polygon_offsets(5, 1.3))
    np.testing.assert_array_equal(_offsets(6, shape="swap", spacing=3.5)[0], swap_layout(6, 3.5)[0])


def test_a_polygon_of_two_is_two_robots_a_side_apart_and_of_one_is_refused():
    offsets = _offsets(2, shape="polygon", side=0.9)[0]
    assert np.hypot(*(offsets[0] - offsets[1])) == pytest.approx(0.9)
    with pytest.raises(ScenarioError) as caught:
        _offsets(1, shape="polygon", side=0.9)
    assert caught.value.field_path == "robots.count"


def test_explicit_offsets_are_taken_as_given_one_row_per_robot():
    rows = [[0.5, 0.25], [-0.5, 0.0], [0.0, -0.75]]
    offsets, edges, distances = _offsets(3, shape="offsets", offsets=rows)
    assert offsets.dtype == np.float64 and offsets.tolist() == rows and edges is None and distances is None
    for given, field, message in ((None, "formation.offsets", "shape: offsets needs the offsets"),
                                  (rows[:2], "formation.offsets", "has 2 rows for 3 robots")):
        with pytest.raises(ScenarioError) as caught:
            _offsets(3, shape="offsets", offsets=given)
        assert (caught.value.field_path, caught.value.message) == (field, message)


def _built(count, **formation):
    scenario = load_scenario("paper_fig2", {"robots.count": count, "formation": formation})
    offsets, edges, distances = formation_offsets(scenario)
    return build_formation(scenario, offsets, edges, distances), offsets


def test_f_is_read_off_the_offsets_over_the_graph_the_scenario_names_with_its_weights():
    weights = {"pair_weight": 0.5, "leader_weight": 2.0, "normalize_weights": True}
    f, offsets = _built(9, shape="line", spacing=0.5, graph="neighbours", neighbours=2, **weights)
    want = C.from_offsets(offsets, edges=C.nearest_neighbour_graph(offsets, 2), **weights)
    for name in ("edges", "edge_weight", "edge_sq_length", "leader_weight", "leader_sq_distance", "offsets"):
        np.testing.assert_array_equal(getattr(f, name), getattr(want, name), err_msg=name)
    complete, _ = _built(9, shape="line", spacing=0.5, **weights)
    assert len(complete.edges) == 36 and len(f.edges) < 36
    np.testing.assert_array_equal(complete.edge_weight, C.from_offsets(offsets, **weights).edge_weight)
    grid, _ = _built(6, shape="grid", spacing=0.5, graph="neighbours", neighbours=1)   # the grid's own edges
    np.testing.assert_array_equal(grid.edges, grid_edges(2, 3))


def test_the_swap_task_pins_every_robot_to_its_slot():
    """Distances alone are blind to a reflection, which would let the start stand: each robot is
    anchored to its own slot, with no pair or leader terms."""
    f, slots = _built(8, shape="swap", spacing=3.0)
    np.testing.assert_array_equal(f.anchor, slots)
    assert f.anchor_weight.tolist() == [1.0] * 8 and len(f.edges) == 0 and not f.leader_weight.any()
