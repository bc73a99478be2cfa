"""Chapter 4: how the batched critic update of the actor-critic changes the shaped runs.

``ltlrl.learners.ActorCritic`` processes the ``m`` rollouts of an iteration as one batch; with
``critic_update="mean"`` it moves a state visited ``k`` times by ``beta * mean(delta)``. The
thesis's step 4 (Sec. 4.4) applies ``V(z_t) += beta * delta_t`` once per sample; done in a
batch with the TD targets of the batch, ``k`` sequential steps towards the same target move the value by
``(1 - (1 - beta) ** k) * mean(delta)`` ("sequential": the exact result of ``k`` steps towards
a common target, stable for every ``k`` since the factor stays below 1).

This script trains the shaped actor-critic (Eq. 4.33 critic from the automatic decomposition)
on the chapter-4 world, 20 seeds (the seeds of ``ltlrl compare``), 200 iterations of 10
episodes, in both reward settings, with both updates (``ActorCritic(critic_update=...)``), and
prints the final success probability statistics. Run by hand:
``python benchmarks/bench_chapter4_critic_update.py`` (about 1-3 minutes on 2 cores). The
wider search that chose the defaults is ``benchmarks/bench_chapter4_penalty.py``.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from ltlrl.experiments.comparison import AC_HYPERPARAMETERS, build_task, thesis_critic
from ltlrl.learners import ActorCritic, TaskReward, reachability_probability

ROWS = (("mean, beta=0.5, alpha=10 (former defaults)",
         {"critic_update": "mean", "beta": 0.5, "alpha": 10.0}),
        ("sequential, beta=0.1, alpha=10", {"critic_update": "sequential", "beta": 0.1,
                                            "alpha": 10.0}),
        ("sequential, beta=0.05, alpha=3 (defaults)", {}))


def main(runs: int = 20, iterations: int = 200) -> dict:
    out = {}
    for violation in ("terminate", "penalty"):
        setup = build_task(violation=violation)
        p = setup.product
        reward = TaskReward(violation=violation, penalty=-5.0 if violation == "penalty" else 0.0)
        seeds = np.random.SeedSequence(0).spawn(runs)
        fail = p.rejecting | p.violating
        for name, change in ROWS:
            hyper = {**AC_HYPERPARAMETERS, **change}
            init = thesis_critic(p, hyper["gamma"])
            probs, firsts, t0 = [], [], time.perf_counter()
            for s in seeds:
                agent = ActorCritic(p, reward, critic_init=init, seed=np.random.default_rng(s),
                                    **hyper)
                h = agent.train(iterations, progress=False)
                probs.append(float(reachability_probability(p, h.policy, p.accepting,
                                                            avoid=fail)[p.initial]))
                firsts.append(h.first_success)
            probs = np.array(probs)
            hit = [f for f in firsts if f is not None]
            row = {"mean": float(probs.mean()), "min": float(probs.min()),
                   "runs_reaching_90pct_pmax": int(np.sum(probs >= 0.9 * setup.pmax)),
                   "runs_with_a_success": len(hit),
                   "median_first_success": float(np.median(hit)) if hit else None,
                   "seconds": time.perf_counter() - t0}
            out[f"{violation} | {name}"] = row
            print(f"{violation:<9} {name:<44} P mean {row['mean']:.3f} min {row['min']:.3f} "
                  f">=90% Pmax {row['runs_reaching_90pct_pmax']}/{runs}  first success median "
                  f"{row['median_first_success']} ({row['runs_with_a_success']} runs)  "
                  f"{row['seconds']:.0f}s", flush=True)
    return out


if __name__ == "__main__":
    res = main(*(int(x) for x in sys.argv[1:3]))
    print(json.dumps(res, indent=1))
