"""The swap task's layout (``testbed.shapes.swap_layout``): robots in fours at the ends of plus
signs of half-length ``arm`` on a square grid ``spacing`` apart, centred on the origin; each
starts at the far end of its arm's line facing its slot (the north–south pair ``stagger``
further out), and a group cut short by the count keeps its east–west pair whole."""

import math

import numpy as np
import pytest

from testbed.shapes import swap_layout


def _expected(count, spacing, arm=1.0, lateral=0.1, stagger=0.2):
    groups = -(-count // 4)
    per_row = math.ceil(math.sqrt(groups))
    centres = [(c * spacing, r * spacing) for r in range(per_row) for c in range(per_row)]
    mid = np.mean(centres[:groups], axis=0)      # the groups in use are centred on the origin
    slots, starts = [], []
    for cx, cy in centres:
        cx, cy = cx - mid[0], cy - mid[1]
        slots += [(cx - arm, cy + lateral), (cx + arm, cy - lateral), (cx - lateral, cy - arm), (cx + lateral, cy + arm)]
        starts += [(cx + arm, cy + lateral, math.pi), (cx - arm, cy - lateral, 0.0),
                   (cx - lateral, cy + arm + stagger, -math.pi / 2), (cx + lateral, cy - arm - stagger, math.pi / 2)]
    return np.array(slots[:count]), np.array(starts[:count])


@pytest.mark.parametrize("count, spacing", [(4, 3.0), (6, 3.0), (18, 2.5)], ids=["one_group", "six", "eighteen"])
def test_the_swap_layout_is_plus_signs_on_a_grid_centred_on_the_origin(count, spacing):
    slots, starts = swap_layout(count, spacing)
    want_slots, want_starts = _expected(count, spacing)
    np.testing.assert_allclose(slots, want_slots, atol=1e-12)
    np.testing.assert_allclose(starts, want_starts, atol=1e-12)
    # each group's centre is its slots' mean (an east–west pair alone has the same): theirs is the origin
    centres = [slots[g:g + 4].mean(axis=0) for g in range(0, count, 4)]
    np.testing.assert_allclose(np.mean(centres, axis=0), 0.0, atol=1e-12)


def test_each_robot_starts_facing_its_slot_across_the_middle_and_the_arms_are_as_given():
    slots, starts = swap_layout(8, 4.0, arm=1.5, lateral=0.2, stagger=0.3)
    way = slots - starts[:, :2]
    np.testing.assert_allclose(np.arctan2(way[:, 1], way[:, 0]), np.angle(np.exp(1j * starts[:, 2])), atol=1e-12)
    np.testing.assert_allclose(np.hypot(*way.T), [3.0, 3.0, 3.3, 3.3] * 2, atol=1e-12)
    np.testing.assert_allclose(slots, _expected(8, 4.0, 1.5, 0.2, 0.3)[0], atol=1e-12)
    np.testing.assert_allclose(starts, _expected(8, 4.0, 1.5, 0.2, 0.3)[1], atol=1e-12)


def test_the_swap_task_starts_its_robots_on_the_layout_turned_and_moved_to_the_paths_start():
    """The layout is in the formation frame: the robots start on it turned to the path's start
    heading about the path's start, each heading turned with it, and F's anchors are the slots."""
    from testbed.build import prepare
    from testbed.scenario import load_scenario

    theta = np.arctan2(3, 4)
    setup = prepare(load_scenario("swap", {"robots.count": 6, "safety.type": "none",
                                           "path.points": [[1, 2], [1.4, 2.3]]}))
    slots, start = swap_layout(6, 3.0)
    turn = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    np.testing.assert_allclose(setup.start_pose[:, :2], [1, 2] + start[:, :2] @ turn.T, atol=1e-12)
    np.testing.assert_allclose(setup.start_pose[:, 2], start[:, 2] + theta, atol=1e-12)
    np.testing.assert_allclose(setup.formation.anchor, slots, atol=1e-12)
