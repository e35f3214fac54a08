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
from testbed.loop import Simulation
from testbed.realism.estimators import Sensing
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
    """Robot-steps per second, medians over ``chunks`` alternating chunks: {"batched", "unbatched"}
    per wall-clock second, and {"batched_cpu", "unbatched_cpu"} per second of this process's CPU
    time (what a core gives when the machine is shared: the wall clock also counts the time
    other processes hold the core)."""
    m = OVERRIDES["robots.count"]
    run_batched, run_single = batched(num_envs, batched_steps), unbatched(unbatched_steps)
    run_batched(), run_single()   # warm up (first-call allocations, the path's lookups)
    rates = {"batched": [], "unbatched": [], "batched_cpu": [], "unbatched_cpu": []}
    for _ in range(chunks):
        for name, fn, work in (("batched", run_batched, num_envs * m * batched_steps),
                               ("unbatched", run_single, m * unbatched_steps)):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            rates[name].append(work / (time.perf_counter() - t0))
            rates[name + "_cpu"].append(work / max(time.process_time() - c0, 1e-9))
    return {name: float(np.median(values)) for name, values in rates.items()}


if __name__ == "__main__":
    r = throughput()
    print(f"batched B = 256, m = 10: {r['batched']:,.0f} robot-steps/s; unbatched loop: {r['unbatched']:,.0f} "
          f"robot-steps/s ({r['batched'] / r['unbatched']:.0f}×); per CPU second {r['batched_cpu']:,.0f} and "
          f"{r['unbatched_cpu']:,.0f}")
