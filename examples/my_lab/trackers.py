"""A lab's own tracker, written outside the testbed: ``tracker: {type: my_lab.trackers:make, gain: 1.5}``.

Proportional + feed-forward, turned into unicycle commands by the heading error: the wanted
velocity is u = ẋ_r + K (x_r − x); the robot drives at the part of ‖u‖ along its heading and
turns towards u at ``turn_gain`` times the heading error. No testbed import: the contract is
``controllers.protocols.TrackerLaw`` — ``command(pose, velocity, ref_position, ref_velocity)``
returning (v, ω), and the testbed saturates to the robot limits afterwards.
"""

import numpy as np


class HeadingTracker:
    def __init__(self, gain: float, turn_gain: float):
        self.gain = gain
        self.turn_gain = turn_gain

    def command(self, pose, velocity, ref_position, ref_velocity):
        u = ref_velocity + self.gain * (ref_position - pose[:, :2])            # m/s, world frame
        heading_error = np.angle(np.exp(1j * (np.arctan2(u[:, 1], u[:, 0]) - pose[:, 2])))
        speed = np.hypot(u[:, 0], u[:, 1])
        return speed * np.cos(heading_error), self.turn_gain * heading_error


def make(*, gain: float = 1.5, turn_gain: float = 4.0, context=None) -> HeadingTracker:
    """The factory the scenario names. Its keyword parameters are the YAML section's fields
    (``--set tracker.gain=2``); ``context`` (the run's facts: robot count, limits, obstacles...)
    is handed over by the testbed because the factory asks for it, and not needed here."""
    if not gain > 0:
        raise ValueError(f"gain must be > 0, got {gain}")
    if not turn_gain > 0:
        raise ValueError(f"turn_gain must be > 0, got {turn_gain}")
    return HeadingTracker(float(gain), float(turn_gain))
