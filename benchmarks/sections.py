"""The suite's sections; each yields rows {name, value, unit, target, note}."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from benchmarks.bench_bullet import final_state, run_bare
from testbed import build
from testbed.log import Logger
from testbed.loop import Simulation
from testbed.realism.estimators import Sensing
from testbed.runner import run
from testbed.scenario import load_scenario, scenario_from_dict


def row(name, value, unit, target=None, note=""):
    return {"name": name, "value": float(value), "unit": unit, "target": target, "note": note}


def format_row(r) -> str:
    target = f"  (target {r['target']})" if r["target"] else ""
    value = f"{r['value']:.3g}" if abs(r["value"]) < 1e4 else f"{r['value']:.0f}"
    return f"{r['name']:58s} {value:>10s} {r['unit']:10s}{target}  {r['note']}"


def simulation(setup, world, *, logger=True):
    scenario = setup.scenario
    sim = Simulation(world, setup.coordinator, setup.tracker, np.random.default_rng(scenario.seed),
                     Sensing(scenario.sensing.position_noise, scenario.sensing.heading_noise),
                     extra_error=build.course_error(setup) if scenario.payload.mode == "push" else None)
    observers = [Logger(setup)] if logger else []
    for obs in observers:
        obs.on_start(sim)
    return sim, observers


# -- loop overhead -----------------------------------------------------------------------------


def _overhead(scenario, trials: int, chunks: int, chunk: int = 24):
    """Loop against bare replay: a dict of arrays, one entry per chunk of ``chunk`` control
    steps, over ``trials`` triples of fresh worlds advanced chunk by chunk, the order rotated
    every chunk so all three see the same machine load.

    The three: the full loop (with the logger); bare ``stepSimulation`` replaying the wheel
    speeds the loop sent, through raw motor calls; and the loop's reads and writes alone —
    sense, payload pose and the same wheel speeds through the fleet, no coordinator, tracker
    or logger — which is the floor any controller driven through the World interface pays.
    Both replays must end bitwise where the loop ends, or they did not do the same work.
    """
    steps = chunk * chunks
    # the wheel speeds the loop sends, recorded once (the loop is deterministic)
    setup = build.prepare(scenario)
    world = build.make_world(setup)
    sim, _ = simulation(setup, world, logger=False)
    wheels = []
    for _ in range(steps):
        sim.step()
        speeds = world.fleet.wheel_speeds_rad_s
        wheels.append((speeds[:, 0].copy(), speeds[:, 1].copy()))
    world.close()

    def reads_and_writes(world, part):
        for left, right in part:
            world.sense()
            world.payload_pose()
            world.fleet.set_wheel_speeds(left, right)
            world.advance()

    chunk_seconds = []   # (loop, bare, reads and writes) per chunk
    for trial in range(trials):
        setup = build.prepare(scenario)
        loop_world = build.make_world(setup)
        sim, observers = simulation(setup, loop_world)
        bare_world = build.make_world(build.prepare(scenario))
        io_world = build.make_world(build.prepare(scenario))
        for k in range(chunks):
            part = wheels[k * chunk:(k + 1) * chunk]

            def loop_part():
                for _ in range(chunk):
                    step = sim.step()
                    for obs in observers:
                        obs.on_step(step)

            runs = (loop_part, lambda: run_bare(bare_world, part), lambda: reads_and_writes(io_world, part))
            seconds = np.zeros(3)
            for which in np.roll(np.arange(3), k + trial):
                t0 = time.perf_counter()
                runs[which]()
                seconds[which] = time.perf_counter() - t0
            chunk_seconds.append(seconds)
        for other in (bare_world, io_world):
            if final_state(loop_world) != final_state(other):
                raise RuntimeError("a replay diverged from the loop: they did not do the same work")
        for w in (loop_world, bare_world, io_world):
            w.close()
    # Per chunk, the three ran within a few tens of milliseconds of each other: their ratios
    # compare like with like, and the median over chunks drops those a neighbour's burst hit.
    loop_s, bare_s, io_s = np.array(chunk_seconds).T
    per_step_us = 1e6 / chunk
    return {
        "ratio": loop_s / bare_s,
        "floor": io_s / bare_s,
        "rtf": chunk / scenario.rates.control_hz / loop_s,
        "bare_us": bare_s * per_step_us,
        "io_us": (io_s - bare_s) * per_step_us,
        "control_us": (loop_s - io_s) * per_step_us,
    }


def loop_overhead(quick: bool):
    """Full control loop (sense → coordinate → track → actuate → physics → log) against bare
    stepSimulation of an identical world replaying the same wheel speeds, with the loop's
    time per control step split into Bullet, the World interface's reads and writes, and the
    rest (coordinator, tracker, wheel speeds, log)."""
    trials = 5 if quick else 9
    carry = load_scenario("carry_triangle")
    # targets (issue 16, no compiled kernel): the 3-robot carry world within 20 % of bare
    # Bullet, 30 robots within 10 %; the floor, what the World interface's reads and writes
    # alone cost, is printed first in the note
    cases = [("carry_triangle", carry, 6 if quick else 20, "≤ 1.20"),
             ("30-robot grid", scenario_from_dict(_grid_scenario(30, "pybullet", 48)), 2 if quick else 6, "≤ 1.10"),
             ("carry_triangle at 24 Hz control", carry.replace(rates=dataclasses.replace(carry.rates, control_hz=24)),
              2 if quick else 10, "≤ 1.20")]
    for label, scenario, chunks, target in cases:
        f = _overhead(scenario, trials, chunks)
        median = {key: float(np.median(values)) for key, values in f.items()}
        physics_steps = scenario.rates.physics_hz // scenario.rates.control_hz
        yield row(f"loop overhead: full loop / bare stepSimulation ({label})", median["ratio"], "ratio", target,
                  f"floor (reads and writes alone) {median['floor']:.3f}; median of {len(f['ratio'])} chunks in "
                  f"{trials} trials, quartiles {np.percentile(f['ratio'], 25):.3f}–"
                  f"{np.percentile(f['ratio'], 75):.3f}; per control step: Bullet {median['bare_us']:.0f} µs ({physics_steps} steps), "
                  f"reads/writes {median['io_us']:.0f} µs, coordinator + tracker + log {median['control_us']:.0f} µs; "
                  f"loop at {median['rtf']:.1f}× real time")


# -- real-time factors -------------------------------------------------------------------------


def real_time_factor(quick: bool):
    for name in ("carry_triangle", "push_line"):
        overrides = {"recorder.video": False}
        if quick:
            overrides["duration"] = 20.0
        result = run(scenario=load_scenario(name, overrides), plots=False)
        yield row(f"real-time factor {name} (pybullet, no video)", result.metrics["real_time_factor"], "× real time",
                  note=f"{result.metrics['sim_time']:.0f} s simulated, {result.metrics['end_reason']}")


# -- scaling -----------------------------------------------------------------------------------


def _grid_scenario(m: int, backend: str, control_hz: int, extra=None) -> dict:
    rows = int(np.sqrt(m))
    while m % rows:
        rows -= 1
    data = {
        "name": f"grid{m}", "backend": backend, "rates": {"physics_hz": 240, "control_hz": control_hz},
        "robots": {"count": m, "max_speed": 0.8},
        "formation": {"shape": "grid", "rows": rows, "spacing": 0.8, "normalize_weights": True},
        "coordinator": {"c0": 0.3, "alpha0": 1.0 / m},   # ρ_a sums m errors: α0 ~ 1/m keeps the leader moving
        "path": {"type": "polyline", "points": [[0, 0], [200, 0], [300, 100]], "corner_radius": 20.0},
        "recorder": {"video": False},
    }
    data.update(extra or {})
    return data


def _time_loop(setup, world, seconds: float, *, logger: bool):
    sim, observers = simulation(setup, world, logger=logger)
    steps = int(round(seconds * setup.scenario.rates.control_hz))
    advance_s = 0.0
    advance = world.advance

    def timed_advance():
        nonlocal advance_s
        t = time.perf_counter()
        advance()
        advance_s += time.perf_counter() - t

    world.advance = timed_advance
    t0 = time.perf_counter()
    for _ in range(steps):
        step = sim.step()
        for obs in observers:
            obs.on_step(step)
    total = time.perf_counter() - t0
    return seconds / total, advance_s / total


def pybullet_scaling(quick: bool):
    seconds = 2.0 if quick else 8.0
    for m in (3, 10, 30, 100):
        setup = build.prepare(scenario_from_dict(_grid_scenario(m, "pybullet", 48)))
        world = build.make_world(setup)
        rtf, physics_share = _time_loop(setup, world, seconds, logger=True)
        world.close()
        yield row(f"pybullet full loop, m = {m:3d} grid robots", rtf, "× real time", "≥ 1 at m = 100",
                  f"{physics_share:.0%} of the time in Bullet (stepSimulation + motor calls)")


def kinematic_scaling(quick: bool):
    seconds = 3.0 if quick else 10.0
    for m in (10, 100, 1000, 10000):
        setup = build.prepare(scenario_from_dict(_grid_scenario(m, "kinematic", 30)))
        rtf, _ = _time_loop(setup, build.make_world(setup), seconds, logger=False)
        setup = build.prepare(scenario_from_dict(_grid_scenario(m, "kinematic", 30)))
        rtf_log, _ = _time_loop(setup, build.make_world(setup), seconds, logger=True)
        yield row(f"kinematic loop, m = {m:5d}, neighbour graph, 30 Hz", rtf, "× real time",
                  "≥ 10 at m = 10,000", f"{rtf_log:.1f}× with the logger")


# -- controllers -----------------------------------------------------------------------------


def controller_cost(quick: bool):
    """One coordinator + tracker step (reference, tracker, advance) against m, complete graph
    against the triangulated grid's neighbour graph: O(m²) per substep against O(|E|)."""
    from benchmarks.bench_controllers import _StepCase

    steps = 15 if quick else 41
    cases = [("complete", 2, 5), ("complete", 10, 10), ("complete", 25, 40)]
    cases += [("grid", 2, 5), ("grid", 10, 10), ("grid", 25, 40), ("grid", 100, 100)]
    for graph, rows, cols in cases:
        case = _StepCase(graph, rows, cols)
        big = graph == "complete" and rows * cols >= 1000   # about 0.4 s a step: a few do
        case.run(1 if big else 3)  # warm up
        result = case.run(3 if big and quick else 9 if big else steps)
        m = rows * cols
        target = {("complete", 100): "≤ 0.5 ms", ("grid", 10000): "≤ 20 ms"}.get((graph, m))
        yield row(f"coordinator + tracker step, {graph:8s} graph, m = {m:5d}", result["step"] * 1e3, "ms", target,
                  f"|E| = {result['edges']}, {result['substeps']:.0f} substeps")


# -- batched kinematic backend -----------------------------------------------------------------


def batched_throughput(quick: bool):
    """Robot-steps per second, B = 256 copies of a 10-robot kinematic scenario in one array
    program against the unbatched loop, in alternating chunks (benchmarks/bench_batched.py)."""
    from benchmarks.bench_batched import throughput

    for num_envs in (256,) if quick else (16, 256):
        r = throughput(num_envs, chunks=3 if quick else 7)
        yield row(f"batched kinematic, B = {num_envs:3d} envs × 10 robots", r["batched"], "robot-steps/s",
                  "≥ 1,000,000 at B = 256",
                  f"unbatched loop {r['unbatched']:,.0f}: {r['batched'] / r['unbatched']:.0f}×; per CPU second "
                  f"{r['batched_cpu']:,.0f} against {r['unbatched_cpu']:,.0f}")


# -- recorder --------------------------------------------------------------------------------


def recorder(quick: bool):
    """Frames per second of the whole recorder (render, overlays, ordering, encoding) at 640×480."""
    from benchmarks.bench_recorder import recorder_fps

    seconds = 1.5 if quick else 8.0
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("tiny", 1), ("tiny", 2), ("egl", 1), ("egl", 2)]
        for renderer, workers in cases:
            directory = Path(tmp) / f"{renderer}{workers}"
            directory.mkdir()
            overall, steady, startup, kind = recorder_fps(renderer, workers, seconds, directory)
            yield row(f"recorder frames/s at 640×480, {kind}, {workers} worker{'s' if workers > 1 else ''}", steady,
                      "frames/s", "≥ 15", f"{overall:.1f} overall with {startup:.1f} s start-up")
    yield from recorder_frames(quick)
    yield default_run(quick)


def recorder_frames(quick: bool):
    """Milliseconds per frame of the recorder's whole drawing (render with segmentation mask,
    painted ground, plate, overlays) per renderer and size, in this process."""
    from benchmarks.bench_render import SIZES, recorder_frame_ms
    from testbed.recording.camera import egl_plugin_path

    frames = 5 if quick else 30
    for kind in ["tiny"] + (["egl"] if egl_plugin_path() else []):
        for size in SIZES:
            cpu_ms, wall_ms, used = recorder_frame_ms(kind, size, frames)
            yield row(f"recorder frame at {size[0]}×{size[1]}, {used} (carry_triangle, follow)", wall_ms, "ms",
                      note=f"{cpu_ms:.1f} ms CPU of this process (egl: + llvmpipe threads)")
    yield render_window(quick)


def render_window(quick: bool):
    """CPU per frame with PyBullet rendering the whole frame (as before the render window) and
    only the window where a body can be (now), interleaved in rounds so both see the same load."""
    from benchmarks.bench_render import recorder_frame_ms

    frames, rounds = (5, 2) if quick else (20, 5)
    whole, window = [], []
    for _ in range(rounds):
        whole.append(recorder_frame_ms("tiny", (640, 480), frames, windowed=False)[0])
        window.append(recorder_frame_ms("tiny", (640, 480), frames, windowed=True)[0])
    whole_ms, window_ms = float(np.median(whole)), float(np.median(window))
    return row("recorder frame at 640×480, tiny: CPU, whole-frame render / render window", whole_ms / window_ms, "×",
               note=f"{whole_ms:.1f} ms against {window_ms:.1f} ms CPU (carry_triangle, follow; median of {rounds} "
                    f"interleaved rounds): {1e3 / whole_ms:.0f} against {1e3 / window_ms:.0f} frames per CPU second")


# the default run's "before" trees, each run side by side with this one: the main issue 30 was
# filed on (before the render window, the painted-only ground's blend and the workers' YUV
# frames), and the main before its last speed-ups (x264 ultrafast, frames through shared memory,
# pipes instead of queues)
DEFAULT_RUN_BEFORE = ("5017e74", "882fce6")

_CPU_SPLIT = ("import resource, sys, testbed; from testbed.cli import main; main(sys.argv[1:]); "
              "s = resource.getrusage(resource.RUSAGE_SELF); c = resource.getrusage(resource.RUSAGE_CHILDREN); "
              "print('cpu-split', s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime, testbed.__file__, file=sys.stderr)")


def _default_run_once(source: Path | None, out: Path, overrides: list[str]) -> dict:
    """One ``formation-testbed run --quiet`` of the code in ``source`` (None: this tree): frames,
    wall s, CPU s of the command's process (loop, encoding) and of its render workers."""
    import os

    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(source), *filter(None, [env.get("PYTHONPATH")])])
    start = time.perf_counter()
    # run from out's directory: python -c puts the working directory first on sys.path, and this
    # tree's testbed would shadow ``source``'s
    done = subprocess.run([sys.executable, "-c", _CPU_SPLIT, "run", "--quiet", "--out", str(out), *overrides],
                          env=env, cwd=out.parent, capture_output=True, text=True, check=True, timeout=3600)
    wall = time.perf_counter() - start
    split = next(line for line in done.stderr.splitlines() if line.startswith("cpu-split")).split()
    main_s, workers_s, imported = float(split[1]), float(split[2]), Path(split[3]).resolve()
    expected = (source.resolve() if source is not None else Path(__file__).resolve().parents[1]) / "testbed"
    if imported.parent != expected:
        raise RuntimeError(f"the default run imported {imported}, not the testbed of {expected.parent}")
    frames = json.loads((out / "metrics.json").read_text())["video"]["frames"]
    return {"frames": frames, "wall": wall, "main": main_s, "workers": workers_s, "cpu": main_s + workers_s}


def default_run(quick: bool):
    """``formation-testbed run`` as a user types it (the default scenario, video on) as frames
    per CPU second of every process (the figure machine load changes least), side by side with
    the same command of each ``DEFAULT_RUN_BEFORE`` tree (from ``git archive``, run in turn with
    this one in the same sitting, so all see the same load). Two idle cores give a wall time of
    at least max(main process, all / 2) plus the serial start and end; 25 s of wall needs at
    least 1,884 / 50 = 38 frames per CPU second."""
    import os

    overrides = ["--set", "duration=6"] if quick else []
    repo = Path(__file__).resolve().parents[1]
    sides = []
    with tempfile.TemporaryDirectory() as tmp:
        load = os.getloadavg()[0]
        for rev in DEFAULT_RUN_BEFORE:
            source = Path(tmp) / rev
            source.mkdir()
            try:
                archive = subprocess.run(["git", "-C", str(repo), "archive", rev], capture_output=True,
                                         check=True, timeout=120).stdout
                subprocess.run(["tar", "-x", "-C", str(source)], input=archive, check=True, timeout=120)
            except (OSError, subprocess.SubprocessError) as exc:
                sides.append((rev, None, f"no {rev} tree to compare with ({type(exc).__name__})"))
                continue
            sides.append((rev, _default_run_once(source, Path(tmp) / f"{rev}-run", overrides), None))
        now = _default_run_once(None, Path(tmp) / "now-run", overrides)
    rate = now["frames"] / now["cpu"]

    def said(rev, run, missing):
        if missing:
            return missing
        before = run["frames"] / run["cpu"]
        return (f"{rev} (same sitting): {before:.1f} frames per CPU s, {run['cpu']:.1f} s CPU (main "
                f"{run['main']:.1f} + workers {run['workers']:.1f}), {run['wall']:.1f} s wall; now/{rev} "
                f"{rate / before:.2f}x")

    return row("formation-testbed run (default, video on): frames per CPU second", rate, "frames/s",
               "≥ 38 (1,884 frames in ≤ 25 s on 2 idle cores needs ≤ 50 s CPU)",
               f"now: {now['frames']} frames, {now['cpu']:.1f} s CPU (main {now['main']:.1f} + workers "
               f"{now['workers']:.1f}), {now['wall']:.1f} s wall; {'; '.join(said(*side) for side in sides)}; "
               f"load average {load:.1f} at start{', 6 s runs' if quick else ''}")


# -- memory ------------------------------------------------------------------------------------

_PEAK_RSS = """
import json, resource, sys
from testbed.runner import run
from testbed.scenario import load_scenario
result = run(scenario=load_scenario("carry_triangle", {"duration": DURATION, "completion.tolerance": 1e-9}), out=sys.argv[1])
self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({"self_mb": self_kb / 1024, "child_mb": child_kb / 1024, "sim_time": result.metrics["sim_time"]}))
"""


def memory(quick: bool):
    duration = 6.0 if quick else 60.0
    with tempfile.TemporaryDirectory() as tmp:
        code = _PEAK_RSS.replace("DURATION", str(duration))
        out = subprocess.run([sys.executable, "-c", code, str(Path(tmp) / "run")], capture_output=True, text=True,
                             check=True, timeout=1200)
        figures = json.loads(out.stdout.strip().splitlines()[-1])
    workers = load_scenario("carry_triangle").recorder.workers
    total = figures["self_mb"] + workers * figures["child_mb"]
    yield row("peak RSS of a carry_triangle run with video, all processes", total, "MB", "≤ 500 for 60 s",
              f"{duration:.0f} s run: main {figures['self_mb']:.0f} MB + {workers} render workers × "
              f"≤ {figures['child_mb']:.0f} MB (bound: each at its own peak)")
    # log memory per step at three run lengths: linear growth means a constant figure
    per_step = []
    for seconds in (10.0, 20.0, 40.0):
        scenario = load_scenario("carry_triangle", {"duration": seconds, "completion.tolerance": 1e-9},
                                 backend="kinematic")
        tracemalloc.start()
        result = run(scenario=scenario, plots=False)
        current, _ = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        per_step.append(current / result.metrics["steps"])
        del result
    yield row("log memory per control step (10 s, 20 s, 40 s runs)", np.mean(per_step), "bytes/step",
              "constant", " / ".join(f"{b:.0f}" for b in per_step))


# -- planning --------------------------------------------------------------------------------


def planning(quick: bool):
    """OMPL planning for the two planned scenarios over seeds: the median time (search, shortcuts,
    rounding and the 1 cm verification) and the path length against the straight-line lower bound."""
    seeds = range(3 if quick else 10)
    for name in ("carry_doorway", "push_corridor"):
        times, ratios = [], []
        for seed in seeds:
            build._PLANS.clear()   # plan afresh, not from the per-process cache
            plan = build.prepare(load_scenario(name, overrides={"path.seed": seed})).plan
            times.append(plan.planning_time_s)
            ratios.append(plan.length_m / plan.straight_line_m)
        planner = load_scenario(name).path.planner
        yield row(f"planning time, {name} ({planner}, median of {len(times)} seeds)", np.median(times), "s", None,
                  f"min {min(times):.2f} s, max {max(times):.2f} s")
        yield row(f"planned length / straight line, {name} (median)", np.median(ratios), "ratio", None,
                  f"min {min(ratios):.3f}, max {max(ratios):.3f}; straight line {plan.straight_line_m:.2f} m")


# -- log checkpoints ---------------------------------------------------------------------------


def log_checkpoint(quick: bool):
    """Cost of one log checkpoint (the rows of 5 s at 48 Hz, 240, written as a new chunk) when the
    log holds 3,000 rows and when it holds 30,000, 30 robots; beside it the cost of rewriting the
    whole log (what a checkpoint cost before chunks)."""
    setup = build.prepare(scenario_from_dict(_grid_scenario(30, "kinematic", 48)))
    world = build.make_world(setup)
    sim, _ = simulation(setup, world, logger=False)
    step = sim.step()
    repeats = 3 if quick else 7
    new_rows = 240
    with tempfile.TemporaryDirectory() as tmp:
        logger = Logger(setup, Path(tmp) / "log.npz", checkpoint_s=1e9)
        logger.on_start(sim)
        cost, rewrite = {}, {}
        for size in (3_000, 30_000):
            while logger._rows < size:
                logger.on_step(step)
            logger.checkpoint()
            seconds = []
            for _ in range(repeats):
                for _ in range(new_rows):
                    logger.on_step(step)
                t0 = time.perf_counter()
                logger.checkpoint()
                seconds.append(time.perf_counter() - t0)
            cost[size] = float(np.median(seconds))
            t0 = time.perf_counter()
            logger.save(Path(tmp) / "whole.npz")
            rewrite[size] = time.perf_counter() - t0
    yield row("log checkpoint at 30,000 rows / at 3,000 (30 robots)", cost[30_000] / cost[3_000], "ratio", "≤ 2",
              f"{new_rows} new rows: {1e3 * cost[3_000]:.1f} ms at 3,000 rows, {1e3 * cost[30_000]:.1f} ms at 30,000 "
              f"(median of {repeats}); rewriting the whole log: {1e3 * rewrite[3_000]:.0f} ms and "
              f"{1e3 * rewrite[30_000]:.0f} ms")


# -- safety filter ---------------------------------------------------------------------------


def safety(quick: bool):
    """The barrier-certificate filter alone on the swap task (every plus sign crosses at once), CPU ms
    per control step, best of a few deterministic repeats per step; then the solvers side by side."""
    from benchmarks.bench_safety import crossing

    repeats = 1 if quick else 3
    seconds = 4.0 if quick else 8.0
    targets = {50: "≤ 2 ms", 1000: "≤ 50 ms"}
    for m in (10, 50, 100, 1000):
        f = crossing(m, seconds, "auto", repeats=repeats)
        # the steps it acts on are the figure: the mean over a run falls with the run's length
        yield row(f"safety filter per control step while acting, swap task, m = {m:4d}", f["active_mean"] * 1e3,
                  "ms CPU", targets.get(m), f"acting on {f['active']:.0%} of {seconds:.0f} s; mean over all steps "
                  f"{f['mean'] * 1e3:.2f} ms, p95 {f['p95'] * 1e3:.2f}; closest pair {f['closest']:.3f} m")
    seconds = 8.0 if quick else 20.0
    rtf, cpu_rtf = {}, {}
    for trial in range(1 if quick else 3):   # best of three: the least disturbed by the neighbours' load
        for kind in ("barrier", "none"):
            scenario = load_scenario("swap", {"robots.count": 1000, "duration": seconds, "safety.type": kind,
                                              "recorder.video": False})
            t0 = time.process_time()
            metrics = run(scenario=scenario, plots=False).metrics
            cpu = seconds / (time.process_time() - t0)   # the whole run, set-up and log included
            if kind not in rtf or metrics["real_time_factor"] > rtf[kind]["real_time_factor"]:
                rtf[kind] = metrics
            cpu_rtf[kind] = max(cpu, cpu_rtf.get(kind, 0.0))
    with_filter = rtf["barrier"]
    yield row("kinematic loop with the barrier filter, swap task, m = 1000, 30 Hz (best of 3)",
              with_filter["real_time_factor"],
              "× real time", "≥ 10", f"{cpu_rtf['barrier']:.1f}× on CPU time; without the filter "
              f"{rtf['none']['real_time_factor']:.1f}× ({cpu_rtf['none']:.1f}× CPU); {seconds:.0f} s simulated, filter "
              f"acting on {with_filter['safety_active_fraction']:.0%} of steps, closest pair "
              f"{with_filter['min_robot_separation']:.3f} m ({rtf['none']['min_robot_separation']:.3f} m without)")
    for m, solvers in ((100, ("daqp", "osqp", "clarabel")), (1000, ("osqp", "clarabel"))):
        for solver in solvers:
            f = crossing(m, 4.0, solver, repeats=1 if quick or m == 1000 else 2)
            yield row(f"safety filter when acting, m = {m:4d}, solver {solver}", f["active_mean"] * 1e3, "ms CPU",
                      note=f"mean over all steps {f['mean'] * 1e3:.2f} ms")


def safety_cost(quick: bool):
    """The barrier filter's cost in the loop (issue 28): filter-on / filter-off kinematic loop time on the swap
    task, side by side in one run (benchmarks/bench_safety.py: ``loop_ratio``), and the filter alone per acting
    step at m = 10,000 (``crossing``). The load average is printed: the machine is shared."""
    import os

    from benchmarks.bench_safety import crossing, loop_ratio

    for m in (10, 50, 100, 1000):
        load = os.getloadavg()[0]
        # the median of interleaved repeats: one run's ratio moves by about ±0.07 on this shared machine
        f = loop_ratio(m, 10.0 if quick else None, repeats=2 if quick else 3 if m >= 1000 else 5)
        yield row(f"kinematic loop filter on / off, swap task, m = {m:5d}", f["ratio"], "ratio",
                  "≤ 1.5" if m <= 100 else "≤ 3",
                  f"median of {len(f['ratios'])} repeats ({min(f['ratios']):.2f}–{max(f['ratios']):.2f}); "
                  f"off {f['off_ms']:.2f} ms, on {f['on_ms']:.2f} ms per step (CPU); filter {f['filter_share']:.0%} "
                  f"of the filtered loop, acting on {f['active']:.0%} of {f['sim_s']:.1f} s "
                  f"({'completed' if f['completed'] else 'not completed'}); load average {load:.1f}")
    load = os.getloadavg()[0]
    f = crossing(10000, 3.0 if quick else 4.0)
    yield row("safety filter per acting step, swap task, m = 10000", f["active_mean"] * 1e3, "ms CPU", "≤ 50",
              f"acting on {f['active']:.0%} of steps; median {f['median'] * 1e3:.1f}, p95 {f['p95'] * 1e3:.1f}, "
              f"max {f['max'] * 1e3:.1f} ms; closest pair {f['closest']:.3f} m; load average {load:.1f}")


def ros2(quick: bool):
    from benchmarks.bench_ros2 import ros2_nodes

    yield from ros2_nodes(quick)


SECTIONS = {
    "loop_overhead": loop_overhead,
    "real_time_factor": real_time_factor,
    "pybullet_scaling": pybullet_scaling,
    "kinematic_scaling": kinematic_scaling,
    "controller_cost": controller_cost,
    "batched": batched_throughput,
    "recorder": recorder,
    "memory": memory,
    "planning": planning,
    "log_checkpoint": log_checkpoint,
    "safety": safety,
    "safety_cost": safety_cost,
    "ros2": ros2,
}


# -- run.mcap and run.rrd (issue 26) ------------------------------------------------------------


def mcap_recorder(quick: bool):
    """recorder.mcap: true at 100 kinematic robots: two runs in one process stepped in turn, two
    flushes at a time; the median of the per-pair ratios (wall, CPU of both processes, CPU of the
    loop's process), with their quartiles and the ratio of the totals."""
    from benchmarks.bench_interop import recorder_cost

    f = recorder_cost(_grid_scenario(100, "kinematic", 30), rounds=1 if quick else 4, pairs=16 if quick else 30)
    us = lambda key: 1e6 * f[key]   # noqa: E731

    def extra(key):
        q1, median, q3 = np.percentile(100.0 * (f[key] - 1.0), [25, 50, 75])
        return median, (f"median of {f['pairs']} pairs of {f['block']}-step blocks, quartiles {q1:+.1f} / "
                        f"{q3:+.1f} %, the totals' ratio {100.0 * (f['totals'][key] - 1.0):+.1f} %")

    median, spread = extra("wall")
    yield row("recorder.mcap: extra loop wall time, m = 100 kinematic robots", median, "%", "≤ 5",
              f"{spread}; {us('plain_step_s'):.0f} µs a step without, {us('mcap_step_s'):.0f} µs with; "
              f"{f['bytes_per_step'] / 1e3:.1f} kB a step, appended every "
              f"{f['flush_steps']} steps by the writer process (its start {f['start_s']:.2f} s before the first "
              f"step, the last append and the summary {1e3 * f['end_s']:.0f} ms after the last)")
    median, spread = extra("cpu")
    yield row("recorder.mcap: extra CPU time (both processes), m = 100 kinematic robots", median, "%", None,
              f"{spread}; {us('plain_cpu_step_s'):.0f} µs of CPU a step without; with, {us('loop_cpu_step_s'):.0f} "
              f"µs in the loop's process and {us('writer_cpu_step_s'):.0f} µs in the writer's "
              f"({f['spilled_cpu_s'] * 1e3:.0f} ms of it during the other run's blocks)")
    median, spread = extra("loop_cpu")
    yield row("recorder.mcap: extra CPU time of the loop's process alone, m = 100 kinematic robots", median, "%",
              None, f"{spread}: the wall time's extra when the writer has a core of its own")


def export(quick: bool):
    """formation-testbed export of the default run (carry_triangle, 90 s, PyBullet) to MCAP and Rerun."""
    from benchmarks.bench_interop import export_times

    with tempfile.TemporaryDirectory() as tmp:
        result = run(scenario=load_scenario(overrides={"recorder.video": False}), out=Path(tmp) / "run", plots=False)
        steps = len(result.log["t"])
        times = export_times(result.directory, 2 if quick else 5)
        for to, (best, cli, cpu) in times.items():
            yield row(f"export --to {to}, default run", best, "s", "≤ 2",
                      f"{steps} steps; best of repeats in-process (imports done); the CLI in a fresh process "
                      f"{cli:.2f} s wall, {cpu:.2f} s CPU (interpreter start and imports included)")


SECTIONS.update(mcap_recorder=mcap_recorder, export=export)
