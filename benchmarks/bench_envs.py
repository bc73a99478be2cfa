"""Benchmark of the grid-world model builder and of ProductEnv stepping (run by hand).

    python benchmarks/bench_envs.py

Prints the time of ``GridWorld.to_mdp()`` (vectorised, CSR) for 15x10 .. 500x500 grids,
``LabelledMDP.from_gymnasium`` on Taxi-v4, and environment steps per second of
``GridWorldEnv`` alone and inside ``ProductEnv`` with the chapter-4 task.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from ltlrl.envs import CHAPTER4_TASK, GridWorld, GridWorldEnv
from ltlrl.product import LabelledMDP, ProductEnv


def _best(f, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    rng = np.random.default_rng(0)
    for w, h in [(15, 10), (50, 50), (100, 100), (200, 200), (500, 500)]:
        labels = {(int(x), int(y)): {"o"} for x, y in zip(rng.integers(w, size=w * h // 10),
                                                          rng.integers(h, size=w * h // 10))}
        labels[(w - 1, h - 1)] = {"r1"}
        g = GridWorld(w, h, labels=labels, start=(0, 0), slip=0.1)
        t = _best(g.to_mdp, repeat=3 if w * h > 10_000 else 5)
        print(f"to_mdp {w}x{h}: {w * h} states, {g.to_mdp().transitions.nnz} nonzeros, "
              f"{t * 1e3:.1f} ms")
    taxi = gym.make("Taxi-v4")
    t = _best(lambda: LabelledMDP.from_gymnasium(taxi, lambda s: (), initial=0))
    print(f"from_gymnasium Taxi-v4 (500 states x 6 actions): {t * 1e3:.1f} ms")
    n = 50_000
    base = GridWorldEnv(slip=0.1)
    base.reset(seed=0)
    t = time.perf_counter()
    for i in range(n):
        base.step(i % 4)
    print(f"GridWorldEnv: {n / (time.perf_counter() - t):,.0f} steps/s")
    env = ProductEnv(GridWorldEnv(slip=0.1), CHAPTER4_TASK, violation="penalty")
    env.reset(seed=0)
    t = time.perf_counter()
    for i in range(n):
        if env.step(i % 4)[2]:
            env.reset()
    print(f"ProductEnv(chapter-4 task, penalty): {n / (time.perf_counter() - t):,.0f} steps/s")


if __name__ == "__main__":
    main()
