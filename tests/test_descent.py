"""The coordinator's descent (controllers.coordinator.descend): its substeps follow the flow
x̃̇ = −ṡ ∇F, and it stops once F cannot decrease beyond its rounding, also where F stays large: robots with ṡ_i = 0 hold their part of the formation
stretched, the others descend to the minimum the held ones allow, and there the descent must end
instead of creeping on by ever smaller substeps."""

import numpy as np

import controllers as C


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
