"""Plug a custom labelling into a gymnasium environment with ``ProductEnv``.

    python examples/04_product_env.py [--episodes 2000]

FrozenLake (4 x 4, slippery) knows nothing about LTL.  A *labeller* -- any function from an
observation to a set of atom names -- says which atoms hold where: here ``key`` on one
frozen cell, ``goal`` on G and ``hole`` on the holes.  The task "get the key, then reach the
goal, never fall in a hole" is ``F(key & F goal) & G !hole``.

* ``LabelledMDP.from_gymnasium(env, labeller)`` reads the model from FrozenLake's ``P``,
  so ``max_satisfaction`` gives the exact Pmax and an optimal finite-memory policy;
* ``ProductEnv(env, automaton, labeller)`` runs the same automaton beside the environment:
  observations are ``(obs, q)``, the reward is the task reward.

Episodes are cut at ``HORIZON = 200`` steps, and the optimal FrozenLake policy is slow: some
of its runs would still succeed after step 200.  So the number an episode's success rate
estimates is the *step-bounded* Pmax, ``max_satisfaction(..., horizon=200)`` (0.8099), not
the unbounded Pmax (0.8235).  The script runs the bounded problem's optimal policy -- it
depends on the steps left, ``sat.time_policy[t]`` at step ``t`` -- in the ProductEnv; its
empirical success rate matches the bounded Pmax within the sampling error.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from ltlrl.ltl import translate
from ltlrl.product import LabelledMDP, ProductEnv, evaluate_policy, max_satisfaction

TASK = "F(key & F goal) & G !hole"
KEY_CELL = 2  # row 0, column 2 of the 4 x 4 map
HORIZON = 200  # steps per episode (gymnasium's TimeLimit)


def make_labeller(env: gym.Env):
    """Atoms of each FrozenLake observation, read from the map (S F H G letters)."""
    desc = env.unwrapped.desc.astype(str).ravel()

    def labeller(obs: int) -> frozenset[str]:
        atoms = set()
        if desc[obs] == "H":
            atoms.add("hole")
        if desc[obs] == "G":
            atoms.add("goal")
        if obs == KEY_CELL:
            atoms.add("key")
        return frozenset(atoms)

    return labeller


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    env = gym.make("FrozenLake-v1", is_slippery=True, max_episode_steps=HORIZON)
    labeller = make_labeller(env)
    automaton = translate(TASK, semantics="finite")

    # Exact: the labelled MDP from FrozenLake's own transition table, its product, Pmax --
    # unbounded, and within the episode's HORIZON steps (what an episode can reach).
    mdp = LabelledMDP.from_gymnasium(env, labeller)
    unbounded = max_satisfaction(mdp, automaton, semantics="finite")
    sat = max_satisfaction(mdp, automaton, semantics="finite", horizon=HORIZON)
    product = sat.product  # composed with this automaton: same q as in the ProductEnv
    slow = evaluate_policy(unbounded.product, unbounded.policy, horizon=HORIZON)
    print(f"task {TASK!r} on FrozenLake 4x4 (slippery), finite traces, product of "
          f"{product.n_states} states:")
    for name, value in [("Pmax, no step limit (unbounded)", unbounded.probability),
                        (f"Pmax within {HORIZON} steps (bounded: the episode's)",
                         sat.probability),
                        (f"the unbounded-optimal policy within {HORIZON} steps",
                         slow[product.initial])]:
        print(f"  {name:<50} = {value:.4f}")

    # Sampled: the bounded problem's optimal (time-dependent) policy run in the ProductEnv.
    penv = ProductEnv(env, automaton, labeller, semantics="finite", accept_reward=1.0)
    rng = np.random.default_rng(args.seed)
    successes = 0
    for episode in range(args.episodes):
        (obs, q), info = penv.reset(seed=int(rng.integers(2**31)))
        t = 0  # actions taken so far; the TimeLimit truncates after HORIZON of them
        while True:
            z = product.index(obs, q)
            action = int(sat.time_policy[t, z])
            (obs, q), reward, terminated, truncated, info = penv.step(action)
            t += 1
            if terminated or truncated:
                successes += int(reward > 0)
                break
    rate = successes / args.episodes
    se = np.sqrt(sat.probability * (1 - sat.probability) / args.episodes)
    print(f"bounded optimal policy in ProductEnv: {successes}/{args.episodes} episodes "
          f"satisfied the task within {HORIZON} steps = {rate:.4f} (bounded Pmax "
          f"{sat.probability:.4f} +- {2 * se:.4f} at 2 sigma)")
    return {"pmax": unbounded.probability, "pmax_bounded": sat.probability,
            "horizon": HORIZON, "success_rate": rate, "episodes": args.episodes}


if __name__ == "__main__":
    main()
