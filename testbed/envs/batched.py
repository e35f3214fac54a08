"""The batched kinematic backend: B independent copies of one kinematic scenario as one array program.

Each copy is what ``testbed.runner.run`` does on the ``kinematic`` backend — sense (with its
own seeded sensor noise) → coordinate → track → actuate → unicycle step — with the world,
the coordinator and the tracker vectorized over a leading axis of B environments
(``controllers.batched``). Environment b's trajectory equals the unbatched run of the same
scenario with seed ``seeds[b]`` (and tracker gains ``gamma[b]``, ``k[b]`` when given), to
1e-12 (``tests/envs/test_batched.py``).

What is batched: the paper's coordinator and tracker (``type: paper``), no safety filter;
other plug-in types are refused. Not batched: payloads (the kinematic world carries none, as
in the unbatched run) and the PyBullet and ideal plants (``testbed.envs.FormationEnv`` runs
those, one at a time).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from controllers.batched import (
    BatchedCommand,
    BatchedCoordinator,
    BatchedReference,
    BatchedTracker,
    saturate,
    unicycle_step,
)
from testbed import build
from testbed.scenario import Scenario, load_scenario


@dataclass(frozen=True)
class BatchStep:
    """One control step of every environment, at each one's start time ``t`` (B,).

    pose, velocity: (B, m, 3) and (B, m, 2) true state at t.  measured_pose: (B, m, 3) what the
    controllers saw.  reference: the coordinator's output.  nominal: the tracker's command
    saturated to the robot limits, as the loop saturates it; command: what was applied (the nominal one unless a ``command`` function replaced it).
    shape_error: (B,) max pair | ‖x_i − x_j‖ − d_ij | at t, m.  completed: (B,) the run's
    completion check, on the state after this step.  truncated: (B,) the scenario's duration is used up
    (and the run did not complete).  diverged: (B,) the command to apply held a NaN (an agent's
    action): as in the unbatched loop it never reached that copy's plant, which stays where it
    was (pose, v, ω finite), and the copy's run ends there (neither completed nor truncated).
    """

    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    measured_pose: np.ndarray
    reference: BatchedReference
    nominal: BatchedCommand
    command: BatchedCommand
    shape_error: np.ndarray
    completed: np.ndarray
    truncated: np.ndarray
    diverged: np.ndarray


def load_kinematic(scenario: Scenario | str | None, overrides=None) -> Scenario:
    """A scenario (object, library name or file, with overrides) on the kinematic backend."""
    if isinstance(scenario, Scenario):
        if overrides:
            from testbed.scenario import scenario_from_dict

            scenario = scenario_from_dict(scenario.to_dict(), overrides=overrides)
        return scenario.replace(backend="kinematic") if scenario.backend != "kinematic" else scenario
    return load_scenario(scenario, overrides=overrides, backend="kinematic")


class BatchedKinematic:
    """B copies of a kinematic scenario stepped together.

    Args:
        scenario: a Scenario, library name or YAML file (its backend is set to kinematic).
        num_envs: B.
        overrides: scenario overrides ({"tracker.gamma": 4} or --set strings).
        seeds: (B,) seed of each copy's one random generator (its sensor noise); default
            scenario.seed + 0 … B − 1.
        gamma, k: (B,) tracker gains per copy (default: the scenario's, for all).
    """

    def __init__(self, scenario: Scenario | str | None, num_envs: int, *, overrides=None, seeds=None,
                 gamma=None, k=None):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be ≥ 1, got {num_envs}")
        self.scenario = load_kinematic(scenario, overrides)
        self.setup = build.prepare(self.scenario)
        unbatched = {kind: name for kind, name in self.setup.types.items()
                     if name != {"coordinator": "paper", "tracker": "paper", "safety": "none"}[kind]}
        if unbatched:
            kind, name = next(iter(unbatched.items()))
            raise ValueError(f"{kind}.type: the batched backend runs the paper's coordinator and tracker without a "
                             f"safety filter, not {name!r}")
        self.limits = self.setup.limits
        self.num_envs = int(num_envs)
        self.num_robots = self.scenario.robots.count
        self.dt = 1.0 / self.scenario.rates.control_hz
        self.max_steps = int(round(self.scenario.duration / self.dt))
        self.coordinator = BatchedCoordinator(self.setup.coordinator, self.num_envs)
        self.tracker = BatchedTracker(self.setup.tracker, self.num_envs, gamma=gamma, k=k)
        self.position_noise = self.scenario.sensing.position_noise
        self.heading_noise = self.scenario.sensing.heading_noise
        self.tolerance = self.scenario.completion.tolerance
        formation = self.setup.formation
        live = formation.edge_weight > 0
        self._edges = formation.live_edges
        self._edge_length = np.sqrt(formation.edge_sq_length[live])
        self.seeds = np.asarray(self.scenario.seed + np.arange(self.num_envs) if seeds is None else seeds, dtype=np.int64)
        if self.seeds.shape != (self.num_envs,):
            raise ValueError(f"seeds must have {self.num_envs} entries, got shape {self.seeds.shape}")
        self.rngs = [np.random.default_rng(int(s)) for s in self.seeds]
        start = np.asarray(self.setup.start_pose, dtype=float)
        self._start_pose = start
        self.pose = np.repeat(start[None], self.num_envs, axis=0)
        self.v = np.zeros((self.num_envs, self.num_robots))
        self.omega = np.zeros((self.num_envs, self.num_robots))
        self.steps = np.zeros(self.num_envs, dtype=np.int64)

    def reset(self, mask=None, seeds=None) -> None:
        """Restart the copies where ``mask`` (B,) is True (all by default); ``seeds`` (as many
        as restarted copies) reseeds their generators, else each keeps drawing from its own."""
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        which = np.flatnonzero(mask)
        if seeds is not None:
            seeds = np.broadcast_to(np.asarray(seeds, dtype=np.int64), (len(which),))
            for b, s in zip(which, seeds):
                self.seeds[b] = s
                self.rngs[b] = np.random.default_rng(int(s))
        self.pose[mask] = self._start_pose
        self.v[mask] = 0.0
        self.omega[mask] = 0.0
        self.steps[mask] = 0
        self.coordinator.reset(mask)

    def velocity(self) -> np.ndarray:
        """(B, m, 2) world-frame velocity of each robot's centre, m/s (the kinematic world's sense)."""
        heading = self.pose[..., 2]
        out = np.empty(self.pose.shape[:2] + (2,))
        np.multiply(self.v, np.cos(heading), out=out[..., 0])
        np.multiply(self.v, np.sin(heading), out=out[..., 1])
        return out

    def _measure(self, pose: np.ndarray) -> np.ndarray:
        """Each copy's Gaussian sensor noise from its own generator, in the draws ``Sensing.measure`` makes."""
        if self.position_noise <= 0 and self.heading_noise <= 0:
            return pose
        measured = pose.copy()
        m = self.num_robots
        for b, rng in enumerate(self.rngs):
            if self.position_noise > 0:
                measured[b, :, :2] += rng.normal(0.0, self.position_noise, size=(m, 2))
            if self.heading_noise > 0:
                measured[b, :, 2] += rng.normal(0.0, self.heading_noise, size=m)
        return measured

    def shape_error(self, positions: np.ndarray, *, exact: bool = False) -> np.ndarray:
        """(B,) max over live edges of | ‖x_i − x_j‖ − d_ij | for positions (B, m, 2), m.

        exact: the lengths by np.hypot, as ``FormationConstraint.shape_error`` takes them (what
        the completion check compares with its tolerance); else by a square root, several
        times cheaper and within an ulp of it.
        """
        if not len(self._edges):
            return np.zeros(len(positions))
        px, py = positions[..., 0].copy(), positions[..., 1].copy()
        i, j = self._edges[:, 0], self._edges[:, 1]
        dx, dy = px[:, i] - px[:, j], py[:, i] - py[:, j]
        length = np.hypot(dx, dy) if exact else np.sqrt(dx * dx + dy * dy)
        return np.abs(length - self._edge_length).max(axis=1)

    def step(self, command: Callable[[BatchedCommand], tuple[np.ndarray, np.ndarray]] | None = None) -> BatchStep:
        """One control step of every copy: sense → coordinate → track → actuate → advance.

        command: given the tracker's command, returns the (v, ω) (B, m) to apply instead (an
        agent's action); None applies the tracker's.
        """
        pose = self.pose
        velocity = self.velocity()
        measured = self._measure(pose)
        coordinator = self.coordinator
        rho = coordinator.tracking_errors(measured[..., :2])
        reference = coordinator.reference(rho)
        raw = self.tracker.command(measured, velocity, reference.position, reference.velocity)
        nominal = BatchedCommand(*saturate(raw.v, raw.omega, *self.limits), raw.rho, raw.delta_phi, raw.heading_ref,
                                 raw.avoidance)
        applied = nominal
        if command is not None:
            v, omega = command(nominal)
            applied = BatchedCommand(np.asarray(v, dtype=float), np.asarray(omega, dtype=float), nominal.rho,
                                     nominal.delta_phi, nominal.heading_ref, nominal.avoidance)
        coordinator.advance(reference, self.dt)
        # a copy whose command is not finite diverged: its plant keeps its state (Diverged in the loop)
        diverged = ~(np.isfinite(applied.v).all(axis=1) & np.isfinite(applied.omega).all(axis=1))
        if diverged.any():
            keep = diverged[:, None]
            self.v = np.where(keep, self.v, applied.v)
            self.omega = np.where(keep, self.omega, applied.omega)
            self.pose = np.where(keep[..., None], pose, unicycle_step(pose, self.v, self.omega, self.dt))
        else:
            self.v = applied.v.copy()
            self.omega = applied.omega.copy()
            self.pose = unicycle_step(pose, self.v, self.omega, self.dt)

        t = self.steps * self.dt
        self.steps += 1
        shape_error = self.shape_error(pose[..., :2])
        # the run's completion check, on the state after the step: the robots where they now are
        # against the references the coordinator advanced to
        completed = coordinator.at_end.copy()
        if completed.any():   # only where it can decide
            after = self.pose[..., :2]
            which = np.flatnonzero(completed)
            completed[which] = ((coordinator.tracking_errors(after)[which].max(axis=1) <= self.tolerance)
                                & (self.shape_error(after[which], exact=True) <= self.tolerance))
        completed &= ~diverged
        truncated = ~completed & ~diverged & (self.steps >= self.max_steps)
        return BatchStep(t, pose, velocity, measured, reference, nominal, applied, shape_error, completed, truncated,
                         diverged)
