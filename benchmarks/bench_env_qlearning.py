"""Q-learning from env.step on FrozenLake 8x8 (issue 11): exploration schedule, step-size
schedule, optimistic initialisation and shaping, chosen on tuning seeds, reported on held-out
seeds (greedy policy, 1000 evaluation episodes each).

    python benchmarks/bench_env_qlearning.py tune   [--seeds 0 1 2] [--budget 250000]
    python benchmarks/bench_env_qlearning.py heldout --config NAME [--seeds 100 ... 109]
    python benchmarks/bench_env_qlearning.py keydoor --config NAME [--seeds 0 1]

``keydoor``: the same Q-learning setting on the key-and-door grid of
``examples/key_and_door.txt`` (``F(k & F d) & G !o``, slip 0.1, 200 steps), unshaped and
shaped by the Manhattan distance, greedy policy evaluated on 500 episodes.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

from ltlrl.learners import evaluate_env, learn_env
from ltlrl.product import LabelledMDP, ProductEnv, max_satisfaction
from ltlrl.shaping import DistancePotential

TASK = "F goal & G !hole"
HORIZON = 200


def make():
    env = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=True, max_episode_steps=HORIZON)
    desc = env.unwrapped.desc.astype(str).ravel()
    lab = [frozenset({"goal"}) if c == "G" else frozenset({"hole"}) if c == "H" else frozenset()
           for c in desc]
    return ProductEnv(env, TASK, lambda o: lab[o])


def dist(o, atom):
    r, c = divmod(int(o), 8)
    return float(abs(7 - r) + abs(7 - c)) if atom == "goal" else 0.0


CONFIGS = {
    # the settings of RESULTS.md's earlier row (0.25-0.72)
    "baseline": dict(alpha=0.5, epsilon=0.1),
    "a0.1": dict(alpha=0.1, epsilon=0.1),
    "a0.1_eps1to0": dict(alpha=0.1, epsilon=1.0, epsilon_final=0.0),
    "a0.1_eps1to0_opt": dict(alpha=0.1, epsilon=1.0, epsilon_final=0.0, q_init=1.0),
    "a0.1_eps1to0_g999": dict(alpha=0.1, epsilon=1.0, epsilon_final=0.0, gamma=0.999),
    "a1_decay0.6_eps1to0": dict(alpha=1.0, alpha_decay=0.6, epsilon=1.0, epsilon_final=0.0),
    "a0.1_eps1to0_shaped": dict(alpha=0.1, epsilon=1.0, epsilon_final=0.0, shaped=True),
    "a0.1to0.01_eps1to0": dict(alpha=0.1, alpha_final=0.01, epsilon=1.0, epsilon_final=0.0),
    "a0.2to0.01_eps1to0": dict(alpha=0.2, alpha_final=0.01, epsilon=1.0, epsilon_final=0.0),
    "a0.1to0.01_eps1to0_shaped": dict(alpha=0.1, alpha_final=0.01, epsilon=1.0,
                                      epsilon_final=0.0, shaped=True),
    "a1_decay0.5_eps1to0": dict(alpha=1.0, alpha_decay=0.5, epsilon=1.0, epsilon_final=0.0),
    "a1_decay0.7_eps1to0": dict(alpha=1.0, alpha_decay=0.7, epsilon=1.0, epsilon_final=0.0),
    "a1_decay0.6_eps1to0_g999": dict(alpha=1.0, alpha_decay=0.6, epsilon=1.0,
                                     epsilon_final=0.0, gamma=0.999),
    "a1_decay0.6_eps1to0_shaped": dict(alpha=1.0, alpha_decay=0.6, epsilon=1.0,
                                       epsilon_final=0.0, shaped=True),
    "a0.05_eps1to0_opt_g999": dict(alpha=0.05, epsilon=1.0, epsilon_final=0.0, q_init=1.0,
                                   gamma=0.999),
}


VECTORIZATION = "auto"  # the native numpy vector env of FrozenLake's P (same process)


def run(name: str, seed: int, budget: int, phi) -> dict:
    cfg = dict(CONFIGS[name])
    shaped = cfg.pop("shaped", False)
    cfg.setdefault("gamma", 0.99)
    t = time.perf_counter()
    res = learn_env(make, algorithm="q_learning", episodes=10**9, max_steps=budget,
                    vectorization=VECTORIZATION,
                    potential=phi if shaped else None, seed=seed, **cfg)
    rate = evaluate_env(make(), res.policy, episodes=1000, seed=10_000)
    return {"config": name, "seed": seed, "greedy_success": rate,
            "steps_per_second": round(res.steps_per_second),
            "seconds": round(time.perf_counter() - t, 1)}


def keydoor(a) -> None:
    from pathlib import Path

    from ltlrl.envs import GridWorldEnv

    text = (Path(__file__).resolve().parents[1] / "examples" / "key_and_door.txt").read_text()
    task = "F(k & F d) & G !o"

    def make_kd():
        return ProductEnv(gym.wrappers.TimeLimit(GridWorldEnv(text, slip=0.1), HORIZON), task)

    mdp = make_kd().unwrapped.to_mdp()
    pmax = max_satisfaction(mdp, task, semantics="finite", horizon=HORIZON).probability
    print(json.dumps({"task": "keydoor", "pmax_bounded": pmax}), flush=True)
    pos = np.asarray(mdp.positions)
    cells = {x: pos[[x in lab for lab in mdp.labels]] for x in mdp.atoms}

    def kd_dist(o, atom):
        return float(np.abs(cells[atom] - pos[int(o)]).sum(axis=1).min())

    phi = DistancePotential(make_kd().automaton, kd_dist, gamma=0.99)
    for name in a.config or ["a1_decay0.6_eps1to0"]:
        cfg = dict(CONFIGS[name])
        cfg.pop("shaped", False)
        cfg.setdefault("gamma", 0.99)
        for shaped in (False, True):
            for seed in a.seeds or [0, 1]:
                res = learn_env(make_kd, algorithm="q_learning", episodes=10**9,
                                max_steps=a.budget, potential=phi if shaped else None,
                                seed=seed, **cfg)
                rate = evaluate_env(make_kd(), res.policy, episodes=500, seed=10_000)
                print(json.dumps({"task": "keydoor", "config": name, "shaped": shaped,
                                  "seed": seed, "greedy_success": rate,
                                  "steps_per_second": round(res.steps_per_second)}),
                      flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=("tune", "heldout", "keydoor"))
    ap.add_argument("--config", nargs="+", default=None)
    ap.add_argument("--seeds", type=int, nargs="+", default=None)
    ap.add_argument("--budget", type=int, default=250_000)
    ap.add_argument("--vectorization", default="auto")
    a = ap.parse_args()
    global VECTORIZATION
    VECTORIZATION = a.vectorization
    if a.mode == "keydoor":
        keydoor(a)
        return
    env = make()
    desc = env.unwrapped.desc.astype(str).ravel()
    mdp = LabelledMDP.from_gymnasium(env.env, lambda o: {"goal"} if desc[o] == "G" else
                                     {"hole"} if desc[o] == "H" else set())
    pmax = max_satisfaction(mdp, TASK, semantics="finite", horizon=HORIZON).probability
    print(json.dumps({"pmax_bounded": pmax, "target_90pct": 0.9 * pmax}), flush=True)
    phi = DistancePotential(env.automaton, dist, gamma=0.99)
    seeds = a.seeds or ([0, 1, 2] if a.mode == "tune" else list(range(100, 110)))
    names = a.config or list(CONFIGS)
    for name in names:
        rows = [run(name, s, a.budget, phi) for s in seeds]
        for r in rows:
            print(json.dumps(r), flush=True)
        g = [r["greedy_success"] for r in rows]
        print(f"== {name}: min {min(g):.3f} mean {np.mean(g):.3f} "
              f"({sum(x >= 0.9 * pmax for x in g)}/{len(g)} >= 90% of Pmax)", flush=True)


if __name__ == "__main__":
    main()
