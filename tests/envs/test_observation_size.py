"""The observation's width as docs/guide/learning.md gives it: D = 12 + 4k + 3k_obs (+ 5 with a
payload pose), k = min(neighbours, m − 1), k_obs = min(obstacles, K): capped by what the
scenario has, so the defaults (3 neighbours, 2 obstacles) give 25, 23, 20 and 16 here, not 30."""

from __future__ import annotations

import gymnasium
import pytest

import testbed.envs


@pytest.mark.parametrize("name, backend, width", [("carry_triangle", "pybullet", 12 + 4 * 2 + 5),
                                                   ("paper_fig2", None, 12 + 4 * 2 + 3 * 1),
                                                   ("carry_triangle", "kinematic", 12 + 4 * 2),
                                                   ("push_line", "kinematic", 12 + 4 * 1)])
def test_the_observation_width_is_capped_by_the_robots_and_obstacles_the_scenario_has(name, backend, width):
    env = gymnasium.make(testbed.envs.ENV_ID, scenario=name, backend=backend, overrides={"recorder.video": False})
    try:
        robots = env.unwrapped.scenario.robots.count
        assert env.observation_space.shape == (robots, width)
        observation, _ = env.reset(seed=0)
        assert observation.shape == (robots, width)
    finally:
        env.close()
