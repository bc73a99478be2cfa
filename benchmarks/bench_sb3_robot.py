"""SB3 PPO on the continuous chapter-4 point robot, with and without the distance shaping wrapper.

Run by hand in a separate venv that has stable-baselines3 (torch), never as a dependency of ltlrl:

    python -m venv /work/venv-sb3 && /work/venv-sb3/bin/pip install stable-baselines3 \
        gymnasium numpy scipy networkx matplotlib tqdm cvxpy
    PYTHONPATH=. /work/venv-sb3/bin/python benchmarks/bench_sb3_robot.py --seeds 3 --budget 200000

The environment is ``ProductEnv(ltlrl/PointRobot-v0, CHAPTER4_TASK)`` (finite semantics, 200 steps),
wrapped as the docs say: ``FlattenObservation(DistanceShapingWrapper(env, distance))`` for the
shaped runs and ``FlattenObservation(env)`` for the unshaped ones (observation: position and a
one-hot automaton state). The budget is stated up front (``--budget`` env steps per run). Each
trained policy (deterministic ``predict``) is evaluated on 100 episodes of the *unshaped* product
(success = the episode ends accepting) and compared with the exact step-bounded Pmax of the
robot's discretisation. One JSON line per run, then a summary.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import FlattenObservation
import torch
from stable_baselines3 import PPO

import ltlrl.envs  # noqa: F401  (registers ltlrl/PointRobot-v0)
from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv, discretise
from ltlrl.learners import evaluate_env
from ltlrl.product import ProductEnv, max_satisfaction
from ltlrl.shaping import DistanceShapingWrapper

HORIZON = 200


def make(shaped: bool, gamma: float) -> gym.Env:
    env = ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK)
    if shaped:
        env = DistanceShapingWrapper(env, PointRobotEnv().distance, gamma=gamma)
    return FlattenObservation(env)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--budget", type=int, default=200_000)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--eval-episodes", type=int, default=100)
    ap.add_argument("--variants", nargs="+", default=["shaped", "unshaped"])
    args = ap.parse_args()
    torch.set_num_threads(1)  # 2 shared cores; PPO's small MLP gains nothing from more
    pmax = max_satisfaction(discretise(PointRobotEnv()), CHAPTER4_TASK, semantics="finite",
                            horizon=HORIZON).probability
    rows = []
    for variant in args.variants:
        for seed in range(args.seeds):
            t0 = time.perf_counter()
            model = PPO("MlpPolicy", make(variant == "shaped", args.gamma), gamma=args.gamma,
                        seed=seed, verbose=0, device="cpu")
            model.learn(args.budget)
            seconds = time.perf_counter() - t0
            flat = FlattenObservation(ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK))

            def policy(obs, _flat=flat, _model=model):
                x = gym.spaces.flatten(_flat.env.observation_space, obs)
                return int(_model.predict(x, deterministic=True)[0])

            rate = evaluate_env(flat.env, policy, episodes=args.eval_episodes, seed=10_000)
            row = {"variant": variant, "seed": seed, "budget": args.budget,
                   "greedy_success": rate, "pmax_discretised": pmax,
                   "reached_80pct": rate >= 0.8 * pmax, "seconds": round(seconds, 1)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    for variant in args.variants:
        rs = [r for r in rows if r["variant"] == variant]
        rates = [r["greedy_success"] for r in rs]
        print(f"{variant}: {sum(r['reached_80pct'] for r in rs)}/{len(rs)} runs >= 80% of Pmax "
              f"{pmax:.3f}; success min {min(rates):.2f} mean {np.mean(rates):.2f}; "
              f"{np.mean([r['seconds'] for r in rs]):.0f} s per run")


if __name__ == "__main__":
    main()
