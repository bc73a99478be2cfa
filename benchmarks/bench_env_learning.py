"""Throughput of learning from env.step (issue 11): learn_env on FrozenLake 8x8 and the point
robot, and the per-step overhead of ProductEnv + DistanceShapingWrapper.

    python benchmarks/bench_env_learning.py            # everything
    python benchmarks/bench_env_learning.py native     # the native vector env only

``native``: the numpy-batched ``ProductVectorEnv`` of FrozenLake's ``P`` (random actions, no
learning) and the tabular actor-critic of ``learn_env`` through it, for 16 / 64 / 256 envs,
against the loop of ProductEnvs and gymnasium's ``SyncVectorEnv``.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import ltlrl.envs  # noqa: F401
from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv
from ltlrl.learners import RBFFeatures, learn_env
from ltlrl.product import ProductEnv
from ltlrl.shaping import DistancePotential, DistanceShapingWrapper

TASK = "F goal & G !hole"


def base():
    return gym.make("FrozenLake-v1", map_name="8x8", is_slippery=True, max_episode_steps=200)


DESC = base().unwrapped.desc.astype(str).ravel()
LAB = [frozenset({"goal"}) if c == "G" else frozenset({"hole"}) if c == "H" else frozenset()
       for c in DESC]


def product():
    return ProductEnv(base(), TASK, lambda o: LAB[o])


def dist(o, a):
    r, c = divmod(int(o), 8)
    return float(abs(7 - r) + abs(7 - c)) if a == "goal" else 0.0


def per_step_us(env, n=50_000) -> float:
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(4, size=n).tolist()
    t = time.perf_counter()
    for a in acts:
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    return (time.perf_counter() - t) / n * 1e6


def native() -> None:
    import os

    from ltlrl.learners.product_vector import product_vector_env

    print(f"load average {os.getloadavg()}")
    for n in (16, 64, 256):
        v = product_vector_env(product(), n)
        v.reset(seed=0)
        acts = np.random.default_rng(0).integers(4, size=(2000, n))
        t = time.perf_counter()
        for a in acts:
            v.step(a)
        print(f"ProductVectorEnv FrozenLake 8x8, {n} envs, random actions: "
              f"{2000 * n / (time.perf_counter() - t):,.0f} env steps/s")
    sync = gym.vector.SyncVectorEnv([product] * 16)
    sync.reset(seed=0)
    acts = np.random.default_rng(0).integers(4, size=(1000, 16))
    t = time.perf_counter()
    for a in acts:
        sync.step(a)
    print(f"SyncVectorEnv of 16 ProductEnvs, random actions: "
          f"{16_000 / (time.perf_counter() - t):,.0f} env steps/s")
    phi = DistancePotential(product().automaton, dist, gamma=0.99)
    learner_rows([(16, "native", None), (16, "native", phi), (64, "native", phi),
                  (256, "native", phi), (16, "loop", phi), (64, "loop", phi)], 200_000)
    print(f"load average {os.getloadavg()}")


def learner_rows(rows, budget: int) -> None:
    """Best of 2 runs of the tabular actor-critic per (n_envs, vectorization, potential)."""
    for n_envs, vec, pot in rows:
        best = 0.0
        for rep in range(2):
            res = learn_env(product, episodes=10**9, max_steps=budget, n_envs=n_envs,
                            vectorization=vec, potential=pot, seed=rep)
            best = max(best, res.steps_per_second)
        print(f"learn_env actor_critic FrozenLake 8x8, {n_envs} envs, {vec}, "
              f"{'shaped' if pot is not None else 'unshaped'}: {best:,.0f} env steps/s")


def main() -> None:
    import sys

    if sys.argv[1:] == ["native"]:
        native()
        return
    for rep in range(3):
        b = per_step_us(base())
        p = per_step_us(product())
        s = per_step_us(DistanceShapingWrapper(product(), dist, gamma=0.99))
        print(f"FrozenLake 8x8 step: raw {b:.1f} us, ProductEnv {p:.1f} us (+{p - b:.1f}), "
              f"+ DistanceShapingWrapper {s:.1f} us (+{s - b:.1f} over raw)")
    phi = DistancePotential(product().automaton, dist, gamma=0.99)
    learner_rows([(16, "loop", None), (16, "loop", phi), (64, "loop", phi), (16, "sync", phi)],
                 100_000)
    native()
    robot = PointRobotEnv()

    def make():
        return ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK)

    rphi = DistancePotential(make().automaton, robot.distance, gamma=0.99, batched=True)
    res = learn_env(make, episodes=10**9, max_steps=30_000, potential=rphi,
                    features=RBFFeatures([0, 0], [15, 10], (16, 11)), seed=0)
    print(f"learn_env linear actor_critic point robot, 16 envs, shaped: "
          f"{res.steps_per_second:,.0f} env steps/s")
    print(f"point robot raw step: {per_step_us(gym.make('ltlrl/PointRobot-v0')):.1f} us, "
          f"ProductEnv {per_step_us(make()):.1f} us")


if __name__ == "__main__":
    main()
