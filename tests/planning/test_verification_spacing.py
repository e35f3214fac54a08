"""The planner's verifier checks the formation's footprint at poses close enough that no footprint
point moves more than ``VERIFY_STEP_M`` between two of them (``formation_poses``): on an arc a
point ``reach`` from the leader moves (1 + κ·reach) times as fast as the leader, so the poses are
closer there. Pure geometry: no OMPL, no run."""

import numpy as np
import pytest

from controllers.paths import ReferencePath
from testbed.planning.planner import VERIFY_STEP_M, formation_poses

# straight 1 m, a left quarter turn of radius 0.5 m, straight 0.5 m, a right quarter turn of radius 2 m
PATH = ReferencePath((0.0, 0.0), 0.0, [(1.0, 0.0), (0.25 * np.pi, 2.0), (0.5, 0.0), (np.pi, -0.5)])


def _points(poses, offset):
    """World positions of a footprint point at ``offset`` (formation frame) for each pose."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack([poses[:, 0] + c * offset[0] - s * offset[1], poses[:, 1] + s * offset[0] + c * offset[1]])


@pytest.mark.parametrize("reach", [0.0, 0.3, 1.2])
def test_on_the_path_frame_no_point_within_reach_moves_more_than_the_spacing(reach):
    poses = formation_poses(PATH, "path", 0.0, reach, spacing_m=0.01)
    assert poses[0, :2] == pytest.approx([0.0, 0.0]) and poses[-1, :2] == pytest.approx(PATH.position(PATH.length))
    for angle in np.linspace(0, 2 * np.pi, 9):
        point = _points(poses, reach * np.array([np.cos(angle), np.sin(angle)]))
        step = np.hypot(*np.diff(point, axis=0).T)
        assert step.max() <= 0.01 * (1 + 1e-9), (reach, angle)
    # and not far closer than needed: on the 0.5 m turn the bound is 0.01 / (1 + reach / 0.5)
    s = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert s.max() >= 0.9 * 0.01                            # on the straights: the full spacing
    assert s.min() >= 0.9 * 0.01 / (1 + reach / 0.5)


def test_in_the_translating_frame_the_heading_is_fixed_and_the_spacing_is_along_s():
    poses = formation_poses(PATH, "translating", 0.4, 1.0, spacing_m=0.02)
    assert np.all(poses[:, 2] == 0.4)
    s = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert s.max() <= 0.02 * (1 + 1e-9) and s.min() >= 0.9 * 0.02 * 0.5 * np.sin(0.5) / 0.5   # a chord of the arc


def test_every_segment_end_is_a_checked_pose_and_the_default_spacing_is_the_verifiers():
    poses = formation_poses(PATH, "path", 0.0, 0.2)
    ends = PATH.position(np.cumsum([1.0, 0.25 * np.pi, 0.5, np.pi]))
    for end in ends:
        assert np.hypot(*(poses[:, :2] - end).T).min() < 1e-9
    step = np.hypot(*np.diff(_points(poses, (0.0, 0.2)), axis=0).T)
    assert step.max() <= VERIFY_STEP_M * (1 + 1e-9)
    assert len(poses) == len(np.unique(poses, axis=0))          # no pose checked twice


def test_the_poses_are_the_fewest_that_keep_the_spacing():
    """Each piece gets ceil(length / step) steps: a 1 m straight at 1 cm is 101 poses, a 5 mm piece just
    its two ends (checking more poses than the bound needs only costs time)."""
    path = ReferencePath((0.0, 0.0), 0.0, [(1.0, 0.0), (0.005, 0.0), (0.005, 1.0), (0.5, 0.0)])
    poses = formation_poses(path, "path", 0.0, 0.0, spacing_m=0.01)
    assert len(poses) == 101 + 1 + 1 + 50
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
    assert np.allclose(s[100:103], [1.0, 1.005, 1.01], atol=1e-6)
