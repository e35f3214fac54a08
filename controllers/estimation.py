"""State estimation: one extended Kalman filter per robot, all robots advanced at once.

Each robot's state is its planar pose x = (x_m, y_m, heading_rad). At the control rate the
filter *predicts* with the robot's own proprioception — wheel odometry (the encoders' wheel
angular velocities, turned into a forward speed v = r (ω_l + ω_r) / 2) and a gyro (the yaw
rate ω) — through the unicycle model over one period dt,

    x⁺ = x + v dt cos(θ + ω dt / 2),  y⁺ = y + v dt sin(θ + ω dt / 2),  θ⁺ = θ + ω dt,

with Jacobian F = ∂x⁺/∂x and process noise Q from the odometry's and the gyro's noise mapped
through ∂x⁺/∂(v, ω). When an absolute *fix* arrives (an overhead tracker, GPS-like: position
and heading, at ``fix_rate`` Hz, some of them missing — dropout) it *updates* with the
standard EKF step, K = P Hᵀ (H P Hᵀ + R)⁻¹ with H = I (the fix measures the state itself),
the heading innovation wrapped to (−π, π] (Thrun, Burgard & Fox, *Probabilistic Robotics*,
§7.4, the EKF localization step with a direct pose measurement).

Why a short numpy filter and not filterpy (installed): filterpy's ``ExtendedKalmanFilter``
is one object per robot, stepped in a Python loop with its own per-call overhead; here every
robot's 3 × 3 filter is one slice of (m, 3, 3) arrays, so a 30-robot fleet costs one batched
product per step, and ``controllers/`` keeps to plain numpy.
"""

from __future__ import annotations

import numpy as np

from controllers.angles import wrap_angle


class PoseEKF:
    """Batched EKF over m robots' poses (see the module docstring for the model).

    Args:
        initial_pose: (m, 3) the start poses (known: the robots are placed), rad heading.
        initial_std: (3,) or scalar, standard deviation of the initial pose, m, m, rad.
        speed_noise: std of the odometry speed, as a fraction of |v| plus ``speed_noise_floor``
            (m/s): wheel encoders err in proportion to how far the wheels turned.
        speed_noise_floor: m/s.
        gyro_noise: std of the gyro yaw rate, rad/s.
        fix_position_std: std of a fix's position, m.     fix_heading_std: of its heading, rad.
    """

    def __init__(
        self,
        initial_pose: np.ndarray,
        *,
        initial_std=(0.01, 0.01, 0.01),
        speed_noise: float = 0.05,
        speed_noise_floor: float = 0.005,
        gyro_noise: float = 0.02,
        fix_position_std: float = 0.05,
        fix_heading_std: float = 0.05,
    ):
        pose = np.array(initial_pose, dtype=float).reshape(-1, 3)
        m = len(pose)
        self.num_robots = m
        self.pose = pose
        std = np.broadcast_to(np.asarray(initial_std, dtype=float), (3,))
        self.covariance = np.tile(np.diag(std ** 2), (m, 1, 1))
        self.speed_noise = float(speed_noise)
        self.speed_noise_floor = float(speed_noise_floor)
        self.gyro_noise = float(gyro_noise)
        self.fix_covariance = np.diag([fix_position_std ** 2, fix_position_std ** 2, fix_heading_std ** 2])

    def predict(self, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
        """Propagate every robot's pose and covariance over dt with odometry speed v (m,) m/s
        and gyro rate omega (m,) rad/s; returns the predicted poses (m, 3)."""
        v = np.asarray(v, dtype=float)
        omega = np.asarray(omega, dtype=float)
        m = self.num_robots
        mid = self.pose[:, 2] + 0.5 * omega * dt
        c, s = np.cos(mid), np.sin(mid)
        F = np.tile(np.eye(3), (m, 1, 1))
        F[:, 0, 2] = -v * dt * s
        F[:, 1, 2] = v * dt * c
        # ∂x⁺/∂(v, ω): the control noise enters through it
        G = np.zeros((m, 3, 2))
        G[:, 0, 0] = dt * c
        G[:, 1, 0] = dt * s
        G[:, 0, 1] = -0.5 * v * dt * dt * s
        G[:, 1, 1] = 0.5 * v * dt * dt * c
        G[:, 2, 1] = dt
        speed_var = (self.speed_noise * np.abs(v) + self.speed_noise_floor) ** 2
        M = np.zeros((m, 2, 2))
        M[:, 0, 0] = speed_var
        M[:, 1, 1] = self.gyro_noise ** 2
        self.pose = self.pose.copy()
        self.pose[:, 0] += v * dt * c
        self.pose[:, 1] += v * dt * s
        self.pose[:, 2] = wrap_angle(self.pose[:, 2] + omega * dt)
        GT = np.swapaxes(G, 1, 2)
        self.covariance = F @ self.covariance @ np.swapaxes(F, 1, 2) + G @ M @ GT
        return self.pose

    def update(self, fix: np.ndarray, arrived: np.ndarray | None = None) -> np.ndarray:
        """Fuse absolute pose fixes (m, 3) for the robots where ``arrived`` (m,) is True
        (all when None); rows of robots without a fix are ignored. Returns the poses."""
        fix = np.asarray(fix, dtype=float).reshape(-1, 3)
        rows = np.arange(self.num_robots) if arrived is None else np.flatnonzero(arrived)
        if not len(rows):
            return self.pose
        P = self.covariance[rows]
        innovation = fix[rows] - self.pose[rows]
        innovation[:, 2] = wrap_angle(innovation[:, 2])
        S = P + self.fix_covariance
        K = P @ np.linalg.inv(S)                       # H = I
        self.pose = self.pose.copy()
        self.pose[rows] += (K @ innovation[:, :, None])[:, :, 0]
        self.pose[rows, 2] = wrap_angle(self.pose[rows, 2])
        I_K = np.eye(3) - K
        # Joseph form: stays symmetric positive definite in floating point
        self.covariance = self.covariance.copy()
        self.covariance[rows] = I_K @ P @ np.swapaxes(I_K, 1, 2) + K @ self.fix_covariance @ np.swapaxes(K, 1, 2)
        return self.pose

    @property
    def position_std(self) -> np.ndarray:
        """(m,) √(trace of the position covariance), m: the filter's own error scale."""
        return np.sqrt(self.covariance[:, 0, 0] + self.covariance[:, 1, 1])
