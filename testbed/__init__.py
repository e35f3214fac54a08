"""formation-testbed: the Egerstedt & Hu scheme on URDF differential-drive robots in PyBullet.

Python API (the command line is a thin layer over it)::

    from testbed import load_scenario, run
    scenario = load_scenario("carry_triangle", overrides={"tracker.gamma": 4.0}, backend="kinematic")
    result = run(scenario=scenario)              # in memory; out="dir" writes the results directory
    result.metrics["shape_error_max_settled"], result.log["rho"]
"""

import os

# One BLAS thread: the dense complete-graph path of F makes small matrix products, and a threaded
# BLAS on a shared 2-core machine waits milliseconds for the other core (set before numpy loads;
# an explicit setting wins).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from testbed.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict, scenario_library


def run(*, scenario, out=None, **kwargs):
    """Run one scenario; see ``testbed.runner.run``. Imported lazily so ``import testbed`` stays light."""
    from testbed.runner import run as _run

    return _run(scenario=scenario, out=out, **kwargs)


__all__ = ["Scenario", "ScenarioError", "load_scenario", "run", "scenario_from_dict", "scenario_library"]
