"""push_line and push_turn as shipped (payload.replan_error set) recover from a 20 N × 0.5 s push
across the path on the crate: the crate is knocked ~0.35 m off its lane, the leader's path is
re-planned from where the crate is, and the run completes with the crate in its goal region."""

import numpy as np
import pytest

from testbed.runner import run
from testbed.scenario import load_scenario

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["push_line", "push_turn"])
def test_a_knocked_crate_is_pushed_back_on_course_into_its_goal(name):
    push = {"type": "push", "at": 8.0, "duration": 0.5, "force": [0.0, 20.0, 0.0]}   # across: both paths start along +x
    result = run(scenario=load_scenario(name, {"recorder.video": False, "faults": [push]}), plots=False)
    log, metrics = result.log, result.metrics
    after = np.flatnonzero(log["t"] >= 9.0)[0]
    assert log["payload_pose"][after, 1] > 0.2                        # the push did knock it off its lane
    replans = log["replans"]
    assert replans[np.flatnonzero(log["t"] < 8.0)].max() == 0 and (np.diff(replans) >= 0).all()
    assert metrics["replans"] == replans[-1] >= 1
    assert result.outcome.reason == "completed"
    assert metrics["payload"]["in_goal"]
