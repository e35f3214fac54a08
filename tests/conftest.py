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


# -- margins: is an outcome test at the edge of its duration or tolerance? (issue 23, item 6) ------
#
# PyBullet's floating point (and numpy's SIMD kernels) differ between CPUs, so an outcome test must
# not sit at the edge: one that still passes with every run shortened by 5 % and its completion
# tolerances tightened by 20 % is not. ``--margins`` runs the selected tests so, in this process:
#
#     python -m pytest --margins tests/runs/test_baselines_runs.py
#
# Every ``Simulation.run`` gets 95 % of its duration; every ``build.prepare`` hands the run a
# scenario whose ``completion.tolerance``, ``completion.payload_speed`` and ``payload.goal_radius``
# are 80 % of the test's (so ``completed``, ``success``, ``in_goal`` are judged tighter). Runs in
# subprocesses (the CLI tests) are not affected; tolerances a test asserts itself are its own
# (read them, with the run's figures from ``--margins-log``). ``--margins-log FILE`` appends one
# JSON line per finished run (test, scenario, end reason, time used, errors against tolerance), with
# or without ``--margins``. Tests marked ``bitwise`` (a run compared for equality with one made another
# way, which the shortening would not shorten alike) are deselected under ``--margins``.

MARGIN_DURATION = 0.95
MARGIN_TOLERANCE = 0.8


def pytest_addoption(parser):
    group = parser.getgroup("margins")
    group.addoption("--margins", action="store_true",
                    help=f"runs shortened to {MARGIN_DURATION:g} of their duration, completion tolerances "
                         f"and goal radius × {MARGIN_TOLERANCE:g} (is a test at the edge?)")
    group.addoption("--margins-log", metavar="FILE", help="append one JSON line of figures per finished run")


def pytest_configure(config):
    if not (config.getoption("--margins") or config.getoption("--margins-log")):
        return
    import dataclasses
    import json

    from testbed import build, loop, metrics

    stress = config.getoption("--margins")
    log_path = config.getoption("--margins-log")
    state = {"test": None}
    config._margins_state = state

    if stress:
        run, prepare = loop.Simulation.run, build.prepare

        def shortened_run(self, duration, *args, **kwargs):
            return run(self, duration * MARGIN_DURATION, *args, **kwargs)

        def tightened_prepare(scenario, *args, **kwargs):
            c, p = scenario.completion, scenario.payload
            tight = scenario.replace(
                completion=dataclasses.replace(c, tolerance=c.tolerance * MARGIN_TOLERANCE,
                                               payload_speed=c.payload_speed * MARGIN_TOLERANCE),
                payload=dataclasses.replace(p, goal_radius=p.goal_radius * MARGIN_TOLERANCE))
            return prepare(tight, *args, **kwargs)

        loop.Simulation.run, build.prepare = shortened_run, tightened_prepare

    if log_path:
        compute = metrics.compute_metrics

        def logged_metrics(log, setup, outcome, **kwargs):
            out = compute(log, setup, outcome, **kwargs)
            s = setup.scenario
            payload = out.get("payload") or {}
            row = {"test": state["test"], "scenario": s.name, "backend": s.backend, "stressed": bool(stress),
                   "end_reason": out["end_reason"], "sim_time": out["sim_time"], "duration": s.duration,
                   "tolerance": s.completion.tolerance, "shape_error_final": out["shape_error_final"],
                   "tracking_error_max": out["tracking_error_max"], "settled_time": out["settled_time"],
                   "payload_error": payload.get("final_position_error"), "goal_radius": s.payload.goal_radius,
                   "payload_in_goal": payload.get("in_goal"), "payload_dropped": payload.get("dropped"),
                   "max_tilt_deg": payload.get("max_tilt_deg"), "max_contact_loss_s": payload.get("max_contact_loss_s"),
                   "min_obstacle_clearance": out["min_obstacle_clearance"],
                   "min_robot_separation": out["min_robot_separation"]}
            with open(log_path, "a") as fh:
                fh.write(json.dumps(row) + "\n")
            return out

        metrics.compute_metrics = logged_metrics
        import testbed.runner
        if getattr(testbed.runner, "compute_metrics", None) is compute:
            testbed.runner.compute_metrics = logged_metrics


def pytest_collection_modifyitems(config, items):
    """``--margins`` leaves out the tests marked ``bitwise``: they compare a run with one made another
    way (an env's episode with the controller's run) for equality, and a shortened run is not the other."""
    if not config.getoption("--margins"):
        return
    left_out = [item for item in items if item.get_closest_marker("bitwise")]
    if left_out:
        config.hook.pytest_deselected(items=left_out)
        items[:] = [item for item in items if not item.get_closest_marker("bitwise")]


def pytest_runtest_setup(item):
    state = getattr(item.config, "_margins_state", None)
    if state is not None:
        state["test"] = item.nodeid
