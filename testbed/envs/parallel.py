"""``FormationParallelEnv``: PettingZoo's ParallelEnv with one agent per robot.

Agents ``robot_0`` … ``robot_{m−1}``; each observes its own row of ``FormationEnv``'s
observation (``testbed.envs.observe``: shape (D,)) and acts with its own (a_v, a_ω) ∈ [−1, 1]².
The team shares one reward (the sum of ``testbed.envs.observe``'s terms: formation keeping is
cooperative), and every agent ends when the run ends. Everything else — scenario, backend,
overrides, residual control, seeding, rendering — is ``FormationEnv``'s, which this wraps.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from testbed.envs.formation import FormationEnv


class FormationParallelEnv(ParallelEnv):
    """One agent per robot over one ``FormationEnv`` (keyword arguments as its)."""

    metadata = {"render_modes": ["rgb_array"], "name": "formation_testbed_v0", "is_parallelizable": True}

    def __init__(self, scenario=None, backend=None, overrides=None, **kwargs):
        self.env = FormationEnv(scenario, backend, overrides, **kwargs)
        self.render_mode = self.env.render_mode
        self.possible_agents = [f"robot_{i}" for i in range(self.env.num_robots)]
        self.agents = []
        row = self.env.observation_space.shape[1]
        self._observation_space = spaces.Box(-np.inf, np.inf, (row,), np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._action_space

    def _split(self, obs):
        return {agent: obs[i] for i, agent in enumerate(self.agents)}

    def reset(self, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        return self._split(obs), {agent: dict(info) for agent in self.agents}

    def step(self, actions):
        if not self.agents:
            raise RuntimeError("the episode has ended: call reset()")
        team = np.zeros((self.env.num_robots, 2))
        for i, agent in enumerate(self.possible_agents):
            if agent in actions:
                team[i] = actions[agent]
        obs, reward, terminated, truncated, info = self.env.step(team)
        observations = self._split(obs)
        rewards = {agent: reward for agent in self.agents}
        terminations = {agent: terminated for agent in self.agents}
        truncations = {agent: truncated for agent in self.agents}
        infos = {agent: dict(info) for agent in self.agents}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self):
        return self.env.render()

    def state(self):
        """The whole team's observation, (m · D,)."""
        return self.env._observe().reshape(-1)

    def close(self):
        self.env.close()
