"""How a run ends and what its report claims: divergence, completion on the post-step state,
success, and a payload the robots cannot move (issue 16, items 7, 8 and 10)."""

import json

import numpy as np
import pytest

from testbed.runner import run
from testbed.scenario import load_scenario


def _strict_json(path):
    """metrics.json parsed as strict JSON: NaN / Infinity are not JSON and fail here."""
    def refuse(constant):
        raise ValueError(f"{constant} is not valid JSON")
    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.mark.parametrize("override, quantity", [
    ("sensing.position_noise=1e200", "rho"),          # ρ overflows to inf from finite (huge) measurements
    ("tracker.epsilon=1e-300", "tracker.omega"),      # ε² underflows: the smoothed heading's rate ω is inf − inf
])
def test_a_run_that_turns_non_finite_ends_diverged_with_valid_json(tmp_path, override, quantity):
    scenario = load_scenario("carry_triangle", [override, "duration=2", "recorder.video=false"], backend="kinematic")
    with np.errstate(all="ignore"):
        result = run(scenario=scenario, out=tmp_path / "run", plots=False, handle_signals=False)
    metrics = _strict_json(tmp_path / "run" / "metrics.json")
    assert metrics["end_reason"] == "diverged"
    assert metrics["end_detail"] == quantity
    assert metrics["completed"] is False and metrics["success"] is False
    # the diverged step never reached the plant: every logged pose is finite
    assert np.isfinite(result.log["pose"]).all()


def test_a_fast_leader_does_not_complete_the_run_before_the_robots_move(tmp_path):
    # c0 = 1000 m/s: the leader reaches the end of the 12 m path in the first step, while the
    # robots are still at its start; the step's own ρ (measured before it moved) was 0
    scenario = load_scenario("carry_triangle", ["coordinator.c0=1000", "duration=1"], backend="kinematic")
    result = run(scenario=scenario, plots=False, handle_signals=False)
    m = result.metrics
    assert m["completed"] is False and m["success"] is False
    assert m["end_reason"] == "duration"
    end = result.scenario.path.points[-1]
    assert np.hypot(*(result.log["pose"][-1, :, :2] - end).T).min() > 5.0   # nowhere near the path end


def test_success_is_false_when_the_plate_ends_off_its_goal(tmp_path):
    # the formation completes its path, but the goal is 0.5 m beside the path end
    scenario = load_scenario("carry_triangle", ["path.points=[[0, 0], [1.5, 0]]", "payload.goal=[1.5, 0.5]",
                                                "recorder.video=false", "duration=20"])
    result = run(scenario=scenario, out=tmp_path / "run", plots=False, handle_signals=False)
    m = _strict_json(tmp_path / "run" / "metrics.json")
    assert m["completed"] is True
    assert m["payload"]["in_goal"] is False and m["payload"]["final_position_error"] > scenario.payload.goal_radius
    assert m["success"] is False
    assert result.metrics["success"] is False


def test_a_crate_the_robots_cannot_move_reads_as_not_moved_with_contact_held(tmp_path):
    # two robots against a 6 kg crate with friction 1.0: μ m g ≈ 59 N, more than their motors push
    scenario = load_scenario("push_line", ["payload.mass=6", "payload.friction=1.0",
                                           "recorder.video=false", "duration=6"])
    result = run(scenario=scenario, out=tmp_path / "run", plots=False, handle_signals=False)
    payload = _strict_json(tmp_path / "run" / "metrics.json")["payload"]
    assert payload["moved"] is False
    assert payload["distance_moved"] <= scenario.completion.tolerance
    assert payload["contact_fraction"] > 0.8
    assert result.metrics["success"] is False
