"""Learn the chapter-4 task from ``env.step`` on a continuous point robot (and FrozenLake 8x8).

    python examples/06_env_learning.py [--seeds 10] [--budget 100000]
                                       [--task robot|frozenlake|keydoor]

* ``robot``: the chapter-4 world as a 2-D point robot (``ltlrl/PointRobot-v0``: Box position,
  4 headings, Gaussian noise 0.1). The reference is the exact step-bounded Pmax of its cell
  discretisation (:func:`ltlrl.envs.discretise`). ``learn_env`` runs the Sec. 4.4
  actor-critic with linear function approximation (RBF features, one weight set per automaton
  state) on 16 batched copies, shaped with the distance potential of Eq. 4.33
  (:class:`ltlrl.shaping.DistancePotential` on the robot's Euclidean ``distance``) or
  unshaped, for a budget of env steps; the greedy policy is then evaluated on 100 episodes.
* ``frozenlake``: FrozenLake 8x8 (slippery), ``F goal & G !hole``, tabular actor-critic and
  Q-learning from ``env.step``, against the exact step-bounded Pmax.
* ``keydoor``: the key-and-door grid (``examples/key_and_door.txt``), ``F(k & F d) & G !o``,
  the same learners, shaped with the Manhattan distance to the key / door cells.

Prints one JSON line per run and a summary.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import ltlrl.envs  # noqa: F401  (registers ltlrl/PointRobot-v0)
from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv, discretise
from ltlrl.learners import RBFFeatures, evaluate_env, learn_env
from ltlrl.product import LabelledMDP, ProductEnv, max_satisfaction
from ltlrl.shaping import DistancePotential

HORIZON = 200
#: Tabular learners' settings: Q-learning with a visit-count step size and epsilon 1 -> 0 over the
#: budget (chosen on FrozenLake seeds 0-2; docs/env_learning.md, benchmarks/RESULTS.md).
SETTINGS = {"actor_critic": {},
            "q_learning": {"alpha": 1.0, "alpha_decay": 0.6, "epsilon": 1.0, "epsilon_final": 0.0}}


def robot(args) -> list[dict]:
    base = PointRobotEnv()
    pmax = max_satisfaction(discretise(base), CHAPTER4_TASK, semantics="finite",
                            horizon=HORIZON).probability

    def make():
        return ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK)

    phi = DistancePotential(make().automaton, base.distance, gamma=0.99, batched=True,
                            method=args.method)
    out = []
    for shaped in (True, False):
        for seed in range(args.seeds if shaped else min(args.seeds, args.unshaped_seeds)):
            res = learn_env(make, episodes=10**9, max_steps=args.budget, n_envs=16,
                            potential=phi if shaped else None, gamma=0.99, alpha=0.5, beta=0.5,
                            features=RBFFeatures([0, 0], [15, 10], (16, 11)), seed=seed)
            rate = evaluate_env(make(), res.policy, episodes=args.eval_episodes, seed=10_000)
            succ = np.nan_to_num(res.history.success_rate)
            hit = np.flatnonzero(succ >= 0.8 * pmax)
            row = {"task": "robot", "shaped": shaped, "seed": seed, "steps": res.steps,
                   "steps_per_second": round(res.steps_per_second), "greedy_success": rate,
                   "pmax_discretised": pmax, "reached_80pct": rate >= 0.8 * pmax,
                   "first_block_80pct": int(hit[0]) if hit.size else None}
            print(json.dumps(row), flush=True)
            out.append(row)
    return out


def tabular_runs(name: str, make, phi: DistancePotential, pmax: float, args) -> list[dict]:
    """The tabular learners (actor-critic, Q-learning), shaped by ``phi`` and unshaped, on the
    environment ``make()`` for ``args.seeds`` seeds each; one JSON line per run."""
    out = []
    for algorithm in ("actor_critic", "q_learning"):
        for shaped in (True, False):
            for seed in range(args.seeds):
                res = learn_env(make, algorithm=algorithm, episodes=10**9,
                                max_steps=args.budget, potential=phi if shaped else None,
                                gamma=0.99, seed=seed, **SETTINGS[algorithm])
                rate = evaluate_env(make(), res.policy, episodes=5 * args.eval_episodes,
                                    seed=10_000)
                row = {"task": name, "algorithm": algorithm, "shaped": shaped,
                       "seed": seed, "steps": res.steps,
                       "steps_per_second": round(res.steps_per_second),
                       "greedy_success": rate, "pmax_bounded": pmax,
                       "reached_90pct": rate >= 0.9 * pmax}
                print(json.dumps(row), flush=True)
                out.append(row)
    return out


def frozenlake(args) -> list[dict]:
    task = "F goal & G !hole"

    def make():
        env = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=True,
                       max_episode_steps=HORIZON)
        desc = env.unwrapped.desc.astype(str).ravel()
        lab = [frozenset({"goal"}) if c == "G" else frozenset({"hole"}) if c == "H"
               else frozenset() for c in desc]
        return ProductEnv(env, task, lambda o: lab[o])

    env = make()
    desc = env.unwrapped.desc.astype(str).ravel()
    mdp = LabelledMDP.from_gymnasium(env.env, lambda o: {"goal"} if desc[o] == "G" else
                                     {"hole"} if desc[o] == "H" else set())
    pmax = max_satisfaction(mdp, task, semantics="finite", horizon=HORIZON).probability

    def dist(o, atom):
        r, c = divmod(int(o), 8)
        return float(abs(7 - r) + abs(7 - c)) if atom == "goal" else 0.0

    phi = DistancePotential(env.automaton, dist, gamma=0.99)
    return tabular_runs("frozenlake8x8", make, phi, pmax, args)


def keydoor(args) -> list[dict]:
    """The key-and-door grid of examples/key_and_door.txt (MiniGrid-like: fetch the key, then
    the door, never touch a wall), ``F(k & F d) & G !o``, slip 0.1, from ``env.step``."""
    from pathlib import Path

    from ltlrl.envs import GridWorldEnv

    text = Path(__file__).resolve().with_name("key_and_door.txt").read_text()
    task = "F(k & F d) & G !o"

    def make():
        return ProductEnv(gym.wrappers.TimeLimit(GridWorldEnv(text, slip=0.1), HORIZON), task)

    grid = make().unwrapped
    mdp = grid.to_mdp()
    pmax = max_satisfaction(mdp, task, semantics="finite", horizon=HORIZON).probability
    pos = np.asarray(mdp.positions)
    cells = {a: pos[[a in lab for lab in mdp.labels]] for a in mdp.atoms}

    def dist(o, atom):
        return float(np.abs(cells[atom] - pos[int(o)]).sum(axis=1).min())

    phi = DistancePotential(make().automaton, dist, gamma=0.99)
    return tabular_runs("keydoor", make, phi, pmax, args)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=("robot", "frozenlake", "keydoor"),
                        default="robot")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--unshaped-seeds", type=int, default=3)
    parser.add_argument("--budget", type=int, default=100_000, help="env steps per run")
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--method", choices=("thesis", "staged"), default="thesis")
    args = parser.parse_args(argv)
    t0 = time.time()
    rows = {"robot": robot, "frozenlake": frozenlake, "keydoor": keydoor}[args.task](args)
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(f"{r.get('algorithm', 'linear_ac')} shaped={r['shaped']}", []).append(r)
    for k, g in groups.items():
        ok = sum(bool(r.get("reached_80pct", r.get("reached_90pct"))) for r in g)
        print(f"{k}: {ok}/{len(g)} seeds reached the target; greedy success "
              f"{np.mean([r['greedy_success'] for r in g]):.3f} mean; "
              f"{np.mean([r['steps_per_second'] for r in g]):.0f} steps/s")
    print(f"total {time.time() - t0:.0f}s")
    return rows


if __name__ == "__main__":
    main()
