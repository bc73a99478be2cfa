"""Tile coding vs RBF features for the linear actor-critic on the point robot (issue 11).

    python benchmarks/bench_env_tiles_robot.py [--seeds 2 3 ... 11] [--budget 100000]

Settings chosen on seeds 0 and 1 (tiles 15 x 10, 8 tilings, alpha = beta = 1.0; RBF:
RESULTS.md's 16 x 11 centres, alpha = beta = 0.5), shaped by the Eq. 4.33 distance potential,
16 copies; the greedy policy is evaluated on 100 episodes. Prints one JSON line per run.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import ltlrl.envs  # noqa: F401
from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv
from ltlrl.learners import RBFFeatures, TileCoding, evaluate_env, learn_env
from ltlrl.product import ProductEnv
from ltlrl.shaping import DistancePotential


def make():
    return ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(2, 12)))
    ap.add_argument("--budget", type=int, default=100_000)
    ap.add_argument("--features", nargs="+", default=["tiles"])
    a = ap.parse_args()
    phi = DistancePotential(make().automaton, PointRobotEnv().distance, gamma=0.99,
                            batched=True)
    for kind in a.features:
        rates = []
        for seed in a.seeds:
            if kind == "tiles":
                f, lr = TileCoding([0, 0], [15, 10], (15, 10), n_tilings=8, seed=seed), 1.0
            else:
                f, lr = RBFFeatures([0, 0], [15, 10], (16, 11)), 0.5
            res = learn_env(make, episodes=10**9, max_steps=a.budget, n_envs=16, potential=phi,
                            features=f, alpha=lr, beta=lr, seed=seed)
            rate = evaluate_env(make(), res.policy, episodes=100, seed=10_000)
            rates.append(rate)
            print(json.dumps({"features": kind, "seed": seed, "greedy_success": rate,
                              "steps": res.steps,
                              "steps_per_second": round(res.steps_per_second)}), flush=True)
        print(f"== {kind}: {sum(r >= 0.8 for r in rates)}/{len(rates)} seeds >= 80% of Pmax "
              f"(1.0); min {min(rates):.2f} mean {np.mean(rates):.3f}", flush=True)


if __name__ == "__main__":
    main()
