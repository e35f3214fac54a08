"""Contracts of the controllers' and testbed's functions that no closed-loop test would notice
being broken: integer inputs, limits named in messages, defaults, the edges of each branch."""

from __future__ import annotations

import numpy as np

import controllers as C


def test_integer_inputs_give_the_float_results_in_the_baselines_and_frames():
    """The same for the plug-in trackers (with their eq. (1) term), the formation-frame transform
    and the leader–follower coordinator: integers in, the float results out."""
    from types import SimpleNamespace

    from testbed.factories import kanayama_tracker, leader_follower_coordinator, proportional_tracker

    context = SimpleNamespace(num_robots=2, max_speed=0.5, max_turn_rate=2.0, robot_radius=0.1,
                              obstacles=np.array([[3.0, 1.0, 0.2]]), boxes=np.zeros((0, 5)), control_dt=0.1)
    pose, ref, ref_vel = [[0, 0, 1], [2, 2, -3]], [[1, 1], [2, 3]], [[0, 1], [1, 1]]
    floats = [np.array(x, dtype=float) for x in (pose, ref, ref_vel)]
    for make in (kanayama_tracker, proportional_tracker):
        tracker = make(context=context, obstacle_distance=2.0)
        a = tracker.command(pose, None, ref, ref_vel)
        b = tracker.command(floats[0], None, floats[1], floats[2])
        np.testing.assert_array_equal(np.asarray(a[0] if isinstance(a, tuple) else a.v),
                                      np.asarray(b[0] if isinstance(b, tuple) else b.v))
        np.testing.assert_array_equal(np.asarray(a[1] if isinstance(a, tuple) else a.omega),
                                      np.asarray(b[1] if isinstance(b, tuple) else b.omega))
    coord = C.Coordinator(C.regular_polygon(3, 1.0), C.arc([0, 1], 1.0, -np.pi / 2, np.pi), frame="path", s0=0.5)
    np.testing.assert_array_equal(coord.to_formation_frame([[1, 0], [0, 1], [-1, -1]]),
                                  coord.to_formation_frame(np.array([[1, 0], [0, 1], [-1, -1]], dtype=float)))
    slots = C.formation.polygon_offsets(3, 1.0)
    lf = leader_follower_coordinator(context=SimpleNamespace(formation=C.from_offsets(slots), frame="path", offsets=slots,
                                                             path=C.arc([0, 1], 1.0, -np.pi / 2, np.pi)))
    np.testing.assert_array_equal(lf.tracking_errors([[1, 0], [0, 1], [-1, -1]]),
                                  lf.tracking_errors(np.array([[1, 0], [0, 1], [-1, -1]], dtype=float)))
