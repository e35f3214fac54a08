"""The eq. (1) avoidance term and the clearances (controllers.tracking) are per robot: for a group of
robots near discs and boxes, each robot's row is what it gets alone, and a pose (x, y, φ) may be
given wherever a position is read."""

import numpy as np

from controllers.tracking import clearance, obstacle_avoidance

DISCS = np.array([[1.0, 0.0], [0.0, 2.0]])
RADII = np.array([0.3, 0.2])
BOXES = np.array([[2.0, 1.5, 1.0, 0.4, 0.3], [-1.0, -1.0, 0.5, 2.0, 0.0]])
POSE = np.array([[0.4, 0.2, 0.1], [1.4, 1.0, 2.0], [-0.4, -0.8, -1.2], [0.1, 1.4, 0.7]])
V = np.array([0.3, 0.2, -0.1, 0.4])


def test_a_group_s_avoidance_is_each_robot_s_own():
    kw = dict(robot_radius=0.15, obstacle_distance=0.8, min_obstacle_distance=0.02, brake=True, boxes=BOXES)
    steer, brake = obstacle_avoidance(POSE, V, DISCS, RADII, **kw)
    assert np.count_nonzero(steer) >= 3 and np.any(brake < 1.0)   # the obstacles act on most robots
    for i in range(len(POSE)):
        alone_steer, alone_brake = obstacle_avoidance(POSE[i:i + 1], V[i:i + 1], DISCS, RADII, **kw)
        assert steer[i] == alone_steer[0] and brake[i] == alone_brake[0]


def test_clearance_reads_the_positions_of_poses():
    obstacles = np.column_stack([DISCS, RADII])
    from_poses = clearance(POSE, obstacles, 0.15, boxes=BOXES)
    assert from_poses.shape == (4, 4)
    np.testing.assert_array_equal(from_poses, clearance(POSE[:, :2], obstacles, 0.15, boxes=BOXES))
