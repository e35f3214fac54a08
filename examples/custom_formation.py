"""A custom formation defined in code, driven through the paper's scheme without a scenario file.

Builds a V of five robots from explicit offsets on a k-nearest-neighbour pair graph, puts the
virtual leader on a circle, and runs the coordinator and trackers against the kinematic world
(swap in any other plant with the same interface: sense / actuate / advance). Then plots the
robots' paths and F(x̃_d) over time.

    python examples/custom_formation.py --out custom_formation
"""

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import controllers as C
from testbed.loop import Simulation
from testbed.worlds import KinematicWorld


def v_formation(spacing=0.7):
    """Five robots in a V opening backwards, leader at the tip's centroid side."""
    offsets = np.array([[0.0, 0.0], [-1.0, 1.0], [-1.0, -1.0], [-2.0, 2.0], [-2.0, -2.0]]) * spacing / np.sqrt(2)
    offsets -= offsets.mean(axis=0)                       # the virtual leader at the centroid
    edges = C.nearest_neighbour_graph(offsets, k=3)       # not the complete graph
    return C.from_offsets(offsets, edges=edges, pair_weight=1.0, leader_weight=0.5)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=Path("custom_formation"))
    args = parser.parse_args(argv)

    formation = v_formation()
    path = C.circle(center=[0.0, 3.0], radius=3.0)
    rng = np.random.default_rng(0)
    # start the virtual vehicles scattered around the formation: the descent on F forms the V
    start = formation.offsets + rng.normal(0.0, 0.3, size=formation.offsets.shape)
    coordinator = C.Coordinator(formation, path, c=1.0, c0=0.3, frame="path", initial_offsets=start)
    tracker = C.Tracker(gamma=2.0, k=3.0, epsilon=0.05, max_speed=0.6, max_turn_rate=2.0)
    poses = np.column_stack([coordinator.positions(), np.zeros(formation.num_robots)])
    dt = 1.0 / 30.0
    sim = Simulation(KinematicWorld(poses, dt), coordinator, tracker, rng)

    steps = [sim.step() for _ in range(int(args.seconds / dt))]
    xy = np.array([s.truth.position for s in steps])
    F = np.array([s.reference.formation_value for s in steps])
    t = np.array([s.t for s in steps])
    print(f"F: {F[0]:.3g} → {F[-1]:.3g}; final shape error {formation.shape_error(xy[-1]):.3f} m")

    args.out.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(10, 4.5), dpi=110)
    ax_xy, ax_f = fig.subplots(1, 2)
    ring = path.sample()
    ax_xy.plot(ring[:, 0], ring[:, 1], "k--", lw=1, label="leader path")
    for i in range(formation.num_robots):
        ax_xy.plot(xy[:, i, 0], xy[:, i, 1], lw=1)
    for k in np.linspace(0, len(steps) - 1, 6).astype(int):
        for i, j in formation.live_edges:
            ax_xy.plot(xy[k, [i, j], 0], xy[k, [i, j], 1], "k-", lw=0.8)
    ax_xy.set_aspect("equal")
    ax_xy.set_title("a V on a 3-nearest-neighbour graph")
    ax_f.semilogy(t, np.maximum(F, 1e-16))
    ax_f.set_xlabel("t (s)")
    ax_f.set_ylabel("F(x̃_d)")
    fig.tight_layout()
    fig.savefig(args.out / "custom_formation.png")
    print(f"wrote {args.out / 'custom_formation.png'}")
    return F, formation.shape_error(xy[-1])


if __name__ == "__main__":
    main()
