"""The paper coordinator's factory refuses a gain whose descent on F would need more than
MAX_DESCENT_SUBSTEPS substeps a control step (the work of a step grows with c x curvature x dt; at
c = 1e9 a step never ends), naming c, the substeps it needs and the largest c that fits. In-process
(tests/runs/test_slow_steps.py checks the same through a scenario, outside mutation testing)."""

import re

import numpy as np
import pytest

import controllers as C
from testbed import factories, registry

DT = 1 / 48
CONTEXT = registry.Context(num_robots=3, control_dt=DT, max_speed=0.5, max_turn_rate=2.0, robot_radius=0.12,
                           obstacles=(), rng=np.random.default_rng(0), formation=C.paper_triangle(),
                           path=C.straight([0, 0], [10, 0]), frame="translating", offsets=C.paper_triangle().offsets,
                           initial_offsets=0.8 * C.paper_triangle().offsets)


def _curvature():
    """max_i L_i of F where the context's virtual vehicles start (it does not depend on c)."""
    return float(np.max(C.paper_triangle().evaluate(CONTEXT.initial_offsets).curvature))


def test_a_gain_needing_more_than_the_limit_is_refused_with_the_largest_that_fits():
    c = 1e6
    need = int(np.ceil(c * _curvature() * DT / 1.5))
    assert need > factories.MAX_DESCENT_SUBSTEPS
    with pytest.raises(ValueError) as info:
        factories.paper_coordinator(c=c, context=CONTEXT)
    text = str(info.value)
    assert text.startswith(f"c: 1e+06 needs about {need:,} descent substeps per control step (at most 1,000)")
    largest = float(re.search(r"below about ([0-9.e+]+) here", text).group(1))
    assert largest == pytest.approx(c * 1000 / need, rel=1e-3)        # printed to 3 significant digits
    # "below about": printed to 3 digits (up to 0.5 % above the exact c·1000/need), so 1 % below it fits
    fits = factories.paper_coordinator(c=0.99 * largest, context=CONTEXT)
    assert fits.descent_substeps(DT) <= factories.MAX_DESCENT_SUBSTEPS


def test_exactly_the_limit_is_accepted_and_one_more_refused():
    per_c = _curvature() * DT / 1.5                                    # substeps per unit of c, before ceil
    at_limit = factories.paper_coordinator(c=999.5 / per_c, context=CONTEXT)
    assert at_limit.descent_substeps(DT) == factories.MAX_DESCENT_SUBSTEPS == 1000
    with pytest.raises(ValueError, match=r"^c: .* needs about 1,001 descent substeps"):
        factories.paper_coordinator(c=1000.5 / per_c, context=CONTEXT)


def test_the_factory_hands_the_coordinator_the_sections_parameters_and_the_runs_facts():
    made = factories.paper_coordinator(c=0.5, alpha=2.0, c0=0.3, alpha0=0.7, hold_error=0.2, context=CONTEXT)
    assert (made.c, made.c0, made.alpha0, made.hold_error) == (0.5, 0.3, 0.7, 0.2)
    assert made.alpha.tolist() == [2.0, 2.0, 2.0]
    assert made.formation is CONTEXT.formation and made.path is CONTEXT.path and made.frame == "translating"
    assert np.array_equal(made.offsets, CONTEXT.initial_offsets)       # starts from the initial offsets
