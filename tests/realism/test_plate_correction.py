"""``testbed.realism.payload.PlateCorrection``: the reference shift b = −soft(δ)·clip((s0 − (L −
ramp)) / ramp, 0, 1) that puts a slid plate, not the formation's centre, on the goal (its module
docstring). The run with a slid plate is in test_faults.py."""

import numpy as np
import pytest

from testbed.realism.payload import DEADBAND_M, RAMP_M, PlateCorrection

ROBOTS = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 3.0]])      # centroid (1, 1)


def plate_at(x, y):
    return np.array([x, y, 0.1, 0.0, 0.0, 0.0, 1.0])


def test_the_offset_is_the_slide_since_the_start_in_the_world_frame():
    c = PlateCorrection(np.array([0.5, 0.0]), 10.0)
    np.testing.assert_allclose(c.offset(plate_at(1.5, 1.0), ROBOTS), [0.0, 0.0])
    np.testing.assert_allclose(c.offset(plate_at(1.8, 0.6), ROBOTS), [0.3, -0.4])


def test_the_offset_is_taken_from_the_robots_centroid_per_axis():
    robots = np.array([[0.0, 3.0], [4.0, 5.0]])            # centroid (2, 4)
    c = PlateCorrection(np.zeros(2), 10.0)
    np.testing.assert_allclose(c.offset(plate_at(2.5, 3.0), robots), [0.5, -1.0])


def test_no_shift_without_a_plate_before_the_ramp_or_within_the_deadband():
    c = PlateCorrection(np.zeros(2), 10.0)
    slid = plate_at(1.3, 1.4)                              # δ = (0.3, 0.4), 0.5 m
    assert c(None, ROBOTS, 10.0) is None
    assert c(slid, ROBOTS, 10.0 - RAMP_M) is None           # weight 0 at the ramp's start
    assert c(slid, ROBOTS, 5.0) is None
    assert c(plate_at(1.0 + 0.6 * DEADBAND_M * 0.99, 1.0 + 0.8 * DEADBAND_M * 0.99), ROBOTS, 10.0) is None
    assert c(plate_at(1.0 + 0.6 * DEADBAND_M * 1.01, 1.0 + 0.8 * DEADBAND_M * 1.01), ROBOTS, 10.0) is not None


@pytest.mark.parametrize("s0, weight", [(9.25, 0.25), (9.5, 0.5), (10.0, 1.0), (10.5, 1.0)])
def test_the_shift_opposes_the_slide_less_the_deadband_ramped_in_over_the_last_metre(s0, weight):
    c = PlateCorrection(np.zeros(2), 10.0)
    b = c(plate_at(1.3, 1.4), ROBOTS, s0)                  # δ = (0.3, 0.4), |δ| = 0.5
    expected = -weight * (1.0 - DEADBAND_M / 0.5) * np.array([0.3, 0.4])
    np.testing.assert_allclose(b, expected, rtol=1e-12)


def test_the_ramp_and_deadband_are_parameters():
    c = PlateCorrection(np.zeros(2), 10.0, ramp_m=2.0, deadband_m=0.1)
    b = c(plate_at(1.3, 1.4), ROBOTS, 9.0)                 # half-way through a 2 m ramp
    np.testing.assert_allclose(b, -0.5 * (1.0 - 0.1 / 0.5) * np.array([0.3, 0.4]), rtol=1e-12)
    assert c(plate_at(1.054, 1.072), ROBOTS, 10.0) is None   # 0.09 m: inside this deadband
    assert (c.ramp_m, c.deadband_m, c.path_length) == (2.0, 0.1, 10.0)


def test_the_shift_is_continuous_at_the_deadband():
    c = PlateCorrection(np.zeros(2), 10.0)
    just_above = c(plate_at(1.0 + 0.6 * DEADBAND_M * (1 + 1e-6), 1.0 + 0.8 * DEADBAND_M * (1 + 1e-6)), ROBOTS, 10.0)
    assert np.hypot(*just_above) < 1e-6


class _Coordinator:
    """What the correction reads of a coordinator: the virtual vehicles' offsets x̃ and R."""

    def __init__(self, offsets, heading=0.0):
        self.offsets = np.array(offsets, dtype=float)
        c, s = np.cos(heading), np.sin(heading)
        self._r = np.array([[c, -s], [s, c]])

    def rotation(self):
        return self._r


SQUARE = [[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]]


@pytest.mark.parametrize("heading", [0.0, 0.6])
def test_after_a_failure_the_slide_is_measured_on_the_robots_left_where_they_sit_in_the_formation(heading):
    """Four robots in a square, robot 1 failed and left 3 m behind: a plate centred on the
    formation (where the three left carry it) has not slid, one 0.3 m back has."""
    coordinator = _Coordinator(SQUARE, heading)
    failed = np.zeros(4, dtype=bool)
    c = PlateCorrection(np.zeros(2), 10.0, failed=failed, coordinator=coordinator)
    centre = np.array([6.0, 2.0])
    robots = centre + np.array(SQUARE) @ coordinator.rotation().T
    np.testing.assert_allclose(c.offset(plate_at(*centre), robots), [0.0, 0.0], atol=1e-12)
    failed[1] = True                                       # in place, as the faults set it
    robots[1] = centre - [3.0, 0.0]
    np.testing.assert_allclose(c.offset(plate_at(*centre), robots), [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.offset(plate_at(*(centre - [0.3, 0.0])), robots), [-0.3, 0.0], atol=1e-12)
    # the robots left re-formed round the formation's centre (a polygon made again): no bias either
    coordinator.offsets[[0, 2, 3]] -= coordinator.offsets[[0, 2, 3]].mean(axis=0)
    robots[[0, 2, 3]] = centre + coordinator.offsets[[0, 2, 3]] @ coordinator.rotation().T
    np.testing.assert_allclose(c.offset(plate_at(*centre), robots), [0.0, 0.0], atol=1e-12)


def test_failed_robots_need_the_coordinator():
    with pytest.raises(ValueError, match="coordinator"):
        PlateCorrection(np.zeros(2), 10.0, failed=np.zeros(3, dtype=bool))
