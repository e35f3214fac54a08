"""--set refusals that walk into a list (testbed.scenario.apply_override): the line says what the key
needed there and what it got."""

import pytest

from testbed.errors import ScenarioError
from testbed.scenario import load_scenario


def test_a_list_item_named_by_something_other_than_an_index_is_refused_quoting_it():
    with pytest.raises(ScenarioError) as caught:
        load_scenario("paper_fig2", {"obstacles.first.radius": 0.5})
    assert str(caught.value) == "paper_fig2: obstacles.first: is a list item: expected an index, got 'first'"
