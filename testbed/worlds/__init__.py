"""The plants a run can drive: the World interface and the simulator-free worlds (``kinematic``),
the PyBullet world (``bullet``) and the URDF robot it is made of (``robot``).

``testbed.worlds.bullet`` is imported only where a PyBullet world is made, so the kinematic
backends run without loading PyBullet.
"""

from testbed.worlds.kinematic import BACKENDS, IdealWorld, KinematicWorld, RobotStates, World, unicycle_step

__all__ = ["BACKENDS", "IdealWorld", "KinematicWorld", "RobotStates", "World", "unicycle_step"]
