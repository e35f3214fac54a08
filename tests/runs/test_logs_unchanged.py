"""Every embedded scenario's log is bitwise the same from run to run (issue 29: the moves of the
code leave logs unchanged; ``python -m tools.log_hashes`` compares them across commits).

Each case of ``tools.log_hashes`` (every embedded scenario on its own backend, the pybullet ones
also on kinematic, and the realism stages switched on) runs twice in this process: the second
run would differ if a run left state behind (a module-level cache, a generator shared between
runs) or drew from anything but its own seeded generator.
"""

from __future__ import annotations

import pytest

from testbed.scenario import scenario_library
from tools.log_hashes import cases, run_case

CASES = cases()


def test_the_cases_cover_every_embedded_scenario_and_the_realism_stages():
    sources = {source for _, source, _ in CASES}
    assert sources == set(scenario_library())
    sets = " ".join(s for _, _, case in CASES for s in case)
    for stage in ("faults=", "sensing.estimator=ekf", "communication.delay", "communication.loss"):
        assert stage in sets


@pytest.mark.slow
@pytest.mark.parametrize("name, source, sets", CASES, ids=[c[0] for c in CASES])
def test_a_run_repeated_gives_the_same_log_bit_for_bit(name, source, sets):
    first = run_case(source, sets)
    assert len(first) > 10 and all(":" in h for h in first.values())   # every array, with dtype and shape
    assert run_case(source, sets) == first
