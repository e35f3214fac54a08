"""The coordinator's descent (controllers.coordinator.descend): its substeps follow the flow
x̃̇ = −ṡ ∇F; the coordinator's estimate of substeps per step (what the plug-in refuses a gain on)
is what a step takes; and it stops once F cannot decrease beyond its rounding, batched too, also
where F stays large: robots with ṡ_i = 0 hold their part of the formation stretched, the others
descend to the minimum the held ones allow, and there the descent must end instead of creeping on
by ever smaller substeps."""

import numpy as np
import pytest

import controllers as C
from controllers.batched import BatchedFormation
from controllers.batched import descend as batched_descend


def held_triangle(seed):
    """A triangle of random weights and lengths, robots 0 and 1 held (ṡ = 0) 2–4 m apart, robot 2 free."""
    rng = np.random.default_rng(seed)
    f = C.FormationConstraint(3, edges=[[0, 1], [0, 2], [1, 2]], edge_weight=rng.uniform(0.2, 2.0, 3),
                              edge_sq_length=rng.uniform(0.5, 2.0, 3))
    x = rng.normal(0.0, 1.0, (3, 2))
    x[1] = x[0] + rng.uniform(2.0, 4.0) * np.array([np.cos(seed), np.sin(seed)])
    return f, x, np.array([0.0, 0.0, rng.uniform(0.5, 2.0)])


def test_a_descent_held_far_from_its_shape_stops_at_the_constrained_minimum():
    """F stays ~30 there, over 10¹⁴ times its rounding floor at 0, so the floor alone cannot end the
    descent: a substep refused for rounding noise must, since the decrease it could still make is
    below F's rounding where it is (64 ε F). It ends with robots 0 and 1 untouched, the gradient on
    robot 2 down to rounding (a millionth of its start), in fewer substeps than the full 3 s would take."""
    f, x, s_dot = held_triangle(1)
    out, ev, substeps = C.descend(f, x, s_dot, 3.0)
    np.testing.assert_array_equal(out[:2], x[:2])
    assert ev.value > 1e14 * f.rounding_floor and ev.value <= f.value(x)
    assert np.linalg.norm(ev.gradient[2]) < 1e-6 * np.linalg.norm(f.gradient(x)[2])
    assert substeps <= 200


def test_the_descent_follows_the_gradient_flow():
    """A perturbed triangle with unequal rates, over 0.5 s: the checked Euler substeps land within 1 %
    of the displacement of a fine RK4 integration of the flow, and each substep the curvature bound
    sets (h = 1.5 / max ṡL < 2 / λ_max) decreases F at its first try: F is evaluated once per substep."""
    f = C.regular_polygon(3, 1.0)
    x = f.offsets + np.random.default_rng(0).normal(0.0, 0.2, (3, 2))
    s_dot = np.array([1.0, 0.7, 1.3])
    evaluations = []
    evaluate = f.evaluate
    f.evaluate = lambda y: evaluations.append(1) or evaluate(y)
    out, _, substeps = C.descend(f, x, s_dot, 0.5)
    del f.evaluate
    assert len(evaluations) == 1 + substeps   # the start, then one trial per substep, none refused

    def flow(y):
        return -s_dot[:, None] * f.gradient(y)

    y, h = x.copy(), 0.5 / 2000
    for _ in range(2000):
        k1 = flow(y)
        k2 = flow(y + 0.5 * h * k1)
        k3 = flow(y + 0.5 * h * k2)
        k4 = flow(y + h * k3)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    assert np.abs(out - y).max() < 0.01 * np.abs(y - x).max()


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
