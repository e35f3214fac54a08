"""What the controllers see of the robots' state: ``sensing.estimator`` truth | noisy | ekf.

* ``truth`` — the plant's state itself.
* ``noisy`` — the true pose plus Gaussian noise (``Sensing``, the testbed's model
  before estimators existed; bitwise the same draws).
* ``ekf`` — ``controllers.estimation.PoseEKF`` per robot: wheel odometry (the world's encoder
  speeds, so wheel slip and wheel noise show in it, times 1 + ``odometry_noise``·n) and a gyro
  (the true yaw rate + ``gyro_noise``·n) at the control rate, absolute pose fixes (true pose +
  ``fix_noise`` / ``fix_heading_noise``) at the first control step of each 1 / ``fix_rate`` s, each missing with
  probability ``fix_loss``. The velocity handed on is the odometry speed along the estimated
  heading.

A ``sensor_dropout`` fault (``dropout`` mask) stops a robot's measurements: ``truth`` and
``noisy`` hold the robot's last value, the EKF fuses no fixes for it (it still predicts: the
odometry and gyro are on board). Draws from the run's generator, in this order per step:
gyro (m), odometry (m; not at step 0, which predicts nothing); at a fix step the fixes (m, 3)
and, with fix_loss, m uniforms. ``noisy`` draws the position noise (m, 2), then the heading
noise (m), each only when its standard deviation is above 0, also for dropped robots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.estimation import PoseEKF
from testbed.worlds import RobotStates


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


class Held:
    """Truth or the noisy model, with dropouts holding a robot's last value."""

    def __init__(self, measure):
        self._measure = measure
        self._last: RobotStates | None = None

    def __call__(self, truth: RobotStates, world, rng, index: int, dropout) -> RobotStates:
        measured = self._measure(truth, rng)
        if dropout is not None and self._last is not None and dropout.any():
            keep = dropout
            measured = RobotStates(np.where(keep[:, None], self._last.pose, measured.pose),
                                   np.where(keep[:, None], self._last.velocity, measured.velocity),
                                   np.where(keep, self._last.omega, measured.omega))
        self._last = measured
        return measured


class Ekf:
    """The ``ekf`` estimator (see the module docstring)."""

    def __init__(self, sensing, start_pose: np.ndarray, control_hz: float):
        self.sensing = sensing
        self.dt = 1.0 / control_hz
        self.fixes_per_step = sensing.fix_rate / control_hz
        # k · fix_rate / control_hz can land a rounding below the whole number of fixes it is
        # (7 Hz at 10 Hz: 90 · 0.7 = 62.99999999999999): counted nudged up, that fix is not a step late
        self._fix_count_per_step = self.fixes_per_step * (1.0 + 1e-12)
        self.filter = PoseEKF(start_pose, speed_noise=max(sensing.odometry_noise, 1e-3),
                              gyro_noise=max(sensing.gyro_noise, 1e-4),
                              fix_position_std=max(sensing.fix_noise, 1e-4),
                              fix_heading_std=max(sensing.fix_heading_noise, 1e-4))

    def __call__(self, truth: RobotStates, world, rng, index: int, dropout) -> RobotStates:
        s, m = self.sensing, len(truth.pose)
        speed = np.zeros(m)
        gyro = truth.omega + s.gyro_noise * rng.standard_normal(m)
        if index > 0:
            speed = world.odometry_speed() * (1.0 + s.odometry_noise * rng.standard_normal(m))
            self.filter.predict(speed, gyro, self.dt)
        per_step = self._fix_count_per_step
        if index == 0 or int(index * per_step) > int((index - 1) * per_step):
            fix = truth.pose + rng.standard_normal((m, 3)) * [s.fix_noise, s.fix_noise, s.fix_heading_noise]
            arrived = np.ones(m, dtype=bool) if s.fix_loss <= 0 else rng.random(m) >= s.fix_loss
            if dropout is not None:
                arrived &= ~dropout
            self.filter.update(fix, arrived)
        pose = self.filter.pose.copy()
        velocity = speed[:, None] * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
        return RobotStates(pose, velocity, gyro)


def make_estimator(scenario, start_pose: np.ndarray):
    """The scenario's estimator as a function (truth, world, rng, step index, dropout) -> measured."""

    s = scenario.sensing
    if s.estimator == "ekf":
        return Ekf(s, start_pose, scenario.rates.control_hz)
    if s.estimator == "truth":
        return Held(lambda truth, rng: truth)
    return Held(Sensing(s.position_noise, s.heading_noise).measure)
