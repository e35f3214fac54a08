"""``FormationVectorEnv``: a Gymnasium vector environment over the batched kinematic backend.

B copies of one kinematic scenario (``testbed.envs.batched.BatchedKinematic``) stepped as one
array program, with ``FormationEnv``'s spaces, observations, actions and rewards
(``testbed.envs.observe``) per copy: observation (B, m, D), action (B, m, 2) in [−1, 1],
reward, terminated, truncated (B,).

Autoreset is Gymnasium's same-step mode: a copy whose episode ends is reset within the same
``step``; its last observation and info are in ``info["final_obs"]`` and ``info["final_info"]``
(with ``info["_final_obs"]`` marking which copies); ``final_info["reason"]`` is completed, duration or
diverged (an action holding a NaN: that copy ends there, its plant untouched and its observation
finite, as ``FormationEnv`` does, while the others go on). Seeding: ``reset(seed=s)`` seeds copy b with
s + b (a list gives one seed per copy), as a run with that ``seed`` is seeded; ``reset()`` first
uses the scenario's seed + b, later it keeps each copy's generator.

``gymnasium.make_vec("formation_testbed/Formation-v0", num_envs=B, scenario=..., backend=...)``
builds this for the kinematic backend and a ``SyncVectorEnv`` of ``FormationEnv`` for the others.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from testbed.envs import observe as O
from testbed.envs.batched import BatchedKinematic
from testbed.envs.formation import load
from testbed.log import derived_columns


class FormationVectorEnv(VectorEnv):
    """B copies of a kinematic scenario as one vector environment (module docstring).

    Args: as ``FormationEnv`` (scenario, backend — kinematic only —, overrides, residual, reward,
    neighbours, obstacles), plus num_envs and per-copy tracker gains ``gamma``, ``k`` (B,).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, scenario=None, backend: str | None = "kinematic", overrides=None, *,
                 residual: str | None = None, reward: dict | None = None, neighbours: int = 3, obstacles: int = 2,
                 gamma=None, k=None):
        if backend not in (None, "kinematic"):
            raise ValueError(f"the batched vector environment runs the kinematic backend only, got {backend!r}")
        if residual not in (None, True, "paper"):
            raise ValueError(f"the batched backend runs the paper tracker: residual must be None, True or 'paper', "
                             f"got {residual!r}")
        self.batch = BatchedKinematic(load(scenario, "kinematic", overrides, residual), num_envs, gamma=gamma, k=k)
        scenario = self.scenario = self.batch.scenario
        self.num_envs = self.batch.num_envs
        self.residual = residual
        self.weights = O.reward_weights(reward)
        self.layout = O.layout(scenario.robots.count, len(scenario.obstacles), False, neighbours=neighbours,
                               obstacles=obstacles)
        m = scenario.robots.count
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (m, self.layout.size), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (m, 2), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        B = self.num_envs
        if seed is None and not self._seeded:
            seed = self.scenario.seed
        seeds = None
        if seed is not None:
            seeds = np.asarray(seed, dtype=np.int64) + (np.arange(B) if np.ndim(seed) == 0 else 0)
            self._seeded = True
        self.batch.reset(None, seeds)
        return self._observe(), {}

    def step(self, actions):
        batch = self.batch
        actions = np.asarray(actions, dtype=float).reshape(self.num_envs, -1, 2)
        limits = self.scenario.robots
        residual = self.residual is not None

        def command(nominal):
            return O.command_from_action(actions, nominal.v, nominal.omega, limits.max_speed, limits.max_turn_rate,
                                         residual)

        s0_before = batch.coordinator.s0.copy()
        step = batch.step(command)
        setup = batch.setup
        derived = derived_columns(step.pose[..., :2], setup)
        clearance = derived["clearance"].min(axis=1) if "clearance" in derived else np.full(self.num_envs, np.inf)
        shortfall = np.maximum(2.0 * setup.geometry.body_radius_m - derived["separation"], 0.0)
        zeros = np.zeros(self.num_envs)
        terms = O.reward_terms(rho=step.nominal.rho, shape_error=derived["shape_error"],
                               progress=(batch.coordinator.s0 - s0_before) / setup.path.length, payload_error=zeros,
                               clearance=clearance, separation=shortfall, safety=zeros, success=step.completed,
                               dropped=np.zeros(self.num_envs, dtype=bool), dt=batch.dt)
        reward = np.asarray(O.total_reward(terms, self.weights), dtype=float)
        diverged = step.diverged
        if diverged.any():   # as FormationEnv: the diverged step's reward is the diverged weight alone
            reward = np.where(diverged, float(self.weights["diverged"]), reward)
        terminated, truncated = step.completed | diverged, step.truncated.copy()
        obs = self._observe()
        infos = {}
        done = terminated | truncated
        if done.any():
            reasons = np.where(diverged, "diverged",
                               np.where(step.completed, "completed", np.where(truncated, "duration", "")))
            infos = {"final_obs": np.where(done[:, None, None], obs, np.nan).astype(np.float32), "_final_obs": done,
                     "final_info": {"reason": reasons, "_reason": done}, "_final_info": done}
            batch.reset(done)
            obs = np.where(done[:, None, None], self._observe(), obs)
        return obs, reward, terminated, truncated, infos

    def _observe(self) -> np.ndarray:
        batch = self.batch
        coordinator = batch.coordinator
        pose = batch.pose
        reference = coordinator.reference(coordinator.tracking_errors(pose[..., :2]))
        _, _, heading, _ = coordinator.leader_frame()
        limits = self.scenario.robots
        return O.observe(self.layout, pose=pose, velocity=batch.velocity(), v=batch.v, omega=batch.omega,
                         ref_position=reference.position, ref_velocity=reference.velocity, leader=reference.leader,
                         leader_velocity=reference.leader_velocity, path_heading=heading,
                         obstacles=batch.setup.obstacles, robot_radius=batch.setup.geometry.body_radius_m,
                         max_speed=limits.max_speed, max_turn_rate=limits.max_turn_rate)


def make_vector(num_envs: int = 1, scenario=None, backend: str | None = None, overrides=None, **kwargs) -> VectorEnv:
    """``gymnasium.make_vec``'s vector entry point: the batched backend for kinematic scenarios,
    a ``SyncVectorEnv`` of ``FormationEnv`` for the pybullet and ideal backends."""
    resolved = load(scenario, backend, overrides)
    kwargs.pop("max_episode_steps", None)   # the scenario's duration ends an episode
    if resolved.backend == "kinematic":
        return FormationVectorEnv(num_envs, resolved, "kinematic", None, **kwargs)
    from gymnasium.vector import SyncVectorEnv

    from testbed.envs.formation import FormationEnv

    return SyncVectorEnv([lambda: FormationEnv(resolved, None, None, **kwargs) for _ in range(num_envs)])
