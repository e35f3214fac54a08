"""A NaN action in one copy of the batched vector environment ends that copy (issue 23, item 3):
``diverged``, a finite observation and reward, as the single ``FormationEnv`` does, while the
other copies go on exactly as they would have."""

import gymnasium
import numpy as np

import testbed.envs
from testbed.envs import observe as O


def _vector():
    vector = gymnasium.make_vec(testbed.envs.ENV_ID, num_envs=3, scenario="paper_fig2", backend="kinematic")
    vector.reset(seed=5)
    return vector


def test_a_nan_action_ends_its_copy_diverged_with_a_finite_observation_and_the_others_go_on():
    broken, clean = _vector(), _vector()
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(-1, 1, broken.action_space.shape)
        broken.step(action)
        clean.step(action)
    action = rng.uniform(-1, 1, broken.action_space.shape)
    nan_action = action.copy()
    nan_action[1, 0, 0] = np.nan
    obs, reward, terminated, truncated, info = broken.step(nan_action)
    ref_obs, ref_reward, _, _, _ = clean.step(action)
    assert terminated.tolist() == [False, True, False] and not truncated.any()
    assert info["final_info"]["reason"][1] == "diverged" and info["_final_obs"].tolist() == [False, True, False]
    assert np.isfinite(info["final_obs"][1]).all() and np.isfinite(obs).all() and np.isfinite(reward).all()
    assert reward[1] == O.reward_weights(None)["diverged"]
    for b in (0, 2):   # the other copies: as if nothing had happened beside them
        assert np.array_equal(obs[b], ref_obs[b]) and reward[b] == ref_reward[b]
    for _ in range(30):   # the diverged copy restarted: it goes on like the others
        obs, reward, terminated, truncated, _ = broken.step(rng.uniform(-1, 1, broken.action_space.shape))
        assert np.isfinite(obs).all() and np.isfinite(reward).all() and not terminated.any()
