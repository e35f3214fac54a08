"""The barrier filter's row keys (controllers.barrier): the warm start looks each row's multiplier of
the last step up by its key, so no two rows of a step may share one. Checked where every kind of
row is present at once: robot pairs, and robots against obstacles from all three sources (discs,
the arena's four walls, an extra clearance function), with more robots than obstacle columns."""

import numpy as np

from controllers.barrier import BarrierFilter, disc_clearance


def test_every_barrier_row_has_a_key_of_its_own():
    m = 12
    rng = np.random.default_rng(4)
    pose = np.column_stack([rng.uniform(-3.0, 3.0, (m, 2)), rng.uniform(-np.pi, np.pi, m)])
    f = BarrierFilter(robot_radius=0.15, max_speed=0.5, max_turn_rate=2.0, control_dt=1 / 30,
                      sensing_radius=100.0,   # every pair and every robot–obstacle row is in range
                      obstacles=[[8.0, 0.0, 0.5], [-8.0, 1.0, 0.3]], boundary=[-10.0, -10.0, 10.0, 10.0],
                      clearances=[disc_clearance([[0.0, 8.0, 0.4], [0.0, -8.0, 0.4], [5.0, 5.0, 0.2]])])
    robot_i, robot_j, _, _, _, keys = f._rows(pose)
    columns = 2 + 4 + 3
    pairs = robot_j >= 0
    assert pairs.sum() == m * (m - 1) // 2 and (~pairs).sum() == m * columns   # all rows present
    assert len(np.unique(keys)) == len(keys)
    # and a robot's rows against obstacles are one per obstacle column
    assert np.bincount(robot_i[~pairs], minlength=m).tolist() == [columns] * m
