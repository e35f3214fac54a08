"""How fast the PyBullet world runs, and what our wrapper costs on top of Bullet.

Prints:

1. the real-time factor of a 3-robot carry world driven through the World interface
   (sense → actuate → advance, 240 Hz physics, 48 Hz control);
2. the ratio of that loop's time to bare ``stepSimulation`` on an identical world with the
   same wheel speeds replayed by raw ``setJointMotorControlArray`` calls, the two advanced in
   lockstep half a second at a time (alternating which goes first), median of the trials.
   The replay must end in a bitwise-identical state, or the two did not do the same work;
3. the cost per physics step for m = 3, 10, 30, 100 robots, split into stepSimulation and the
   per-control-step sense and actuate calls, with the real-time factor.

Run:  python benchmarks/bench_bullet.py [--trials 7]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from testbed.worlds.bullet import BulletWorld, PayloadSpec
from testbed.worlds.robot import wheel_speeds

PLATE = PayloadSpec("carry", size_m=(1.4, 1.4, 0.05), mass_kg=2.0, friction=1.0, x_m=0.0, y_m=0.0)
TRIANGLE = np.column_stack(
    [np.cos(np.deg2rad([-90, 30, 150])), np.sin(np.deg2rad([-90, 30, 150])), np.zeros(3)]
) / np.sqrt(3.0)


def wavy_commands(num_robots: int, steps: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Smoothly varying (v, ω) that keep robots moving and turning, different per robot."""
    k = np.arange(num_robots)
    return [
        (0.15 + 0.1 * np.sin(0.1 * t + k), 0.4 * np.sin(0.07 * t + 2 * k)) for t in range(steps)
    ]


def grid(num_robots: int, spacing_m: float = 0.6) -> np.ndarray:
    side = int(np.ceil(np.sqrt(num_robots)))
    i = np.arange(num_robots)
    return np.column_stack([spacing_m * (i % side), spacing_m * (i // side), np.zeros(num_robots)])


def final_state(world: BulletWorld) -> bytes:
    client = world.client
    state = []
    for body in world.robot_ids + ([] if world.payload_id is None else [world.payload_id]):
        state += client.getBasePositionAndOrientation(body)[0] + client.getBaseVelocity(body)[0]
    return np.array(state).tobytes()


def run_loop(world: BulletWorld, commands) -> None:
    """The World-interface control loop."""
    for v, omega in commands:
        world.sense()
        world.actuate(v, omega, None)
        world.advance()


def run_bare(world: BulletWorld, wheel_commands) -> None:
    """Raw motor calls and stepSimulation, replaying the wheel speeds the loop sends."""
    client = world.client
    wheels = world.fleet._wheel_joints
    forces = [world.fleet.motor_torque_n_m] * 2
    step = client.stepSimulation
    substeps = world.steps_per_control
    for left, right in wheel_commands:
        for body, wl, wr in zip(world.robot_ids, left.tolist(), right.tolist()):
            client.setJointMotorControlArray(
                body, wheels, client.VELOCITY_CONTROL, targetVelocities=[wl, wr], forces=forces
            )
        for _ in range(substeps):
            step()


def timed(run, *args) -> np.ndarray:
    """(wall, CPU) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    run(*args)
    return np.array([time.perf_counter() - wall, time.process_time() - cpu])


def loop_versus_bare(trials: int, chunks: int, chunk_steps: int) -> None:
    """Both worlds advance in lockstep, chunk by chunk, alternating which runs first, so
    that both see the same machine load; wall and process CPU time are both reported."""
    control_steps = chunks * chunk_steps
    commands = wavy_commands(3, control_steps)
    rtf, ratio = [], []
    for _ in range(trials):
        loop_world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
        bare_world = BulletWorld(start_pose=TRIANGLE, payload=PLATE)
        fleet = loop_world.fleet
        wheel_commands = [
            wheel_speeds(v, omega, fleet.geometry, fleet.max_wheel_speed_rad_s)
            for v, omega in commands
        ]
        loop_s, bare_s = np.zeros(2), np.zeros(2)
        for chunk in range(chunks):
            part = slice(chunk * chunk_steps, (chunk + 1) * chunk_steps)
            if chunk % 2 == 0:
                loop_s += timed(run_loop, loop_world, commands[part])
                bare_s += timed(run_bare, bare_world, wheel_commands[part])
            else:
                bare_s += timed(run_bare, bare_world, wheel_commands[part])
                loop_s += timed(run_loop, loop_world, commands[part])
        if final_state(loop_world) != final_state(bare_world):
            raise RuntimeError("bare replay diverged from the loop: they did different work")
        loop_world.close()
        bare_world.close()
        rtf.append(control_steps * loop_world.control_dt / loop_s)
        ratio.append(loop_s / bare_s)
    rtf, ratio = np.array(rtf), np.array(ratio)
    print(f"3-robot carry world, {control_steps / 48:.0f} s simulated per trial, {trials} trials,"
          f" medians (wall | CPU)")
    print(f"  real-time factor of the World loop:   {np.median(rtf[:, 0]):6.1f}x |"
          f" {np.median(rtf[:, 1]):6.1f}x")
    print(f"  loop / bare stepSimulation time:      {np.median(ratio[:, 0]):6.3f}  |"
          f" {np.median(ratio[:, 1]):6.3f}"
          f"   (wall range {ratio[:, 0].min():.3f} to {ratio[:, 0].max():.3f})")


def per_step_cost(sizes: list[int], trials: int, control_steps: int) -> None:
    print("cost per 1/240 s physics step (48 Hz control, robots on a 0.6 m grid, no payload),")
    print("median of trials; wall-clock split, and process CPU time of the whole loop")
    print("     m   total_us  step_us  sense_us  actuate_us   cpu_us  real-time (wall | CPU)")
    for m in sizes:
        world = BulletWorld(start_pose=grid(m))
        commands = wavy_commands(m, control_steps)
        physics_steps = control_steps * world.steps_per_control
        splits, cpus = [], []
        for _ in range(trials):
            split = np.zeros(3)
            cpu = time.process_time()
            for v, omega in commands:
                t0 = time.perf_counter()
                world.sense()
                t1 = time.perf_counter()
                world.actuate(v, omega, None)
                t2 = time.perf_counter()
                world.advance()
                split += [t1 - t0, t2 - t1, time.perf_counter() - t2]
            cpus.append((time.process_time() - cpu) / physics_steps)
            splits.append(split / physics_steps)
        world.close()
        sense, actuate, step = np.median(splits, axis=0) * 1e6
        total = sense + actuate + step
        cpu = np.median(cpus) * 1e6
        budget = 1e6 / 240
        print(f"  {m:4d}  {total:9.0f}  {step:7.0f}  {sense:8.1f}  {actuate:10.1f}  {cpu:7.0f}"
              f"  {budget / total:8.2f}x | {budget / cpu:5.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=7, help="repetitions, median reported")
    args = parser.parse_args()
    loop_versus_bare(trials=args.trials, chunks=20, chunk_steps=24)
    per_step_cost([3, 10, 30, 100], trials=max(5, args.trials), control_steps=48)


if __name__ == "__main__":
    main()
