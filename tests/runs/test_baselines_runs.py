"""The baselines, switched in by ``type:`` alone, finish the shipped scenarios (issue 11's must-show).

Each run is the shipped scenario with one section's type changed and every gain at that type's
defaults, at its natural length (completion needs the whole path), without video.
"""

import pytest

from testbed import load_scenario
from testbed.runner import run


def finish(name, backend, **types):
    overrides = {f"{kind}.type": value for kind, value in types.items()}
    overrides["recorder.video"] = False
    return run(scenario=load_scenario(name, overrides, backend=backend)).metrics


@pytest.mark.parametrize("tracker", ["kanayama", "proportional"])
def test_baseline_trackers_carry_the_plate_along_carry_triangle_on_pybullet(tracker):
    m = finish("carry_triangle", "pybullet", tracker=tracker)
    # completed: leader at the end, every ρ_i and the shape error within 5 cm, plate at rest
    assert m["completed"], m["end_reason"]
    assert m["payload"]["dropped"] is False and m["payload"]["in_goal"]


@pytest.mark.parametrize("tracker", ["kanayama", "proportional"])
def test_baseline_trackers_pass_the_obstacle_of_paper_fig2(tracker):
    m = finish("paper_fig2", "kinematic", tracker=tracker)
    assert m["completed"], m["end_reason"]
    # the kinematic world has no contact: only the tracker's obstacle term keeps the robots off it
    assert m["min_obstacle_clearance"] > 0


@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_leader_follower_carries_the_plate_along_carry_triangle(backend):
    m = finish("carry_triangle", backend, coordinator="leader_follower")
    assert m["completed"], m["end_reason"]
    assert m["leader_progress"] == 1.0
    if backend == "pybullet":
        assert m["payload"]["dropped"] is False and m["payload"]["in_goal"]
