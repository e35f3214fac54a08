"""A complete pair graph too large for memory is refused before F is built
(``testbed.shapes.check_pair_count``): m(m − 1)/2 pairs at 400 B each within 4 GiB. 4,634 robots are
10,734,661 pairs (4.29e9 B, under 4 × 2³⁰ = 4.295e9 B), 4,635 are 10,739,295 (over)."""

import numpy as np
import pytest

from controllers.formation import line_offsets
from testbed.errors import ScenarioError
from testbed.scenario import load_scenario
from testbed.shapes import build_formation, check_pair_count


def test_the_largest_complete_graph_that_fits_passes_and_one_robot_more_is_refused_naming_the_largest():
    check_pair_count(4634)
    with pytest.raises(ScenarioError) as caught:
        check_pair_count(4635)
    assert caught.value.field_path == "robots.count"
    assert caught.value.message == ("4635 robots on formation.graph: complete are 10,739,295 pairs, about 4.0 GiB of "
                                    "memory (at most 4 GiB: 4634 robots); use formation.graph: neighbours")


def test_only_a_complete_graph_read_off_the_offsets_is_counted():
    scenario = load_scenario("paper_fig2", {"robots.count": 4635, "formation": {"shape": "line", "spacing": 0.5}})
    offsets = line_offsets(4635, 0.5)
    with pytest.raises(ScenarioError, match="10,739,295 pairs"):
        build_formation(scenario, offsets)
    chain = np.column_stack([np.arange(4634), np.arange(1, 4635)])   # given edges: only those are built
    assert len(build_formation(scenario, offsets, edges=chain).edges) == 4634
    sparse = load_scenario("paper_fig2", {"robots.count": 4635, "formation": {"shape": "line", "spacing": 0.5,
                                                                              "graph": "neighbours"}})
    assert build_formation(sparse, offsets).num_robots == 4635
