"""Physics regression checks: the embedded carry and push scenarios on the PyBullet backend.

Each scenario runs once per test session (a module fixture); the tests assert outcomes on its
metrics and log. Robot radius 0.15 m: two robots collide below 0.30 m centre to centre.
"""

import subprocess
import sys

import numpy as np
import pytest

from testbed.build import robot_geometry
from testbed.log import load_log
from testbed.runner import run
from testbed.scenario import load_scenario

TWO_RADII = 2 * robot_geometry().body_radius_m


@pytest.fixture(scope="module")
def results():
    cache = {}

    def get(name, **changes):
        key = (name, tuple(sorted(changes.items())))
        if key not in cache:
            cache[key] = run(scenario=load_scenario(name, **changes))
        return cache[key]

    return get


@pytest.mark.slow
@pytest.mark.parametrize("name", ["carry_triangle", "carry_square_obstacles"])
def test_carried_plate_stays_on_the_decks_and_arrives(results, name):
    result = results(name)
    m, p = result.metrics, result.metrics["payload"]
    assert m["completed"] and m["sim_time"] < result.scenario.duration
    assert p["dropped"] is False
    assert p["max_tilt_deg"] < 10.0
    assert p["final_position_error"] < 0.15
    assert m["shape_error_max_settled"] < 0.1
    assert m["min_robot_separation"] > TWO_RADII
    # the plate rode on the decks the whole way: its height never left deck height + half thickness
    z = result.log["payload_pose"][:, 2]
    rest = robot_geometry().deck_height_m + 0.5 * result.scenario.payload.size[2]
    assert np.max(np.abs(z - rest)) < 0.01


@pytest.mark.slow
def test_carry_square_obstacles_keeps_clear_of_every_obstacle(results):
    result = results("carry_square_obstacles")
    assert result.metrics["min_obstacle_clearance"] > 0.0
    # the obstacles are beside the path, not far off it: some robot passes within 1.5 d_OA (0.9 m) of
    # one. By design the third one comes just inside d_OA (0.598 m of 0.6 on an AMD EPYC): how far
    # inside depends on the CPU's floating point, so that is not asserted (issue 23, item 6); the
    # avoidance term acting is shown by the kinematic runs round obstacles (paper_fig2)
    assert result.metrics["min_obstacle_clearance"] < 1.5 * result.scenario.tracker.obstacle_distance


# Contact loss limit for pushing: no robot may be off the crate for more than 1 s after first touching it.
CONTACT_LOSS_LIMIT_S = 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["push_line", "push_turn"])
def test_pushed_crate_ends_in_the_goal_region_with_contact_kept(results, name):
    result = results(name)
    m, p = result.metrics, result.metrics["payload"]
    goal_radius = result.scenario.payload.goal_radius      # 0.15 m (push_line), 0.2 m (push_turn)
    assert m["completed"]
    assert p["in_goal"] and p["final_position_error"] <= goal_radius
    assert p["max_contact_loss_s"] <= CONTACT_LOSS_LIMIT_S
    assert m["min_robot_separation"] > TWO_RADII
    # the crate moved the whole way with the robots, not just at the end
    travelled = np.linalg.norm(result.log["payload_pose"][-1, :2] - result.log["payload_pose"][0, :2])
    start_to_goal = np.linalg.norm(np.array(result.scenario.path.points[-1]) - result.log["payload_pose"][0, :2])
    assert travelled > 0.5 * start_to_goal


@pytest.mark.slow
def test_kinematic_and_pybullet_backends_agree_on_an_obstacle_free_carry(results):
    """Same controller, different plant. The ball-wheeled robots' velocity servos reach the commanded
    (v, ω) within a physics step or two, and the controller closes the loop around both plants, so
    actuator transients are corrected, not integrated. We require the robots' paths to agree within
    1 cm at every control step — ten times below the smallest length the controller itself produces
    (the steady tracking lag c0/γ = 0.1 m) — and the leader's progress within 1 cm."""
    a = results("carry_triangle", backend="kinematic").log
    b = results("carry_triangle").log
    T = min(len(a["t"]), len(b["t"]))
    assert T > 0.9 * max(len(a["t"]), len(b["t"]))
    deviation = np.linalg.norm(a["pose"][:T, :, :2] - b["pose"][:T, :, :2], axis=2)
    assert deviation.max() < 0.01
    assert np.abs(a["s0"][:T] - b["s0"][:T]).max() < 0.01


@pytest.mark.slow
def test_same_scenario_and_seed_give_bitwise_identical_logs_in_fresh_processes(tmp_path):
    logs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        subprocess.run([sys.executable, "-m", "testbed", "run", "push_line", "--no-video", "--quiet",
                        "--set", "duration=15", "--set", "sensing.position_noise=0.005", "--seed", "7",
                        "--out", str(out)], check=True, capture_output=True, timeout=300)
        logs.append(load_log(out / "log.npz"))
    assert logs[0].keys() == logs[1].keys()
    for key in logs[0]:
        assert logs[0][key].tobytes() == logs[1][key].tobytes(), key


def test_a_different_seed_changes_a_noisy_run(tmp_path):
    """The seed really reaches the noise: otherwise the determinism test above would prove nothing."""
    a = run(scenario=load_scenario("push_line", {"duration": 3, "sensing.position_noise": 0.005}, seed=1))
    b = run(scenario=load_scenario("push_line", {"duration": 3, "sensing.position_noise": 0.005}, seed=2))
    assert not np.array_equal(a.log["pose"], b.log["pose"])
