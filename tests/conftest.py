"""Hypothesis profiles for the property-based tests (issue 18).

* ``ci`` (the default): few examples, derandomized, so every run of the suite draws the same
  cases and a failure reproduces bit for bit; no per-example deadline (the machine is shared).
* ``thorough``: many more random examples, for a run by hand:
  ``HYPOTHESIS_PROFILE=thorough python -m pytest tests/controllers/test_properties.py``
  or ``python -m pytest --hypothesis-profile=thorough ...`` (Hypothesis' own pytest option).
* ``mutation``: what ``python -m tools.mutation`` runs once per mutant, fewer examples still.
"""

import os

from hypothesis import HealthCheck, Phase, settings

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
# mutation testing (python -m tools.mutation) runs the tests once per mutant: fewer examples
# (and no shrinking: a mutant is killed by the first failing example, its smallest form is not needed)
settings.register_profile("mutation", max_examples=12, deadline=None, derandomize=True,
                          phases=[Phase.explicit, Phase.generate], suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
