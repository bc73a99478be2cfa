"""Batched rollout speed on the chapter-4 product (15 x 10 world, thesis task, finite semantics).

Measures environment steps per second on one core for:

- ``rollout``: the batched inverse-CDF sampler alone (uniform random policy, ``n`` episodes of
  at most ``horizon`` steps in lockstep), on the product composed with ``violation="stay"``
  (obstacles do not end episodes, so episodes run long) and ``"sink"``;
- ``actor-critic``: full ``ActorCritic.iterate()`` (sampling + policy and critic updates), with
  the thesis's 10 rollouts per iteration and with 100;
- ``q-learning``: ``QLearning.iterate()`` (epsilon-greedy, one Q update per step).

The goal (issue 4): >= 100,000 steps/s for batched rollouts on one core. Best of ``--repeat``.

Run: ``python benchmarks/bench_rollouts.py [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from ltlrl.envs import CHAPTER4_TASK, chapter4_world  # noqa: E402
from ltlrl.learners import ActorCritic, QLearning, TaskReward, rollout  # noqa: E402
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product import compose  # noqa: E402


def best_rate(fn, repeat: int) -> tuple[float, int]:
    best, steps = 0.0, 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        steps = fn()
        dt = time.perf_counter() - t0
        best = max(best, steps / dt)
    return best, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    automaton = translate(CHAPTER4_TASK, semantics="finite")
    mdp = chapter4_world().to_mdp()
    products = {v: compose(mdp, automaton, violation=v) for v in ("stay", "sink")}
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"numpy {np.__version__}")
    for v, p in products.items():
        print(f"product violation={v!r}: {p.n_states} states, {p.transitions.nnz} nonzeros")
    print(f"{'measurement':<58} {'steps/s':>12} {'steps':>9}")

    for v in ("stay", "sink"):
        p = products[v]
        term = p.accepting | p.rejecting | (p.violating if v == "sink" else False)
        uniform = np.full((p.n_states, p.n_actions), 1.0 / p.n_actions)
        for n in (10, 100, 1000):
            rng = np.random.default_rng(0)

            def run(n=n, p=p, term=term, uniform=uniform, rng=rng) -> int:
                return rollout(p, uniform, n=n, horizon=200, terminal=term, seed=rng).steps
            rate, steps = best_rate(run, args.repeat)
            print(f"{f'rollout violation={v!r}, n={n} episodes, horizon 200':<58} "
                  f"{rate:>12,.0f} {steps:>9}")

    p = products["stay"]
    reward = TaskReward(violation="penalty", penalty=-5.0)
    for m in (10, 100):
        ac = ActorCritic(p, reward, rollouts=m, horizon=100, seed=0)

        def run_ac(ac=ac) -> int:
            before = ac.steps
            for _ in range(20):
                ac.iterate()
            return ac.steps - before
        rate, steps = best_rate(run_ac, args.repeat)
        print(f"{f'actor-critic iterate(), m={m} rollouts, T=100 (20 iterations)':<58} "
              f"{rate:>12,.0f} {steps:>9}")
    ql = QLearning(p, reward, rollouts=10, horizon=100, seed=0)

    def run_q() -> int:
        before = ql.steps
        for _ in range(20):
            ql.iterate()
        return ql.steps - before
    rate, steps = best_rate(run_q, args.repeat)
    print(f"{'q-learning iterate(), 10 episodes in lockstep, T=100 (20 it.)':<58} "
          f"{rate:>12,.0f} {steps:>9}")


if __name__ == "__main__":
    main()
