"""The barrier-certificate safety filter's cost per control step on the crossing (swap) task.

``python -m benchmarks.bench_safety [m ...] [--solver NAME ...]`` prints the cost of the filter alone
at each m: robots at the ends of plus signs swap to the opposite ends (``testbed.shapes.swap_layout``),
driven by the paper's tracker straight at their slots on the kinematic plant, the filter between
tracker and plant. Without the filter the pairs collide; with it no pair comes closer than
2 r + margin (the run checks this and raises if not, so a cheap-but-wrong filter cannot pass).
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from controllers.barrier import SOLVERS, BarrierFilter
from controllers.tracking import Tracker, saturate
from testbed.build import min_separation
from testbed.shapes import swap_layout
from testbed.worlds.kinematic import unicycle_step

RADIUS_M, MAX_SPEED, MAX_TURN = 0.15, 0.5, 2.0


def crossing(m: int, seconds: float = 10.0, solver: str = "auto", control_hz: int = 30, repeats: int = 1) -> dict:
    """CPU seconds of the filter per control step over a swap run of m robots, and what the run did.

    CPU time (``time.process_time``), not wall time: the machines are shared, and a neighbour's
    burst stretches wall time but not this process's CPU time. The run is deterministic, so with
    ``repeats`` > 1 step k does the same work every time and its least time is kept.
    """
    runs = [_crossing_once(m, seconds, solver, control_hz) for _ in range(repeats)]
    f = runs[0]
    t = np.min([r.pop("per_step") for r in runs], axis=0)
    f.update(mean=t.mean(), median=np.median(t), p95=np.percentile(t, 95), max=t.max(),
             active_mean=t[f["active_steps"]].mean() if f["active_steps"].any() else 0.0)
    return f


def _crossing_once(m, seconds, solver, control_hz):
    slots, pose = swap_layout(m, spacing=3.0)
    dt = 1.0 / control_hz
    tracker = Tracker(gamma=1.0, k=2.0, epsilon=0.1, max_speed=MAX_SPEED, max_turn_rate=MAX_TURN,
                      obstacle_distance=0.0, obstacles=np.zeros((0, 2)), obstacle_radius=np.zeros(0),
                      robot_radius=RADIUS_M)
    barrier = BarrierFilter(robot_radius=RADIUS_M, max_speed=MAX_SPEED, max_turn_rate=MAX_TURN, control_dt=dt,
                            solver=solver)
    still = np.zeros((m, 2))
    seconds_per_step, active, closest = [], [], np.inf
    for k in range(int(round(seconds * control_hz))):
        command = tracker.command(pose, still, slots, still)
        v, omega = saturate(command.v, command.omega, MAX_SPEED, MAX_TURN)
        t0 = time.process_time()
        result = barrier.filter(pose, still, v, omega)
        seconds_per_step.append(time.process_time() - t0)
        active.append(result.active)
        pose = unicycle_step(pose, result.v, result.omega, dt)
        if k % 3 == 0:
            closest = min(closest, min_separation(pose[:, :2])[0])
    if closest < 2 * RADIUS_M + barrier.margin - 1e-6:
        raise RuntimeError(f"robots came {closest:.4f} m close: the filter failed, its timing means nothing")
    active = np.array(active)
    return {"per_step": np.array(seconds_per_step), "active_steps": active, "active": active.mean(),
            "closest": closest, "settled": float(np.abs(pose[:, :2] - slots).max())}


def loop_ratio(m: int, seconds: float | None = None, chunk: int = 15, repeats: int = 5) -> dict:
    """Filter-on against filter-off loop time on the swap task (the shipped ``swap`` scenario, kinematic,
    m robots), side by side: two ``testbed.loop.Simulation`` s of it, one with the barrier filter, one with
    none, advanced chunk by chunk of ``chunk`` control steps in alternating order, CPU time
    (``time.process_time``) per chunk, until the filtered run completes (its ``CompletionCheck``), or
    ``seconds`` of simulated time (default: the scenario's duration). Each run calls its own
    ``CompletionCheck`` after each step, as ``testbed.runner`` does with or without a filter: the two
    loops differ by the filter alone. A repeat's ratio is of its two totals over the same steps.

    ``repeats`` times, both runs built afresh each time (they are deterministic: every repeat does the
    same steps), the first chunk's order alternating too; ``ratio`` is the median of the repeats'
    ratios, ``ratios`` all of them. One repeat is what this benchmark reported until 2026-12-22: on
    the shared machine its ratio moved by about ±0.07 from run to run, as much as the margin to the
    target. ``filter_share`` (median over the repeats) is the filter's own share of the filtered loop's
    wall time (timed by the cheap wall clock, so that timing it adds next to nothing to the loop's CPU
    time).
    """
    from testbed import build
    from testbed.completion import CompletionCheck
    from testbed.loop import Simulation
    from testbed.realism.estimators import Sensing
    from testbed.scenario import load_scenario

    ratios, shares, on_s, off_s = [], [], [], []
    for repeat in range(repeats):
        sims, done = {}, {}
        for kind in ("barrier", "none"):
            scenario = load_scenario("swap", {"robots.count": m, "safety.type": kind, "recorder.video": False})
            rng = np.random.default_rng(scenario.seed)
            setup = build.prepare(scenario, rng)
            world = build.make_world(setup)
            sims[kind] = Simulation(world, setup.coordinator, setup.tracker, rng, Sensing(), limits=setup.limits,
                                    safety=setup.safety)
            done[kind] = CompletionCheck(setup, world)
        spent = {"barrier": 0.0, "none": 0.0}
        in_filter, barrier_wall = [0.0], [0.0]
        barrier = sims["barrier"].safety
        plain_filter = barrier.filter

        def timed_filter(*args, plain_filter=plain_filter, in_filter=in_filter):
            # wall clock here: process_time costs ~4 µs a call, perf_counter ~0.1 µs
            t0 = time.perf_counter()
            out = plain_filter(*args)
            in_filter[0] += time.perf_counter() - t0
            return out

        barrier.filter = timed_filter
        active = steps = 0
        limit = int(round((seconds or scenario.duration) * scenario.rates.control_hz))
        completed = False
        # the set-up's garbage collected now, not by a collection the steps happen to trigger (a full one
        # took 80 ms here, charged to whichever run was stepping); the steps' own collections still count
        gc.collect()
        while steps < limit and not completed:
            n = min(chunk, limit - steps)
            for kind in (("barrier", "none") if (steps // chunk + repeat) % 2 == 0 else ("none", "barrier")):
                sim = sims[kind]
                t0, w0 = time.process_time(), time.perf_counter()
                for _ in range(n):
                    step = sim.step()
                    finished = done[kind](step)
                    if kind == "barrier":
                        active += step.safety.active
                        completed = completed or finished
                spent[kind] += time.process_time() - t0
                if kind == "barrier":
                    barrier_wall[0] += time.perf_counter() - w0
            steps += n
        ratios.append(spent["barrier"] / spent["none"])
        shares.append(in_filter[0] / barrier_wall[0])
        on_s.append(spent["barrier"])
        off_s.append(spent["none"])
    return {"ratio": float(np.median(ratios)), "ratios": ratios, "filter_share": float(np.median(shares)),
            "off_ms": 1e3 * float(np.median(off_s)) / steps, "on_ms": 1e3 * float(np.median(on_s)) / steps,
            "active": active / steps, "sim_s": steps / scenario.rates.control_hz, "completed": completed}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("m", nargs="*", type=int, default=[10, 50, 100, 1000])
    parser.add_argument("--solver", nargs="+", choices=SOLVERS, default=["auto"])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args(argv)
    print("filter CPU time per control step (all steps; 'when acting' over the steps it changed a command)")
    for m in args.m:
        for solver in args.solver:
            f = crossing(m, args.seconds, solver, repeats=args.repeats)
            print(f"m = {m:5d} {solver:9s} mean {f['mean'] * 1e3:7.3f} ms  when acting {f['active_mean'] * 1e3:7.3f}  median {f['median'] * 1e3:7.3f}  "
                  f"p95 {f['p95'] * 1e3:7.3f}  max {f['max'] * 1e3:7.2f}  active {f['active']:.0%}  "
                  f"closest {f['closest']:.3f} m  slot error {f['settled']:.3f} m", flush=True)


if __name__ == "__main__":
    main()
