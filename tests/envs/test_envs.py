"""The learning environments: Gymnasium's and PettingZoo's own checks, determinism, residual
control that reproduces the controller's run bit for bit, the vector env against the single one."""

import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import tomllib
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import testbed.envs
from testbed.envs.formation import FormationEnv
from testbed.envs.vector import FormationVectorEnv
from testbed.log import Logger
from testbed.registry import builtin_names
from testbed.runner import run
from testbed.scenario import load_scenario

# the baseline tracker by its built-in name once it is one, else by its factory's path
KANAYAMA = "kanayama" if "kanayama" in builtin_names("tracker") else "controllers.kanayama:make_kanayama"
NOISY = {"duration": 3.0, "sensing.position_noise": 0.01, "sensing.heading_noise": 0.01}


def rollout(env, seed, actions):
    """(observations, rewards, infos) of one episode under a fixed action sequence."""
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), info


@pytest.mark.slow
@pytest.mark.parametrize("scenario, backend, overrides", [
    ("paper_fig2", "kinematic", {"duration": 2.0}),
    ("carry_triangle", "pybullet", {"duration": 0.5}),
    ("paper_fig1", "ideal", {"duration": 1.0}),   # perfect tracking: the plant ignores commands, the env still runs
])
def test_gymnasium_env_checker_passes(scenario, backend, overrides):
    env = gymnasium.make(testbed.envs.ENV_ID, scenario=scenario, backend=backend, overrides=overrides)
    assert isinstance(env.unwrapped, FormationEnv) and env.unwrapped.scenario.backend == backend
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")   # positions in metres have no bound
        check_env(env.unwrapped)
    if backend == "pybullet":   # a carried plate: its pose is part of each robot's row
        assert env.observation_space.shape == (3, 12 + 4 * 2 + 5)
    env.close()


def test_pettingzoo_parallel_api_test_passes():
    env = testbed.envs.parallel_env(scenario="paper_fig2", backend="kinematic", overrides={"duration": 1.0})
    parallel_api_test(env, num_cycles=60)
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]
    noisy = {"duration": 1.0, "sensing.position_noise": 0.01}   # the seed matters: it drives the noise
    parallel_seed_test(lambda: testbed.envs.parallel_env(scenario="paper_fig2", backend="kinematic", overrides=noisy),
                       num_cycles=60)


def test_same_seed_gives_identical_episodes_and_another_seed_another():
    env = FormationEnv("paper_fig2", "kinematic", NOISY)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(200, 3, 2))
    first, second, other = rollout(env, 3, actions), rollout(env, 3, actions), rollout(env, 4, actions)
    assert np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1])
    assert not np.array_equal(first[1], other[1])   # the seed drives the run's sensor noise


@pytest.mark.bitwise
@pytest.mark.parametrize("scenario, backend, overrides, seed, base", [
    ("paper_fig2", "kinematic", NOISY, 7, "paper"),
    ("paper_fig2", "kinematic", NOISY, 7, KANAYAMA),
    ("paper_fig2", "kinematic", NOISY, 7, "proportional"),
    ("carry_triangle", "pybullet", {"duration": 1.0}, 0, "paper"),
])
def test_residual_env_with_zero_actions_reproduces_the_controller_s_run_bit_for_bit(scenario, backend, overrides, seed,
                                                                                   base):
    """The residual's base is the named tracker; a zero action leaves its (saturated) command as it is."""
    env = FormationEnv(scenario, backend, overrides, residual=base)
    assert env.scenario.tracker.type == base
    env.reset(seed=seed)
    logger = Logger(env.setup)
    logger.on_start(env.sim)
    ended = False
    while not ended:
        _, _, terminated, truncated, info = env.step(np.zeros((env.num_robots, 2)))
        logger.on_step(env.last_step)
        ended = terminated or truncated
    env.close()
    with_base = {**overrides, "tracker": {"type": base}} if base != "paper" else overrides
    expected = run(scenario=load_scenario(scenario, overrides=with_base, backend=backend, seed=seed))
    log = logger.arrays()
    assert info["reason"] == expected.outcome.reason
    assert set(log) == set(expected.log)
    for key in expected.log:
        assert np.array_equal(log[key], expected.log[key]), key


def test_actions_are_scaled_by_the_robot_limits_and_residuals_saturated():
    env = FormationEnv("paper_fig2", "kinematic", {"duration": 1.0})
    env.reset(seed=0)
    env.step(np.array([[1.0, -1.0], [0.5, 0.25], [-2.0, 3.0]]))   # out of the box: clipped
    command = env.last_step.command
    assert np.allclose(command.v, [0.5, 0.25, -0.5]) and np.allclose(command.omega, [-2.0, 0.5, 2.0])
    residual = FormationEnv("paper_fig2", "kinematic", {"duration": 1.0}, residual="paper")
    residual.reset(seed=0)
    residual.step(np.ones((3, 2)))
    command = residual.last_step.command
    assert np.all(np.abs(command.v) <= 0.5 + 1e-12) and np.all(np.abs(command.omega) <= 2.0 + 1e-12)


@pytest.mark.slow
def test_reward_is_the_weighted_sum_of_its_terms_and_episodes_end_as_runs_end():
    only_tracking = {name: 0.0 for name in testbed.envs.observe.DEFAULT_REWARD} | {"tracking_error": -1.0}
    overrides = {"path.points": [[-2, 0], [1, 0]], "obstacles": [], "duration": 30.0}
    env = FormationEnv("paper_fig2", "kinematic", overrides, residual="paper", reward=only_tracking)
    env.reset()
    ended, steps = False, 0
    while not ended:
        _, reward, terminated, truncated, info = env.step(np.zeros((3, 2)))
        assert reward == pytest.approx(-env.dt * env.last_step.rho.mean(), abs=1e-15)
        ended, steps = terminated or truncated, steps + 1
    expected = run(scenario=load_scenario("paper_fig2", overrides=overrides, backend="kinematic"))
    assert terminated and not truncated and info["reason"] == "completed" == expected.outcome.reason
    assert info["success"] and info["terms"]["success"] == 1.0 and steps == expected.outcome.steps
    with pytest.raises(ValueError, match="unknown term 'speed'"):
        FormationEnv("paper_fig2", "kinematic", reward={"speed": 1.0})


def test_vector_env_copies_are_the_single_env_episodes():
    """The batched backend behind the vector env: copy b with seed s + b is FormationEnv's episode with that seed."""
    vector = FormationVectorEnv(3, "paper_fig2", overrides=NOISY)
    single = FormationEnv("paper_fig2", "kinematic", NOISY)
    actions = np.random.default_rng(1).uniform(-1, 1, size=(150, 3, 3, 2))
    obs, _ = vector.reset(seed=10)
    episodes = [rollout(single, 10 + b, actions[:, b]) for b in range(3)]
    for n in range(len(episodes[0][1])):
        np.testing.assert_allclose(obs, np.array([e[0][n] for e in episodes]), rtol=0, atol=1e-6)
        obs, reward, terminated, truncated, info = vector.step(actions[n])
        np.testing.assert_allclose(reward, [e[1][n] for e in episodes], rtol=0, atol=1e-12)
    assert truncated.all() and info["_final_obs"].all()   # 3 s of duration: all end together, reset in the same step
    np.testing.assert_allclose(info["final_obs"], np.array([e[0][-1] for e in episodes]), rtol=0, atol=1e-6)
    assert np.array_equal(obs, vector.reset(seed=10)[0])  # same-step autoreset: the start observation again


def test_make_vec_gives_the_batched_backend_for_kinematic_scenarios_and_single_envs_for_pybullet():
    vector = gymnasium.make_vec(testbed.envs.ENV_ID, num_envs=4, scenario="paper_fig2", backend="kinematic")
    assert isinstance(vector, FormationVectorEnv) and vector.observation_space.shape == (4, 3, 23)
    bullet = gymnasium.make_vec(testbed.envs.ENV_ID, num_envs=2, scenario="carry_triangle", backend="pybullet",
                                overrides={"duration": 0.1})
    assert isinstance(bullet, gymnasium.vector.SyncVectorEnv)
    obs, _ = bullet.reset(seed=0)
    obs, reward, terminated, truncated, _ = bullet.step(np.zeros((2, 3, 2)))
    assert obs.shape == (2, 3, 25) and reward.shape == (2,)
    bullet.close()


@pytest.mark.slow
def test_rgb_array_frames_go_into_record_video(tmp_path):
    overrides = {"duration": 1.0, "recorder.width": 160, "recorder.height": 120, "recorder.fps": 10.0}
    env = gymnasium.make(testbed.envs.ENV_ID, scenario="paper_fig2", backend="kinematic", overrides=overrides,
                         render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(20):
        env.step(np.array([[1.0, 0.0]] * 3))
    moved = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert np.abs(moved.astype(int) - first).sum() > 0   # the robots drove: the picture changed
    env.close()
    recorded = gymnasium.wrappers.RecordVideo(
        gymnasium.make(testbed.envs.ENV_ID, scenario="paper_fig2", backend="kinematic", overrides=overrides,
                       render_mode="rgb_array"), str(tmp_path / "videos"), disable_logger=True)
    recorded.reset(seed=0)
    ended = False
    while not ended:
        _, _, terminated, truncated, _ = recorded.step(np.zeros((3, 2)))
        ended = terminated or truncated
    recorded.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_the_gymnasium_entry_point_hook_registers_the_environment():
    entry = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())["project"]["entry-points"]
    module, name = entry["gymnasium.envs"]["formation_testbed"].split(":")
    hook = getattr(__import__(module, fromlist=[name]), name)
    gymnasium.registry.pop(testbed.envs.ENV_ID)
    hook()
    assert gymnasium.spec(testbed.envs.ENV_ID).entry_point == "testbed.envs.formation:FormationEnv"


def test_the_learning_guide_example_runs_as_written():
    page = (Path(__file__).parents[2] / "docs" / "guide" / "learning.md").read_text()
    code = page.split("```python\n", 1)[1].split("```", 1)[0]
    namespace = {}
    exec(compile(code, "docs/guide/learning.md", "exec"), namespace)
    assert namespace["obs"].shape == namespace["env"].observation_space.shape
    assert isinstance(namespace["batch"], FormationVectorEnv) and namespace["batch"].num_envs == 256
    assert namespace["team"].possible_agents == ["robot_0", "robot_1", "robot_2"]


@pytest.mark.slow
def test_the_safety_term_is_the_filter_s_correction_integrated_over_the_episode():
    overrides = {"duration": 20.0, "safety": {"type": "barrier"}}   # the robots pass the obstacle: the filter acts
    safety_only = {name: 0.0 for name in testbed.envs.observe.DEFAULT_REWARD} | {"safety": -1.0}
    env = FormationEnv("paper_fig2", "kinematic", overrides, residual="paper", reward=safety_only)
    env.reset()
    total, corrections, active, ended = 0.0, 0.0, 0, False
    while not ended:
        _, reward, terminated, truncated, _ = env.step(np.zeros((3, 2)))
        total += reward
        corrections += env.last_step.safety.correction * env.dt
        active += env.last_step.safety.active
        ended = terminated or truncated
    assert active > 0 and total < 0.0
    assert total == pytest.approx(-corrections, rel=1e-12)


def test_a_diverging_run_terminates_the_episode_as_diverged():
    """ε² underflows: the smoothed heading's rate is inf − inf, caught before it reaches the plant."""
    env = FormationEnv("paper_fig2", "kinematic", {"duration": 2.0, "tracker.epsilon": 1e-300}, residual="paper")
    obs, _ = env.reset()
    with np.errstate(all="ignore"):
        obs, reward, terminated, truncated, info = env.step(np.zeros((3, 2)))
    assert terminated and not truncated and info["reason"] == "diverged" and info["detail"].startswith("tracker.")
    assert reward == testbed.envs.observe.DEFAULT_REWARD["diverged"] and np.isfinite(obs).all()
