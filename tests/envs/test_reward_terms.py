"""The reward's state terms in both learning environments, each checked against its definition
(``testbed.envs.observe``'s docstring) on a state placed by hand, where the term is not zero:
a robot's rim inside an obstacle (clearance), two robots closer than two radii (separation),
the leader's progress over the path's length, no payload (payload_error 0). The per-step terms are
integrated over the control period (× dt), so a term's reward is dt times the overlap in metres.

The state is set after ``reset``: the scenario refuses a robot that starts inside an obstacle.
"""

import numpy as np
import pytest

from testbed.envs import observe as O
from testbed.envs.formation import FormationEnv
from testbed.envs.vector import FormationVectorEnv

OBSTACLE = np.array([1.5, 0.0, 0.2])    # paper_fig2's obstacle: at (1.5, 0), radius 0.2
RADIUS = 0.15                            # paper_fig2's robots
SHORT = {"duration": 1.0}


def only(term, weight=-1.0):
    return {name: 0.0 for name in O.DEFAULT_REWARD} | {term: weight}


def apart(pose):
    """The start formation moved far from the obstacle and from each other (no term but the one placed)."""
    pose = np.array(pose, dtype=float)
    pose[:, :2] = [[-3.0, 0.0], [-3.0, 2.0], [-3.0, -2.0]]
    return pose


def single(overrides, term, weight=-1.0):
    env = FormationEnv("paper_fig2", "kinematic", overrides, reward=only(term, weight))
    env.reset(seed=0)
    return env


def test_a_rim_inside_the_obstacle_costs_the_depth_times_dt_in_both_envs():
    depth = 0.1   # robot 0's centre 0.25 m from the obstacle's: 0.15 + 0.2 − 0.25 inside
    env = single(SHORT, "clearance")
    pose = apart(env.world.sense().pose)
    pose[0, :2] = OBSTACLE[:2] - [RADIUS + OBSTACLE[2] - depth, 0.0]
    env.world._pose = pose
    _, reward, _, _, info = env.step(np.zeros((3, 2)))
    assert reward == pytest.approx(-depth * env.dt, rel=1e-9)
    assert info["terms"]["clearance"] == pytest.approx(depth * env.dt, rel=1e-9)

    vector = FormationVectorEnv(3, "paper_fig2", overrides=SHORT, reward=only("clearance"))
    vector.reset(seed=0)
    for b, d in enumerate((depth, 0.0, 0.05)):   # copy 1 is clear of it: its term is its own, 0
        vector.batch.pose[b] = apart(vector.batch.pose[b])
        if d:
            vector.batch.pose[b, 2, :2] = OBSTACLE[:2] + [0.0, RADIUS + OBSTACLE[2] - d]
    _, reward, _, _, _ = vector.step(np.zeros((3, 3, 2)))
    np.testing.assert_allclose(reward, [-depth * vector.batch.dt, 0.0, -0.05 * vector.batch.dt], rtol=1e-9, atol=1e-15)


def test_two_robots_closer_than_two_radii_cost_the_shortfall_times_dt_in_both_envs():
    gap = 0.22    # centres 0.22 m apart: 0.08 m short of two radii (0.3 m)
    env = single(SHORT, "separation")
    pose = apart(env.world.sense().pose)
    pose[2, :2] = pose[1, :2] + [gap, 0.0]
    env.world._pose = pose
    _, reward, _, _, info = env.step(np.zeros((3, 2)))
    assert reward == pytest.approx(-(2 * RADIUS - gap) * env.dt, rel=1e-9)

    vector = FormationVectorEnv(2, "paper_fig2", overrides=SHORT, reward=only("separation"))
    vector.reset(seed=0)
    vector.batch.pose[0] = apart(vector.batch.pose[0])
    vector.batch.pose[0, 2, :2] = vector.batch.pose[0, 1, :2] + [0.0, gap]
    vector.batch.pose[1] = apart(vector.batch.pose[1])     # 2 m apart: nothing short
    _, reward, _, _, _ = vector.step(np.zeros((2, 3, 2)))
    np.testing.assert_allclose(reward, [-(2 * RADIUS - gap) * vector.batch.dt, 0.0], rtol=1e-9, atol=1e-15)


def test_without_obstacles_the_clearance_term_is_zero_for_every_copy():
    overrides = SHORT | {"obstacles": []}
    env = single(overrides, "clearance")
    _, reward, _, _, info = env.step(np.ones((3, 2)))
    assert reward == 0.0 and info["terms"]["clearance"] == 0.0
    vector = FormationVectorEnv(3, "paper_fig2", overrides=overrides, reward=only("clearance"))
    vector.reset(seed=0)
    _, reward, _, _, _ = vector.step(np.ones((3, 3, 2)))
    assert reward.shape == (3,) and reward.dtype == float and not reward.any()


def test_the_kinematic_envs_carry_no_payload_so_its_term_is_zero():
    env = single(SHORT, "payload_error")
    _, reward, _, _, info = env.step(np.ones((3, 2)))
    assert reward == 0.0 and info["terms"]["payload_error"] == 0.0
    vector = FormationVectorEnv(2, "paper_fig2", overrides=SHORT, reward=only("payload_error"))
    vector.reset(seed=0)
    _, reward, _, _, _ = vector.step(np.ones((2, 3, 2)))
    assert reward.tolist() == [0.0, 0.0]


def test_the_progress_rewards_sum_to_the_leaders_progress_along_the_path():
    """progress is Δs0 / path length once per step (not × dt): its sum over steps is s0 / length."""
    env = single({"duration": 5.0}, "progress", 1.0)
    vector = FormationVectorEnv(2, "paper_fig2", overrides={"duration": 5.0}, reward=only("progress", 1.0))
    vector.reset(seed=0)
    total, totals = 0.0, np.zeros(2)
    for _ in range(40):
        total += env.step(np.zeros((3, 2)))[1]
        totals += vector.step(np.zeros((2, 3, 2)))[1]
    length = env.setup.path.length
    assert env.setup.coordinator.s0 > 0.05 and total == pytest.approx(env.setup.coordinator.s0 / length, rel=1e-9)
    np.testing.assert_allclose(totals, vector.batch.coordinator.s0 / length, rtol=1e-9)


def test_a_zero_residual_in_the_vector_env_is_the_controllers_command():
    """residual: the action corrects the paper tracker's command; a zero action leaves it, so every copy
    runs as FormationEnv's residual episode does (and not as a zero command would)."""
    vector = FormationVectorEnv(2, "paper_fig2", overrides=SHORT, residual="paper")
    env = FormationEnv("paper_fig2", "kinematic", SHORT, residual="paper")
    obs, _ = vector.reset(seed=3)
    first, _ = env.reset(seed=3)
    for _ in range(20):
        obs, *_ = vector.step(np.zeros((2, 3, 2)))
        first, *_ = env.step(np.zeros((3, 2)))
    np.testing.assert_allclose(obs[0], first, rtol=0, atol=1e-6)
    assert np.abs(vector.batch.v).max() > 0.1      # the tracker drove: not a zero command


def test_with_every_weight_zero_the_reward_is_zero_per_copy_and_the_terms_are_still_reported():
    """Before, the sum of no terms was the integer 0: FormationEnv.step raised TypeError (0[0]) and
    the vector env returned a 0-d reward instead of one per copy."""
    zero = {name: 0.0 for name in O.DEFAULT_REWARD}
    env = FormationEnv("paper_fig2", "kinematic", SHORT, reward=zero)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.ones((3, 2)))
    assert reward == 0.0 and isinstance(reward, float) and info["terms"]["progress"] > 0.0
    vector = FormationVectorEnv(2, "paper_fig2", overrides=SHORT, reward=zero)
    vector.reset(seed=0)
    reward = vector.step(np.ones((2, 3, 2)))[1]
    assert reward.shape == (2,) and reward.dtype == float and not reward.any()


def test_the_safety_term_is_the_filters_correction_times_dt_and_zero_without_a_filter():
    """swap: the robots drive through the centre to the opposite ends, kept apart by the barrier filter,
    which corrects the commands of its own tracker (a zero residual) as they close in; paper_fig2 has
    no filter, so nothing is corrected."""
    env = FormationEnv("swap", "kinematic", {"duration": 20.0}, residual=True, reward=only("safety"))
    env.reset(seed=0)
    corrected = []
    while not corrected or corrected[-1] == 0.0 and len(corrected) < 600:
        _, reward, _, _, info = env.step(np.zeros((env.num_robots, 2), dtype=np.float32))
        correction = env.last_step.safety.correction
        assert info["terms"]["safety"] == pytest.approx(correction * env.dt, rel=1e-12, abs=0.0)
        assert reward == pytest.approx(-correction * env.dt, rel=1e-12, abs=0.0)
        corrected.append(correction)
    assert max(corrected) > 0.01
    env.close()
    plain = single(SHORT, "safety")
    _, reward, _, _, info = plain.step(np.full((3, 2), 0.5, dtype=np.float32))
    assert reward == 0.0 and info["terms"]["safety"] == 0.0
    plain.close()
