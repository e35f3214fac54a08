"""A batched coordinator built from a coordinator mid-run starts every copy in its state, the waiting
rule's included, and ``reset`` puts the chosen copies back into that state (the others untouched):
a copy built from a holding coordinator is held until its robots catch up, as the coordinator is."""

import numpy as np

import controllers as C
from controllers.batched import BatchedCoordinator


def test_a_reset_copy_holds_again_as_the_coordinator_it_was_built_from_held():
    coordinator = C.Coordinator(C.regular_polygon(3, 1.0), C.straight([0.0, 0.0], [5.0, 0.0]), c=1.0, c0=0.3,
                                hold_error=0.1)
    lagging = np.array([0.3, 0.0, 0.0])   # above hold_error: the rule holds
    coordinator.advance(lagging, 0.05)
    assert coordinator.holding
    batched = BatchedCoordinator(coordinator, 2)
    # between RESUME_FRACTION · hold_error and hold_error a held copy stays held, a free one is not held
    between = np.full((2, 3), 0.095)
    assert batched.holding.all() and batched.holds(between).all()
    batched.advance(batched.reference(np.zeros((2, 3))), 0.05)   # caught up: both let go
    assert not batched.holding.any() and not batched.holds(between).any()
    batched.reset([True, False])
    assert batched.holding.tolist() == [True, False]
    assert batched.holds(between).tolist() == [True, False]
    s_dot, s0_dot = batched.rates(between)
    assert s0_dot[0] == 0.0 and not s_dot[0].any() and s0_dot[1] > 0.0   # the held copy's leader waits
