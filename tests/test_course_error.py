"""The crate's course error for pushing (``testbed.build.course_error``): in the path frame at the
virtual leader, its lateral offset plus how far it lags behind, times ``payload.course_weight``;
a crate ahead of the leader is no error (the robots catch up with it)."""

import math

import numpy as np
import pytest

from testbed import build
from testbed.scenario import load_scenario


def _error_at(along, across, weight=2.5):
    # a path at 53.13° (3-4-5), so that an error mixing up x and y, or cos and sin, shows
    setup = build.prepare(load_scenario("push_line", {"backend": "kinematic", "path.points": [[1, 2], [4, 6]],
                                                      "payload.course_weight": weight}), np.random.default_rng(0))
    leader = setup.coordinator.leader()
    theta = math.atan2(4, 3)
    assert float(setup.coordinator.path.heading(setup.coordinator.s0)) == pytest.approx(theta)
    crate = leader + along * np.array([math.cos(theta), math.sin(theta)]) + across * np.array([-math.sin(theta),
                                                                                                math.cos(theta)])
    return build.course_error(setup)(np.array([crate[0], crate[1], 0.3, 0.0, 0.0, 0.0, 1.0]))


@pytest.mark.parametrize("along, across, want", [(-0.3, 0.2, 0.5), (-0.3, -0.2, 0.5), (0.3, -0.2, 0.2),
                                                 (0.3, 0.0, 0.0), (-0.4, 0.0, 0.4)],
                         ids=["behind_left", "behind_right", "ahead_right", "ahead_on_course", "behind_on_course"])
def test_the_course_error_is_the_lateral_offset_plus_the_lag_behind_the_leader(along, across, want):
    assert _error_at(along, across) == pytest.approx(2.5 * want, abs=1e-12)


def test_no_payload_pose_is_no_course_error():
    setup = build.prepare(load_scenario("push_line", {"backend": "kinematic"}), np.random.default_rng(0))
    assert build.course_error(setup)(None) == 0.0
