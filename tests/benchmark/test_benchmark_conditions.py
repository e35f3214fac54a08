"""What a benchmark's trials are: the conditions' draws, the same for every controller, and the
controllers put on a task from their own defaults plus the task's carry-over parameters."""

import numpy as np
import pytest

from testbed import registry
from testbed.benchmark import Controller, controllers, load_suite
from testbed.benchmark.suite import controller_overrides, plan
from testbed.campaign import DRAW_SEED, robot_fails, standard_faults, task_path
from testbed.errors import ScenarioError
from testbed.realism.fault_sets import STANDARD
from testbed.scenario import load_scenario
from tests.benchmark.conftest import write_suite


@pytest.mark.parametrize("name", ["push_line", "carry_triangle", "swap"])
def test_robot_fails_fails_one_robot_in_the_middle_third_of_the_leaders_traverse(name):
    scenario = load_scenario(name)
    traverse_s = task_path(scenario).length / scenario.coordinator.c0
    robots, times = set(), []
    for s in range(40):
        (fault,) = robot_fails(scenario, np.random.default_rng([DRAW_SEED, s]))["faults"]
        assert fault["type"] == "fail" and "duration" not in fault
        robots.add(fault["robot"])
        times.append(fault["at"])
    assert robots <= set(range(scenario.robots.count)) and len(robots) > 1
    assert traverse_s / 3 <= min(times) and max(times) <= 2 * traverse_s / 3
    assert max(times) - min(times) > traverse_s / 6   # drawn across the third, not one time


def test_the_standard_fault_set_draws_on_a_planned_path_along_its_heading():
    scenario = load_scenario("push_corridor")   # path: planned (its first heading is +x)
    draw = standard_faults(scenario, np.random.default_rng([DRAW_SEED, 0]))
    (push,) = [f for f in draw["faults"] if f["type"] == "push"]
    heading = task_path(scenario).heading(0.0)
    assert abs(np.dot(push["force"][:2], [np.cos(heading), np.sin(heading)])) < 1e-9   # across the path
    (spec,) = [f for f in STANDARD["faults"] if f["type"] == "push"]
    assert np.hypot(*push["force"][:2]) == pytest.approx(spec["force"])


def test_without_flags_every_builtin_coordinator_meets_every_builtin_tracker():
    assert controllers() == [Controller(c, t) for c in registry.BUILTINS["coordinator"]
                             for t in registry.BUILTINS["tracker"]]
    assert controllers(trackers=["kanayama"]) == [Controller(c, "kanayama") for c in registry.BUILTINS["coordinator"]]
    with pytest.raises(ScenarioError, match="^--tracker: unknown tracker type 'kanayma'"):
        controllers(trackers=["kanayma"])


def test_a_switched_in_law_starts_from_its_defaults_and_keeps_the_tasks_carry_over():
    task = load_scenario("carry_doorway")   # paper coordinator c0 0.15, paper tracker gamma 3, d_OA 0.1
    carry = {"coordinator": ["c0"], "tracker": ["obstacle_distance", "obstacle_brake"]}
    assert controller_overrides(task, Controller("paper", "paper"), carry) == {}
    assert controller_overrides(task, Controller("leader_follower", "kanayama"), carry) == {
        "coordinator.type": "leader_follower", "coordinator.c0": 0.15,
        "tracker.type": "kanayama", "tracker.obstacle_distance": 0.1, "tracker.obstacle_brake": True}
    assert controller_overrides(task, Controller("paper", "kanayama"), {}) == {"tracker.type": "kanayama"}


def test_every_controller_meets_the_same_faults_in_trial_s(tmp_path):
    suite = load_suite(write_suite(tmp_path))
    trials = plan(suite, [Controller("paper", "paper"), Controller("leader_follower", "proportional")])
    by_draw = {}
    for t in trials:
        by_draw.setdefault((t.task, t.condition, t.draw), []).append(t.run.scenario)
    assert len(by_draw) == len(trials) / 2
    for (task, condition, draw), (a, b) in by_draw.items():
        assert a.faults == b.faults and a.communication == b.communication and a.seed == b.seed == draw
        assert (a.coordinator.type, a.tracker.type) == ("paper", "paper")
        assert (b.coordinator.type, b.tracker.type) == ("leader_follower", "proportional")
        assert not a.recorder.video
    stalls = {t.run.scenario.faults[-1].at for t in trials if t.condition == "standard" and t.task == "triangle"}
    assert len(stalls) == suite.draws_of("standard")   # the draws differ from each other
