"""The barrier safety filter in whole runs: it keeps robots apart, and the scenarios still complete."""

import numpy as np
import pytest

from testbed import build
from testbed.runner import run
from testbed.shapes import swap_layout
from testbed.scenario import load_scenario

TWO_RADII = 2 * build.robot_geometry().body_radius_m   # 0.30 m


def swap(count, **changes):
    return load_scenario("swap", {"robots.count": count, "recorder.video": False, **changes})


class RobotContacts:
    """Observer: every robot–robot contact point Bullet reports after each control step."""

    def on_start(self, sim):
        self.world, self.pairs = sim.world, set()

    def on_step(self, step):
        robots = set(self.world.robot_ids)
        for body in self.world.robot_ids:
            for contact in self.world.client.getContactPoints(bodyA=body):
                if contact[2] in robots:
                    self.pairs.add(tuple(sorted((contact[1], contact[2]))))

    def on_end(self, sim, outcome):
        pass


def test_paper_fig2_with_the_barrier_keeps_two_radii_and_completes():
    # without the filter two centres come within 0.05 m; with it the robots queue past the obstacle
    # instead of through each other, which takes longer than the 90 s the scenario allows the paper
    result = run(scenario=load_scenario("paper_fig2", {"safety.type": "barrier", "duration": 120.0,
                                                       "recorder.video": False}), plots=False)
    m = result.metrics
    assert m["completed"]
    assert m["min_robot_separation"] >= TWO_RADII
    assert m["safety_active_fraction"] > 0 and m["safety_infeasible_steps"] == 0


def test_swap_needs_the_filter():
    """Without a filter the swap's side-by-side pairs pass through each other."""
    result = run(scenario=swap(8, **{"safety.type": "none"}), plots=False)
    assert result.metrics["completed"]
    assert result.metrics["min_robot_separation"] < TWO_RADII - 0.1


@pytest.mark.parametrize("count", [10, 100])
def test_swap_completes_with_no_pair_closer_than_two_radii(count):
    result = run(scenario=swap(count), plots=False)
    m = result.metrics
    assert m["completed"], m["end_reason"]
    assert m["min_robot_separation"] >= TWO_RADII - 1e-3
    # each robot ended on its own slot, the far end from where it started
    slots, start = swap_layout(count, 3.0)
    final = result.log["pose"][-1, :, :2] - result.log["leader"][-1]
    assert np.abs(final - slots).max() < 0.1
    assert np.hypot(*(start[:, :2] - slots).T).min() > 1.9
    # the log carries the filter's per-step report
    assert result.log["safety_active"].dtype == bool and result.log["safety_active"].any()
    assert np.all(result.log["safety_correction"][~result.log["safety_active"]] == 0)
    assert np.all(result.log["safety_correction"][result.log["safety_active"]] > 0)


def test_swap_on_pybullet_without_robot_contact():
    contacts = RobotContacts()
    result = run(scenario=swap(6, backend="pybullet"), plots=False, observers=[contacts])
    assert result.metrics["completed"], result.metrics["end_reason"]
    assert result.metrics["min_robot_separation"] >= TWO_RADII - 1e-3
    assert contacts.pairs == set()


def test_the_filter_changes_no_command_when_nothing_is_near():
    """Robots a metre apart (the paper's triangle): the filter never acts, and the run with it logs
    bitwise what the run without it logs; without a filter the log has only the columns it had."""
    base = {"recorder.video": False, "duration": 10.0, "backend": "kinematic"}
    plain = run(scenario=load_scenario("paper_fig1", base), plots=False)
    filtered = run(scenario=load_scenario("paper_fig1", {**base, "safety.type": "barrier"}), plots=False)
    assert not filtered.log["safety_active"].any()
    for key, value in plain.log.items():
        assert np.array_equal(value, filtered.log[key]), key
    assert not {"safety_active", "safety_correction", "safety_infeasible"} & set(plain.log)
    assert plain.metrics["safety_active_fraction"] is None and plain.metrics["safety_infeasible_steps"] is None


@pytest.mark.parametrize("name", ["carry_triangle", "push_line"])
def test_carry_and_push_complete_with_the_filter_on(name):
    result = run(scenario=load_scenario(name, {"safety.type": "barrier", "recorder.video": False}), plots=False)
    m = result.metrics
    assert m["completed"], m["end_reason"]
    assert not m["payload"]["dropped"]
    if name == "push_line":
        assert m["payload"]["in_goal"]
    assert m["safety_infeasible_steps"] == 0


@pytest.mark.parametrize("setting, field", [("safety.gamma=-1", "safety.gamma"),
                                            ("safety.sensing_radius=0.1", "safety.sensing_radius")])
def test_bad_filter_parameters_exit_2_naming_the_field(tmp_path, setting, field):
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "testbed", "run", "swap", "--set", setting, "--no-video",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"error: swap: {field}: ") and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()
