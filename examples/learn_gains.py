"""Learn the tracker's gains (γ, k) by cross-entropy search, every generation one batched run.

A dependency-light training loop (numpy only): the population of candidate gains is evaluated
as the copies of one ``FormationVectorEnv`` over the batched kinematic backend — each copy
runs ``paper_fig2`` with its own (γ, k), the agent's residual action is zero, so the return is
that of the paper's tracker with those gains, with the default reward of
``testbed.envs.observe`` over whole episodes (tracking and shape error, leader progress,
separation, the success bonus when the run completes) — and the search keeps the best quarter, refits
a Gaussian over log γ, log k to them, and samples the next generation. It starts from the
scenario's gains (γ = 2, k = 3) and prints the learning curve: the return of the mean gains
per generation.

    python examples/learn_gains.py --generations 8 --population 32
"""

from __future__ import annotations

import argparse

import numpy as np

from testbed.envs.vector import FormationVectorEnv


def episode_returns(gamma, k, *, scenario: str, duration: float, seed: int) -> np.ndarray:
    """Return of one episode per candidate (γ_b, k_b): the reward summed until the copy's episode ends."""
    overrides = {} if duration is None else {"duration": duration}
    env = FormationVectorEnv(len(gamma), scenario, overrides=overrides, residual="paper", gamma=gamma, k=k)
    env.reset(seed=seed)
    zero = np.zeros(env.action_space.shape)
    total = np.zeros(env.num_envs)
    alive = np.ones(env.num_envs, dtype=bool)
    while alive.any():
        _, reward, terminated, truncated, _ = env.step(zero)
        total += np.where(alive, reward, 0.0)
        alive &= ~(terminated | truncated)
    return total


def cross_entropy(*, generations: int, population: int, elite: float = 0.25, scenario: str = "paper_fig2",
                  duration: float | None = None, start=(2.0, 3.0), seed: int = 0):
    """Cross-entropy search over (log γ, log k).

    Each generation runs the ``population`` samples and, as one more copy in the same batch,
    the current mean gains (generation 0: the start gains), so the curve shows where the
    search stands. Yields (generation, returns of the samples, mean gains, their return).
    """
    rng = np.random.default_rng(seed)
    mean = np.log(np.asarray(start, dtype=float))
    std = np.array([0.7, 0.7])
    keep = max(2, int(round(elite * population)))
    for generation in range(generations):
        samples = mean + std * rng.standard_normal((population, 2))
        candidates = np.exp(np.vstack([samples, mean]))
        returns = episode_returns(candidates[:, 0], candidates[:, 1], scenario=scenario, duration=duration, seed=seed)
        yield generation, returns[:-1], np.exp(mean), float(returns[-1])
        best = samples[np.argsort(returns[:-1])[::-1][:keep]]
        mean = best.mean(axis=0)
        std = best.std(axis=0) + 0.05   # a floor: keep exploring a little


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=8)
    parser.add_argument("--population", type=int, default=32)
    parser.add_argument("--duration", type=float, default=None,
                        help="episode length, simulated s (default: the scenario's, 90 s; an episode ends earlier "
                        "when the run completes)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print("generation   γ (mean)   k (mean)   return of the mean gains   samples: mean return   best return")
    curve = []
    for generation, returns, gains, mean_return in cross_entropy(
            generations=args.generations, population=args.population, duration=args.duration, seed=args.seed):
        curve.append(mean_return)
        print(f"{generation:10d}   {gains[0]:8.3f}   {gains[1]:8.3f}   {mean_return:24.3f}   {returns.mean():20.3f}"
              f"   {returns.max():11.3f}", flush=True)
    return curve


if __name__ == "__main__":
    main()
