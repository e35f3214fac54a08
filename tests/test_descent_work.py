"""How much work the formation descent does: the coordinator's estimate of substeps per control step
(what the plug-in refuses a gain on), and the batched descent ending where F cannot decrease further
as the unbatched one does (tests/test_descent.py), in a bounded number of substeps."""

import numpy as np
import pytest

import controllers as C
from controllers.batched import BatchedFormation, descend as batched_descend
from test_descent import held_triangle


@pytest.mark.parametrize("c, dt, spread", [(2.0, 0.1, 0.01), (5.0, 0.05, 0.02), (1.0, 0.2, 0.005), (3.0, 1 / 48, 0.01)])
def test_the_substep_estimate_is_what_the_next_step_takes_near_the_shape(c, dt, spread):
    """Near its shape F's curvature bound hardly changes over a step and no robot lags (ṡ_i = c), so
    the estimate ceil(c · max L · dt / 1.5) is the number of substeps the step's descent takes."""
    formation = C.regular_polygon(4, 1.0)
    x = formation.offsets + np.random.default_rng(1).normal(0.0, spread, (4, 2))
    coordinator = C.Coordinator(formation, C.straight([0.0, 0.0], [5.0, 0.0]), c=c, initial_offsets=x)
    estimate = coordinator.descent_substeps(dt)
    coordinator.advance(np.zeros(4), dt)
    assert estimate == coordinator.substeps_last > 1


def test_a_batched_descent_held_far_from_its_shape_stops_where_the_unbatched_one_does():
    f, x, s_dot = held_triangle(1)
    one, one_ev, one_steps = C.descend(f, x, s_dot, 3.0)
    batched = BatchedFormation(f)
    xs = np.stack([x, x])
    out, ev, steps = batched_descend(batched, xs, np.stack([s_dot, s_dot]), 3.0, batched.evaluate(xs))
    assert np.all(steps <= 200) and one_steps <= 200
    np.testing.assert_array_equal(out[:, :2], xs[:, :2])
    # where in the flat bottom each stops depends on rounding noise, which F summed in another order
    # does not share: the same point to 1e-7 m, both with the free robot's gradient down to rounding
    np.testing.assert_allclose(out[0], one, rtol=0, atol=1e-7)
    assert ev.value[0] > 1e14 * f.rounding_floor
    assert np.linalg.norm(ev.gradient[0, 2]) < 1e-6 * np.linalg.norm(f.gradient(x)[2])
