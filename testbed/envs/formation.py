"""``FormationEnv``: a Gymnasium environment in which one agent commands the whole team.

Any scenario (library name or YAML file, with overrides) on any backend (pybullet, kinematic,
ideal). Each episode is one run of ``testbed.loop.Simulation``, exactly as ``testbed.runner.run``
wires it, except that the tracker's command is replaced by the agent's action (or corrected
by it, with ``residual``): the coordinator still produces the references, the plant, sensor
noise, completion and payload-drop checks are the run's own.

    import gymnasium, testbed.envs
    env = gymnasium.make("formation_testbed/Formation-v0", scenario="paper_fig2", backend="kinematic",
                         overrides={"duration": 20})
    obs, info = env.reset(seed=0)             # obs: (m, D) float32, see testbed.envs.observe
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())   # (m, 2) in [-1, 1]

Spaces: observation Box(−inf, inf, (m, D), float32), rows as ``testbed.envs.observe`` lists;
action Box(−1, 1, (m, 2), float32), per robot (v, ω) / (v_max, ω_max).

Episode end: ``terminated`` when the run completes, drops its payload (``dropped`` term) or
diverges (a non-finite number in a step, caught before it reaches the plant: ``diverged``);
``truncated`` when the scenario's ``duration`` is used up. ``info["reason"]`` says which
(``completed``, ``payload_dropped``, ``diverged``, ``duration``); ``info["success"]``: completed with the
payload, where there is one, in its goal region (the ``success`` term); ``info["terms"]``
holds the reward's terms.

Seeding: ``reset(seed=s)`` seeds the run's one generator (``sim.rng``, the sensor noise) as a
run with ``seed: s`` is seeded, so the episode equals ``testbed.runner.run`` of the scenario
with that seed when the actions are those of its tracker; ``reset()`` without a seed first
uses the scenario's seed, later episodes continue that generator.

Rendering: ``render_mode="rgb_array"`` draws the last step through the recorder's camera
(``scenario.recorder``: camera mode, size, overlays) in its own DIRECT PyBullet world, so
``gymnasium.wrappers.RecordVideo`` works on every backend.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from controllers.tracking import saturate
from testbed import build
from testbed.completion import CompletionCheck, payload_drop_check
from testbed.envs import observe as O
from testbed.log import derived_columns
from testbed.loop import Diverged, Simulation
from testbed.realism.estimators import Sensing
from testbed.scenario import Scenario, load_scenario, scenario_from_dict


def load(scenario: Scenario | str | None, backend: str | None = None, overrides=None, residual=None) -> Scenario:
    """A scenario object, library name or file, with overrides and the backend applied; with a
    residual base named, its tracker section is that controller (its defaults), unless it
    already is of that type."""
    if isinstance(scenario, Scenario):
        data = scenario.to_dict()
        if backend is not None:
            data["backend"] = backend
        scenario = scenario_from_dict(data, overrides=overrides)
    else:
        scenario = load_scenario(scenario, overrides=overrides, backend=backend)
    if isinstance(residual, str) and scenario.tracker.type != residual:
        scenario = scenario_from_dict(scenario.to_dict(), overrides={"tracker": {"type": residual}})
    return scenario


class ActionTracker:
    """The tracker the Simulation calls: the base controller's command saturated to the robot
    limits (as the loop saturates it), then replaced or corrected by the action set for this
    step (``testbed.envs.observe.command_from_action``)."""

    def __init__(self, base, limits: tuple[float, float], residual: bool):
        self.base = base
        self.limits = limits
        self.residual = residual
        self.action = None

    def command(self, pose, velocity, ref_position, ref_velocity):
        v, omega = self.base.command(pose, velocity, ref_position, ref_velocity)
        v, omega = saturate(v, omega, *self.limits)
        return O.command_from_action(self.action, v, omega, *self.limits, self.residual)


class FormationEnv(gymnasium.Env):
    """One agent, the team's (v, ω) commands; see the module docstring.

    Args:
        scenario: library name, YAML file or Scenario.
        backend: pybullet | kinematic | ideal (default: the scenario's).
        overrides: scenario overrides ({"tracker.gamma": 4} or --set strings).
        residual: None (the action is the command); a tracker type (``"paper"``, another
            built-in name or "package.module:factory") whose command the action corrects — the
            scenario's tracker when it is of that type, else that type with its defaults; or
            True: the scenario's tracker, whatever its type.
        reward: weights of the reward's terms, overriding ``observe.DEFAULT_REWARD``.
        neighbours, obstacles: how many nearest neighbours and obstacles each row observes.
        render_mode: None or "rgb_array".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario: Scenario | str | None = None, backend: str | None = None, overrides=None, *,
                 residual: str | None = None, reward: dict | None = None, neighbours: int = 3, obstacles: int = 2,
                 render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if residual is not None and residual is not True and not isinstance(residual, str):
            raise ValueError(f"residual must be None, True or a tracker type name, got {residual!r}")
        self.scenario = load(scenario, backend, overrides, residual)
        self.residual = residual
        self.weights = O.reward_weights(reward)
        self.render_mode = render_mode
        setup = build.prepare(self.scenario)
        robots = self.scenario.robots
        self.num_robots = robots.count
        self.dt = 1.0 / self.scenario.rates.control_hz
        self.max_steps = int(round(self.scenario.duration / self.dt))
        has_payload = self.scenario.payload.mode != "none" and self.scenario.backend == "pybullet"
        self.layout = O.layout(self.num_robots, len(self.scenario.obstacles), has_payload,
                               neighbours=neighbours, obstacles=obstacles)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.num_robots, self.layout.size), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_robots, 2), np.float32)
        self.metadata = {**self.metadata, "render_fps": int(round(self.scenario.recorder.fps))}
        self.setup = setup
        self.world = None
        self.sim = None
        self.last_step = None
        self._renderer = None
        self._rig = None

    # -- episode --------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None and self._np_random is None:
            seed = self.scenario.seed   # a first episode without a seed is the scenario's run
        super().reset(seed=seed)
        self._close_world()
        setup = self.setup = build.prepare(self.scenario, self.np_random)   # as runner.run: one generator
        self.world = build.make_world(setup)
        self.tracker = ActionTracker(setup.tracker, setup.limits, self.residual is not None)
        scenario = self.scenario
        self.sim = Simulation(
            world=self.world,
            coordinator=setup.coordinator,
            tracker=self.tracker,
            rng=self.np_random,
            sensing=Sensing(scenario.sensing.position_noise, scenario.sensing.heading_noise),
            limits=setup.limits,
            safety=setup.safety,
            extra_error=build.course_error(setup) if scenario.payload.mode == "push" else None,
        )
        self._is_complete = CompletionCheck(setup, self.world)
        self._is_failed = payload_drop_check(self.world)
        self.last_step = None
        self._rig = None
        return self._observe(), {"t": 0.0}

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        self.tracker.action = np.asarray(action, dtype=float).reshape(self.num_robots, 2)
        s0_before = self.setup.coordinator.s0
        try:
            step = self.sim.step()
        except Diverged as exc:   # a non-finite number, caught before it reached the plant: the run ends
            terms = {name: 0.0 for name in O.DEFAULT_REWARD} | {"diverged": 1.0}
            info = {"t": self.sim.t, "reason": "diverged", "detail": exc.quantity, "success": False, "terms": terms}
            return self._observe(), float(self.weights["diverged"]), True, False, info
        self.last_step = step
        failure = self._is_failed(step) if self._is_failed else None
        completed = not failure and self._is_complete(step)
        truncated = not failure and not completed and self.sim.steps >= self.max_steps
        reason = failure or ("completed" if completed else "duration" if truncated else None)
        success = completed and self._in_goal(step)
        terms = self._terms(step, s0_before, success=success, dropped=failure == "payload_dropped")
        reward = float(O.total_reward(terms, self.weights)[0])
        info = {"t": self.sim.t, "reason": reason, "success": success,
                "terms": {k: float(v[0]) for k, v in terms.items()}}
        return self._observe(), reward, bool(failure or completed), bool(truncated), info

    def _in_goal(self, step) -> bool:
        """The payload, where there is one, ends within ``payload.goal_radius`` of the goal (the metrics' in_goal)."""
        if step.payload_pose is None or self.setup.goal is None:
            return True
        error = float(np.hypot(*(step.payload_pose[:2] - self.setup.goal)))
        return error <= self.scenario.payload.goal_radius

    def _terms(self, step, s0_before, *, success, dropped):
        setup = self.setup
        positions = step.truth.pose[None, :, :2]
        derived = derived_columns(positions, setup)
        clearance = derived["clearance"].min(axis=1) if "clearance" in derived else np.array([np.inf])
        shortfall = np.maximum(2.0 * setup.geometry.body_radius_m - derived["separation"], 0.0)
        payload_error = np.zeros(1)
        if step.payload_pose is not None and setup.goal is not None:
            payload_error = np.array([np.hypot(*(step.payload_pose[:2] - setup.goal))])
        safety = np.array([step.safety.correction if step.safety is not None else 0.0])
        progress = np.array([(setup.coordinator.s0 - s0_before) / setup.path.length])
        return O.reward_terms(rho=step.rho[None], shape_error=derived["shape_error"], progress=progress,
                              payload_error=payload_error, clearance=clearance, separation=shortfall,
                              safety=safety, success=np.array([success]), dropped=np.array([dropped]), dt=self.dt)

    def _observe(self) -> np.ndarray:
        """The observation of the state the next step starts from (true state, no noise drawn)."""
        truth = self.world.sense()
        coordinator = self.setup.coordinator
        rho = coordinator.tracking_errors(truth.position)
        reference = coordinator.reference(rho, 0.0)
        heading = truth.pose[:, 2]   # v: the velocity along the heading (a wheeled robot's own speed)
        v = np.cos(heading) * truth.velocity[:, 0] + np.sin(heading) * truth.velocity[:, 1]
        payload = self.world.payload_pose()
        obs = O.observe(
            self.layout, pose=truth.pose[None], velocity=truth.velocity[None], v=v[None], omega=truth.omega[None],
            ref_position=reference.position[None], ref_velocity=reference.velocity[None],
            leader=reference.leader[None], leader_velocity=reference.leader_velocity[None],
            path_heading=np.array([float(coordinator.path.heading(coordinator.s0))]),
            obstacles=self.setup.obstacles, robot_radius=self.setup.geometry.body_radius_m,
            max_speed=self.scenario.robots.max_speed, max_turn_rate=self.scenario.robots.max_turn_rate,
            payload_pose=None if payload is None or not self.layout.payload else payload[None])
        return obs[0]

    # -- rendering ------------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        from testbed.recording.frames import FrameRenderer, RenderScene, Sample
        from testbed.recording.rig import CameraRig

        options = self.scenario.recorder
        if self._renderer is None:
            renderer = "tiny" if options.renderer == "auto" else options.renderer
            self._renderer = FrameRenderer(RenderScene.from_setup(self.setup), renderer, overlays=options.overlays)
        if self._rig is None:
            self._rig = CameraRig(self._renderer.scene, options)
        if self.last_step is not None:
            sample = Sample.from_step(self.last_step)
        else:
            truth = self.world.sense()
            coordinator = self.setup.coordinator
            sample = Sample(0.0, truth.pose, self.world.payload_pose(), coordinator.positions(), coordinator.leader(),
                            float(coordinator.s0), float(coordinator.formation_value))
        self._rig.advance(sample.t, sample.centroid_xy)
        image = self._renderer.render(sample, self._rig.camera())
        return np.ascontiguousarray(image[..., ::-1])   # the recorder draws BGR (OpenCV); Gymnasium wants RGB

    def _close_world(self):
        if self.world is not None:
            self.world.close()
            self.world = None

    def close(self):
        self._close_world()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
