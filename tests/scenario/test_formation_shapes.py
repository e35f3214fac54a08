"""Each formation shape's offsets, edges and pair distances (``testbed.shapes.formation_offsets``),
read from the scenario's own fields: the side, the spacing and axis, the grid's rows (by default the
largest divisor of the count up to its square root: as square as the count allows), the swap layout,
explicit offsets; and the count checks that refuse a shape the robots cannot fill."""

import numpy as np
import pytest

from controllers.formation import grid_edges, grid_offsets, line_offsets, polygon_offsets
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario
from testbed.shapes import formation_offsets, swap_layout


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
