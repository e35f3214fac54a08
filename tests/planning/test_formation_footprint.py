"""The body a planned path is planned for (``testbed.build.footprint_of``): the robots' discs at
their slots with the body radius, the plate over their centroid (carry) or the crate about the
leader (push), no box without a payload, inflated by ``path.margin``. A plan that left the
plate out, or put it at the leader when the robots carry it, would pass obstacles it hits."""

import numpy as np
import pytest

from testbed import build
from testbed.scenario import load_scenario

OFFSETS = np.array([[0.9, 0.3], [0.1, -0.5], [0.2, 0.8]])   # centroid (0.4, 0.2), off the origin on both axes


@pytest.mark.parametrize("mode, centre", [("carry", [0.4, 0.2]), ("push", [0.0, 0.0])], ids=["carry", "push"])
def test_the_payload_is_a_box_of_its_size_at_the_robots_centroid_or_at_the_leader(mode, centre):
    scenario = load_scenario("carry_triangle", {"payload.mode": mode, "payload.size": [1.5, 0.7, 0.05],
                                                "formation.frame": "path", "path.margin": 0.07})
    geometry = build.robot_geometry()
    footprint = build.footprint_of(scenario, OFFSETS, geometry)
    np.testing.assert_array_equal(footprint.discs, np.column_stack([OFFSETS, np.full(3, geometry.body_radius_m)]))
    np.testing.assert_allclose(footprint.boxes, [[*centre, 1.5, 0.7, 0.0]], atol=1e-15)
    assert footprint.margin == 0.07


def test_without_a_payload_the_footprint_is_the_robots_alone():
    scenario = load_scenario("carry_triangle", {"payload.mode": "none"})
    footprint = build.footprint_of(scenario, OFFSETS, build.robot_geometry())
    assert footprint.boxes.shape == (0, 5) and footprint.discs.shape == (3, 3)
    assert footprint.margin == scenario.path.margin
