"""Robot-steps per second of the batched kinematic backend against the unbatched loop.

Both run the same scenario (``paper_fig2`` with 10 robots: a 10-gon of side 1 m passing an
obstacle, avoidance active), timed in alternating chunks so both see the same machine load:
the unbatched loop is ``testbed.loop.Simulation`` on the kinematic world without observers,
the batched one ``testbed.envs.batched.BatchedKinematic`` stepping B copies at once. A
robot-step is one robot advanced by one control step.
"""

from __future__ import annotations

import time

import numpy as np

from testbed import build
from testbed.envs.batched import BatchedKinematic
from testbed.loop import Sensing, Simulation
from testbed.scenario import load_scenario

SCENARIO = "paper_fig2"
OVERRIDES = {"robots.count": 10}


def unbatched(steps: int):
    """A fresh unbatched kinematic loop; returns a function stepping it ``steps`` times."""
    scenario = load_scenario(SCENARIO, overrides=OVERRIDES, backend="kinematic")
    setup = build.prepare(scenario)
    sim = Simulation(build.make_world(setup), setup.coordinator, setup.tracker,
                     np.random.default_rng(scenario.seed), Sensing(), limits=setup.limits)

    def chunk():
        for _ in range(steps):
            sim.step()
    return chunk


def batched(num_envs: int, steps: int):
    batch = BatchedKinematic(SCENARIO, num_envs, overrides=OVERRIDES)

    def chunk():
        for _ in range(steps):
            batch.step()
    return chunk


def throughput(num_envs: int = 256, *, chunks: int = 5, batched_steps: int = 40, unbatched_steps: int = 200):
    """(batched, unbatched) robot-steps per second, medians over ``chunks`` alternating chunks."""
    m = OVERRIDES["robots.count"]
    run_batched, run_single = batched(num_envs, batched_steps), unbatched(unbatched_steps)
    run_batched(), run_single()   # warm up (first-call allocations, the path's lookups)
    rates = {"batched": [], "unbatched": []}
    for _ in range(chunks):
        for name, fn, work in (("batched", run_batched, num_envs * m * batched_steps),
                               ("unbatched", run_single, m * unbatched_steps)):
            t0 = time.perf_counter()
            fn()
            rates[name].append(work / (time.perf_counter() - t0))
    return float(np.median(rates["batched"])), float(np.median(rates["unbatched"]))


if __name__ == "__main__":
    b, u = throughput()
    print(f"batched B = 256, m = 10: {b:,.0f} robot-steps/s; unbatched loop: {u:,.0f} robot-steps/s ({b / u:.0f}×)")
