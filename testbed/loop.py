"""The control loop: one function reads a control step top to bottom.

    sense (true state; the measurement adds seeded noise) → coordinate (virtual leader and
    virtual vehicles) → track (v, ω per robot, with obstacle avoidance) → saturate to the robot
    limits → safety filter (optional) → actuate → advance the plant by one control period →
    observe (logger, recorder, progress, termination).

The coordinator, tracker and safety filter are any objects meeting ``controllers.protocols``
(the paper's are the default; a scenario's ``type:`` sections choose others).

Observers watch the loop through three hooks called in a fixed order — ``on_start`` once,
``on_step`` after every control step, ``on_end`` once (also after an interruption) — and never
change what the loop computes: a run with or without a recorder gives the same log.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np

from controllers.coordinator import Reference
from controllers.protocols import CoordinatorLaw, SafetyFilter, SafetyResult, TrackerLaw
from controllers.tracking import saturate
from testbed.worlds import RobotStates, World


@dataclass(frozen=True)
class Command:
    """(v, ω) per robot: v (m,) m/s, omega (m,) rad/s."""

    v: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class Step:
    """Everything known about one control step, at its start time ``t``.

    ``truth`` is the plant's state at t, ``measured`` what the controller saw (with noise),
    ``rho`` the tracking errors ρ_i the coordinator measured, ``reference`` its output the
    tracker used, ``nominal`` the tracker's command saturated to the robot limits, ``command``
    what was applied over [t, t + dt) (``nominal`` unless the safety filter changed it),
    ``safety`` the filter's report (None without a filter), ``payload_pose`` the payload at t
    (or None), ``extra_error`` what was added to ρ_a besides the robots' errors (a pushed
    crate's course error).
    """

    index: int
    t: float
    truth: RobotStates
    measured: RobotStates
    rho: np.ndarray
    reference: Reference
    nominal: Command
    command: Command
    safety: SafetyResult | None
    payload_pose: np.ndarray | None
    extra_error: float


class Observer(Protocol):
    def on_start(self, sim: "Simulation") -> None: ...

    def on_step(self, step: Step) -> None: ...

    def on_end(self, sim: "Simulation", outcome: "Outcome") -> None: ...


@dataclass
class Outcome:
    """How a run ended. ``reason``: completed | payload_dropped | duration | interrupted."""

    reason: str
    sim_time: float
    steps: int
    signal_number: int | None = None

    @property
    def completed(self) -> bool:
        return self.reason == "completed"

    @property
    def interrupted(self) -> bool:
        return self.reason == "interrupted"


@dataclass(frozen=True)
class Sensing:
    """Gaussian measurement noise on position (m) and heading (rad), standard deviations."""

    position_noise: float = 0.0
    heading_noise: float = 0.0

    def measure(self, truth: RobotStates, rng: np.random.Generator) -> RobotStates:
        if self.position_noise <= 0 and self.heading_noise <= 0:
            return truth
        pose = truth.pose.copy()
        m = len(pose)
        if self.position_noise > 0:
            pose[:, :2] += rng.normal(0.0, self.position_noise, size=(m, 2))
        if self.heading_noise > 0:
            pose[:, 2] += rng.normal(0.0, self.heading_noise, size=m)
        return RobotStates(pose, truth.velocity, truth.omega)


@dataclass
class Simulation:
    """A world driven by a coordinator, a tracker and (optionally) a safety filter.

    Args:
        world: the plant (kinematic, ideal or PyBullet), see ``testbed.worlds.World``.
        coordinator: a ``controllers.protocols.CoordinatorLaw`` (the paper's: virtual leader +
            virtual vehicles).
        tracker: a ``controllers.protocols.TrackerLaw`` (the paper's: Algorithm III.1 with
            obstacle avoidance).
        rng: the run's one random generator (sensor noise draws from it).
        sensing: measurement noise.
        limits: (v_max m/s, ω_max rad/s) every command is saturated to (``controllers.saturate``).
        safety: a ``controllers.protocols.SafetyFilter`` applied after saturation, or None.
        extra_error: called with the payload pose (or None) each step; its value (m) is added
            to ρ_a so the leader also waits for it (e.g. a pushed crate off its course).
        is_complete: called after each step; True ends the run as completed.
        is_failed: called after each step; a non-empty string ends the run with that reason.
    """

    world: World
    coordinator: CoordinatorLaw
    tracker: TrackerLaw
    rng: np.random.Generator
    sensing: Sensing = field(default_factory=Sensing)
    limits: tuple[float, float] = (np.inf, np.inf)
    safety: SafetyFilter | None = None
    extra_error: Callable[[np.ndarray | None], float] | None = None
    is_complete: Callable[[Step], bool] | None = None
    is_failed: Callable[[Step], str | None] | None = None

    def __post_init__(self):
        self.dt = float(self.world.control_dt)
        self.t = 0.0
        self.steps = 0

    def step(self) -> Step:
        """One control step: sense → coordinate → track → saturate → filter → actuate → advance."""
        truth = self.world.sense()
        measured = self.sensing.measure(truth, self.rng)
        payload_pose = self.world.payload_pose()
        extra = 0.0 if self.extra_error is None else float(self.extra_error(payload_pose))

        rho = self.coordinator.tracking_errors(measured.position)
        reference = self.coordinator.reference(rho, extra)
        v, omega = self.tracker.command(measured.pose, measured.velocity, reference.position, reference.velocity)
        nominal = Command(*saturate(v, omega, *self.limits))
        report = None
        command = nominal
        if self.safety is not None:
            report = self.safety.filter(measured.pose, measured.velocity, nominal.v, nominal.omega)
            command = Command(report.v, report.omega)

        self.coordinator.advance(rho, self.dt, extra, reference=reference)
        self.world.actuate(command.v, command.omega, self.coordinator.positions())
        self.world.advance()

        step = Step(self.steps, self.t, truth, measured, rho, reference, nominal, command, report, payload_pose, extra)
        self.steps += 1
        self.t = self.steps * self.dt
        return step

    def run(self, duration: float, observers: Sequence[Observer] = (), *, handle_signals: bool = True) -> Outcome:
        """Step until completed, failed, ``duration`` s of simulated time, or a signal.

        SIGINT and SIGTERM are turned into an orderly stop: the handler only notes the signal,
        and the loop stops after the control step in progress (so no observer is cut off
        half-way through, say, reading a frame from a render worker), then calls ``on_end``
        so the video and log are finalized; the caller decides the exit code.
        """
        max_steps = int(round(duration / self.dt))
        previous = {}
        caught: list[int] = []
        if handle_signals:
            def _note(signum, frame):
                caught.append(signum)
            for sig in (signal.SIGINT, signal.SIGTERM):
                try:
                    previous[sig] = signal.signal(sig, _note)
                except ValueError:  # not the main thread: leave signals alone
                    break
        outcome = None
        try:
            for obs in observers:
                obs.on_start(self)
            while self.steps < max_steps and not caught:
                step = self.step()
                for obs in observers:
                    obs.on_step(step)
                failure = self.is_failed(step) if self.is_failed else None
                if failure:
                    outcome = Outcome(failure, self.t, self.steps)
                    break
                if self.is_complete is not None and self.is_complete(step):
                    outcome = Outcome("completed", self.t, self.steps)
                    break
            else:
                outcome = (Outcome("interrupted", self.t, self.steps, caught[0]) if caught
                           else Outcome("duration", self.t, self.steps))
        finally:
            if outcome is None:  # an exception is on its way out: still close the files
                outcome = Outcome("error", self.t, self.steps)
            # further signals while the observers finish their files are noted, not acted on
            try:
                for obs in observers:
                    obs.on_end(self, outcome)
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
        return outcome
