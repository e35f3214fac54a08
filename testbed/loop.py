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

import math
import signal
from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np

from controllers.coordinator import Reference
from controllers.protocols import CoordinatorLaw, SafetyFilter, SafetyResult, TrackerLaw
from controllers.tracking import saturate
from testbed.realism.estimators import Sensing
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
    faults_active: np.ndarray | None = None        # (n_faults,) bool, the scenario's faults active at t
    reference_received: np.ndarray | None = None   # (m, 2) x_id the trackers used (over the links), or None: reference.position
    reference_age: np.ndarray | None = None        # (m,) s since that reference was sent
    wheel_command: tuple | None = None             # (v, omega) the wheels got after the actuation faults, or None: command
    faults: tuple = ()                             # labels of the faults active at t (the video's status line)
    replans: int = 0                               # the leader's path re-planned so far (a knocked crate's recovery)


class Observer(Protocol):
    def on_start(self, sim: "Simulation") -> None: ...

    def on_step(self, step: Step) -> None: ...

    def on_end(self, sim: "Simulation", outcome: "Outcome") -> None: ...


@dataclass
class Outcome:
    """How a run ended. ``reason``: completed | payload_dropped | duration | interrupted | diverged | error.

    ``detail``: for ``diverged`` the first non-finite quantity (e.g. ``rho``); for ``error``
    the one-line reason the run was stopped (e.g. a failed log write, or ``tracker: RuntimeError:
    ...`` for a plug-in that failed). ``section``: the plug-in section (coordinator | tracker |
    safety) whose object raised or returned a malformed value (``PluginFailed``), else None.
    """

    reason: str
    sim_time: float
    steps: int
    signal_number: int | None = None
    detail: str | None = None
    section: str | None = None

    @property
    def completed(self) -> bool:
        return self.reason == "completed"

    @property
    def interrupted(self) -> bool:
        return self.reason == "interrupted"


class Diverged(Exception):
    """A control step met a non-finite number; ``quantity`` names the first one (see ``first_non_finite``)."""

    def __init__(self, quantity: str):
        super().__init__(f"{quantity} is not finite")
        self.quantity = quantity


class PluginFailed(Exception):
    """The object of a plug-in section (``section``: coordinator | tracker | safety) raised during
    a control step, or returned a value of the wrong shape or type: the loop stops in order and
    ends with reason ``error``, the detail ``section: what went wrong`` in one line."""

    def __init__(self, section: str, message: str):
        super().__init__(f"{section}: {message}")
        self.section = section


def _plugin(section: str, method, *args, **kwargs):
    """``method(*args, **kwargs)`` of a plug-in; what it raises becomes ``PluginFailed`` (one line)."""
    try:
        return method(*args, **kwargs)
    except (Diverged, StopRun):
        raise
    except Exception as exc:
        text = " ".join(str(exc).split())
        raise PluginFailed(section, f"{type(exc).__name__}: {text}" if text else type(exc).__name__) from exc


def _checked(section: str, what: str, value, shape: tuple):
    """``value`` as an array of numbers of ``shape``, or ``PluginFailed`` naming the section, what,
    the expected and the actual shape (a (1,) or (m, 2) command is never broadcast to the robots).
    An ndarray of floats, the usual case, is returned as it is."""
    try:
        array = value if type(value) is np.ndarray else np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PluginFailed(section, f"{what} must be numbers of shape {shape}, got {type(value).__name__} "
                           f"({' '.join(str(exc).split())})") from None
    if array.shape != shape or array.dtype.kind not in "fiu":
        raise PluginFailed(section, f"{what} must be numbers of shape {shape}, got shape {array.shape} of "
                           f"{array.dtype}")
    return array


def _command(section: str, what: str, pair, m: int) -> tuple:
    """A plug-in's (v, ω), each checked to be m numbers (``_checked``)."""
    try:
        v, omega = pair
    except (TypeError, ValueError):
        raise PluginFailed(section, f"{what} must return (v, omega), got {type(pair).__name__}") from None
    return _checked(section, f"{what} v", v, (m,)), _checked(section, f"{what} omega", omega, (m,))


class StopRun(Exception):
    """Raised by an observer that cannot go on (e.g. its file could not be written), or inside the
    step by a law that cannot (a ROS 2 tracker stand-in whose robot node died): the loop stops in
    order, as after an interruption, and ends with reason ``error`` and this message (a step
    stopped this way is not logged)."""


class _StepAbandoned(BaseException):
    """Raised by the signal handler inside a control step (BaseException: no ``except
    Exception`` in a plug-in swallows it)."""


_SHORT = 64   # up to this many numbers, Python's sum of a list costs less than numpy's reduction


def _sum(array: np.ndarray) -> float:
    """The sum of an array's entries, finite unless one is NaN or ±inf (or it overflows): on a
    short vector or matrix Python's sum of its list."""
    if array.size > _SHORT or array.ndim > 2:
        return float(array.sum())
    listed = array.tolist()
    return listed if array.ndim == 0 else sum(listed) if array.ndim == 1 else sum(map(sum, listed))


def first_non_finite(named) -> str | None:
    """The name of the first array in ``named`` ((name, array or None) pairs) holding a NaN or ±inf."""
    for name, value in named:
        if value is not None and not np.isfinite(value).all():
            return name
    return None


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
    estimator: Callable | None = None
    faults: object | None = None
    links: object | None = None
    goal_shift: Callable | None = None
    recovery: Callable | None = None   # (t, payload pose) at each step's start: may re-plan the leader's path

    def __post_init__(self):
        self.dt = float(self.world.control_dt)
        self.t = 0.0
        self.steps = 0
        if self.links is not None:
            self._leader = self.coordinator.positions().mean(axis=0)
        self._failed_told = 0   # how many failed robots the safety filter was told of (set_failed)

    @np.errstate(over="ignore", invalid="ignore", divide="ignore")
    def step(self) -> Step:
        """One control step: sense → (faults switch) → estimate → communicate ρ_i up →
        coordinate → communicate x_id, ẋ_id down → track → saturate → filter → faults on
        actuation → world.

        numpy's floating-point warnings are off inside it: a number that overflows or turns
        NaN (a huge sensing noise, a gain out of range) ends the run as ``diverged``, naming the
        first quantity, instead of printing a warning per operation it passes through.

        Each stage the scenario does not use is skipped (no faults, perfect links, the noisy
        estimator, no safety filter): the step is then exactly the testbed's original one, bit
        for bit.
        """
        truth = self.world.sense()
        faults = self.faults
        active = faults.update(self.t, self.world) if faults else None
        if faults and self.safety is not None:
            self._tell_failed(faults.failed)
        if self.estimator is None:
            measured = self.sensing.measure(truth, self.rng)
        else:
            measured = self.estimator(truth, self.world, self.rng, self.steps, faults.dropout() if faults else None)
        payload_pose = self.world.payload_pose()
        if self.recovery is not None:
            self.recovery(self.t, payload_pose)
        extra = 0.0 if self.extra_error is None else float(self.extra_error(payload_pose))

        # carrying: a plate that slid on the decks moves the formation's goal (testbed.realism.payload)
        shift = None if self.goal_shift is None else self.goal_shift(payload_pose, truth.position, self.coordinator.s0)
        links = self.links
        received = age = None
        coordinator, m = self.coordinator, len(truth.pose)
        if links is None:
            rho = _checked("coordinator", "tracking_errors()", _plugin(
                "coordinator", coordinator.tracking_errors, measured.position if shift is None else measured.position - shift),
                (m,))
        else:
            # each robot measures ρ_i against the reference it last received, and reports it
            gap = measured.position - links.reference_position
            length = np.hypot(*(truth.position - self._leader).T)
            rho = links.report(np.hypot(gap[:, 0], gap[:, 1]), length)
        measured_rho = rho
        keep_out = None
        if faults:
            rho = faults.reports(rho)
            if faults.failed.any():   # a failed robot: the others are not waited for while it keeps them off
                keep_out = faults.keep_out_m(self.tracker)
                if hasattr(coordinator, "hold_exempt"):
                    coordinator.hold_exempt = faults.blocked(coordinator.positions(), truth.position, keep_out)
        reference = _plugin("coordinator", coordinator.reference, rho, extra)
        ref_position = _checked("coordinator", "reference().position", getattr(reference, "position", None), (m, 2))
        ref_velocity = _checked("coordinator", "reference().velocity", getattr(reference, "velocity", None), (m, 2))
        if shift is not None:
            ref_position = ref_position + shift
            received = ref_position
        if links is not None:
            self._leader = reference.leader
            ref_position, ref_velocity, age = links.broadcast(ref_position, ref_velocity, length)
            received = ref_position
        if keep_out is not None:   # and they go round it
            ref_position = faults.detour(ref_position, truth.position, keep_out, ref_velocity)
        v, omega = _command("tracker", "command()", _plugin("tracker", self.tracker.command, measured.pose,
                                                            measured.velocity, ref_position, ref_velocity), m)
        if keep_out is not None:   # and do not run into it
            v = faults.brake(measured.pose, v, truth.position)
        nominal = Command(*saturate(v, omega, *self.limits))
        report = None
        command = nominal
        if self.safety is not None:
            report = _plugin("safety", self.safety.filter, measured.pose, measured.velocity, nominal.v, nominal.omega)
            filtered = getattr(report, "v", None), getattr(report, "omega", None)
            if filtered[0] is not nominal.v or filtered[1] is not nominal.omega:
                command = Command(*_command("safety", "filter()", filtered, m))
            # else the filter handed the nominal arrays back (most steps): checked and finite with v, ω
        self._check_finite(truth, measured, rho, reference, v, omega, None if command is nominal else command,
                           payload_pose)

        _plugin("coordinator", coordinator.advance, rho, self.dt, extra, reference=reference)
        v, omega = command.v, command.omega
        if faults:
            v, omega = faults.actuation(v, omega)
        positions = _checked("coordinator", "positions()", _plugin("coordinator", coordinator.positions), (m, 2))
        self.world.actuate(v, omega, positions if shift is None else positions + shift)
        self.world.advance()

        step = Step(self.steps, self.t, truth, measured, measured_rho, reference, nominal, command, report,
                    payload_pose, extra, active, received, age, None if v is command.v else (v, omega),
                    () if active is None else tuple(label for label, on in zip(faults.labels, active) if on),
                    0 if self.recovery is None else self.recovery.replans)
        self.steps += 1
        self.t = self.steps * self.dt
        return step

    def _tell_failed(self, failed: np.ndarray) -> None:
        """``set_failed`` of the safety filter (``controllers.protocols.SafetyFilter``), when the failed set grew."""
        count = int(failed.sum())
        if count != self._failed_told:   # robots only ever join the set: its size says whether it changed
            self._failed_told = count
            told = getattr(self.safety, "set_failed", None)
            if told is not None:
                told(failed.copy())

    @staticmethod
    def _check_finite(truth, measured, rho, reference, v, omega, command, payload_pose) -> None:
        """Raise ``Diverged`` before a non-finite command reaches the plant (``command``: the
        safety filter's, or None without one).

        The common case costs a few sums: of the true poses, ρ, the tracker's own (v, ω) (before
        saturation, which would clip an inf away), the applied command when a safety filter
        changed it, and the payload pose; a NaN or inf anywhere upstream (references, their
        velocities) reaches the tracker's command. Such a sum is finite unless some entry is
        NaN or ±inf (or it overflows; then the exact test below finds nothing); only then is
        each quantity tested, in the order the step computed them, to name the first.
        """
        v, omega = np.asarray(v), np.asarray(omega)
        total = _sum(truth.pose) + _sum(rho) + _sum(v) + _sum(omega)
        if command is not None:   # what the safety filter made of the command
            total += _sum(command.v) + _sum(command.omega)
        if payload_pose is not None:
            total += _sum(payload_pose)
        if math.isfinite(total):
            return
        name = first_non_finite((("truth.pose", truth.pose), ("truth.velocity", truth.velocity),
                                 ("payload_pose", payload_pose), ("measured.pose", measured.pose), ("rho", rho),
                                 ("reference.position", reference.position),
                                 ("reference.velocity", reference.velocity), ("tracker.v", v),
                                 ("tracker.omega", omega),
                                 ("command.v", None if command is None else command.v),
                                 ("command.omega", None if command is None else command.omega)))
        if name is not None:
            raise Diverged(name)

    def run(self, duration: float, observers: Sequence[Observer] = (), *, handle_signals: bool = True) -> Outcome:
        """Step until completed, failed, ``duration`` s of simulated time, or a signal.

        SIGINT and SIGTERM are turned into an orderly stop: while observers run, the handler
        only notes the signal and the loop stops after them (so no observer is cut off half-way
        through, say, reading a frame from a render worker); inside the control step's own
        computation (a stiff descent, a slow plug-in) it abandons that step at once, which is
        never logged. Then ``on_end`` finalizes the video and log; the caller decides the exit
        code.
        """
        max_steps = int(round(duration / self.dt))
        previous = {}
        caught: list[int] = []
        stepping = [False]   # inside self.step(): a signal may abandon it
        if handle_signals:
            def _note(signum, frame):
                caught.append(signum)
                if stepping[0]:
                    stepping[0] = False
                    raise _StepAbandoned()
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
                try:
                    stepping[0] = True
                    try:
                        step = self.step()
                    finally:
                        stepping[0] = False
                except Diverged as exc:
                    outcome = Outcome("diverged", self.t, self.steps, detail=exc.quantity)
                    break
                except PluginFailed as exc:
                    outcome = Outcome("error", self.t, self.steps, detail=str(exc), section=exc.section)
                    break
                except StopRun as exc:   # a stage of the step cannot go on (a remote robot is gone)
                    outcome = Outcome("error", self.t, self.steps, detail=str(exc))
                    break
                except _StepAbandoned:
                    outcome = Outcome("interrupted", self.t, self.steps, caught[0])
                    break
                try:
                    for obs in observers:
                        obs.on_step(step)
                except StopRun as exc:
                    outcome = Outcome("error", self.t, self.steps, detail=str(exc))
                    break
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
                failure = None
                for obs in observers:   # each one, even after another failed: the video still closes
                    try:
                        obs.on_end(self, outcome)
                    except Exception as exc:
                        failure = failure or exc
                if failure is not None:
                    raise failure
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
        return outcome
