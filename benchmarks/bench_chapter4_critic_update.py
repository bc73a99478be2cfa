"""Chapter 4: how the batched critic update of the actor-critic changes the shaped runs.

``ltlrl.learners.ActorCritic`` processes the ``m`` rollouts of an iteration as one batch and
moves a state visited ``k`` times by ``beta * mean(delta)`` ("mean"). The thesis's step 4
(Sec. 4.4) applies ``V(z_t) += beta * delta_t`` once per sample; done in a batch with the TD
targets of the batch, ``k`` sequential steps towards the same target move the value by
``(1 - (1 - beta) ** k) * mean(delta)`` ("sequential": the exact result of ``k`` steps towards
a common target, stable for every ``k`` since the factor stays below 1).

This script trains the shaped actor-critic (Eq. 4.33 critic from the automatic decomposition)
on the chapter-4 world, 20 seeds (the seeds of ``ltlrl compare``), 200 iterations of 10
episodes, in both reward settings, with both updates, and prints the final success
probability statistics. Run by hand: ``python benchmarks/bench_chapter4_critic_update.py``
(about 2-4 minutes on 2 cores). The sequential variant below subclasses ActorCritic and
re-implements its iteration with only the critic line changed.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from ltlrl.experiments.comparison import AC_HYPERPARAMETERS, build_task, thesis_critic
from ltlrl.learners import ActorCritic, TaskReward, reachability_probability
from ltlrl.learners._task import episode_stats
from ltlrl.learners.sampling import _run, start_states


class SequentialCriticActorCritic(ActorCritic):
    """ActorCritic with the per-sample (thesis step 4) critic update, batched exactly."""

    def iterate(self):
        task, g = self.task, self.gamma
        S, A = task.model.n_states, task.model.n_actions
        pi = self.policy
        starts = start_states(task.model, None, self.rollouts, self.rng)
        ro = _run(task.sampler, np.cumsum(pi, axis=1), starts, self.horizon, task.terminal,
                  self.rng)
        act = ro.active
        z, a, z1 = ro.states[:, :-1][act], ro.actions[act], ro.states[:, 1:][act]
        r = task.step_rewards(z, a, z1)
        live1 = ~task.terminal[z1]
        shaped = r + g * self.potential[z1] * live1 - self.potential[z]
        delta = shaped + g * self.value[z1] * live1 - self.value[z]
        sum_delta = np.bincount(z, weights=delta, minlength=S)
        grad = np.bincount(z * A + a, weights=delta, minlength=S * A).reshape(S, A)
        grad -= pi * sum_delta[:, None]
        self.theta += (self.alpha / self.rollouts) * grad
        visits = np.bincount(z, minlength=S)
        seen = visits > 0
        step = 1.0 - (1.0 - self.beta) ** visits[seen]          # the only changed line
        self.value[seen] += step * sum_delta[seen] / visits[seen]
        self.steps += ro.steps
        rec = episode_stats(task, ro, r, g)
        self._records.append(rec)
        return rec


def main(runs: int = 20, iterations: int = 200) -> dict:
    out = {}
    for violation in ("terminate", "penalty"):
        setup = build_task(violation=violation)
        p = setup.product
        reward = TaskReward(violation=violation, penalty=-5.0 if violation == "penalty" else 0.0)
        seeds = np.random.SeedSequence(0).spawn(runs)
        fail = p.rejecting | p.violating
        for name, cls, beta in (("mean, beta=0.5 (ActorCritic default)", ActorCritic, 0.5),
                                ("sequential, beta=0.1", SequentialCriticActorCritic, 0.1)):
            hyper = {**AC_HYPERPARAMETERS, "beta": beta}
            init = thesis_critic(p, hyper["gamma"])
            probs, firsts, t0 = [], [], time.perf_counter()
            for s in seeds:
                agent = cls(p, reward, critic_init=init, seed=np.random.default_rng(s), **hyper)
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
            print(f"{violation:<9} {name:<38} P mean {row['mean']:.3f} min {row['min']:.3f} "
                  f">=90% Pmax {row['runs_reaching_90pct_pmax']}/{runs}  first success median "
                  f"{row['median_first_success']} ({row['runs_with_a_success']} runs)  "
                  f"{row['seconds']:.0f}s", flush=True)
    return out


if __name__ == "__main__":
    res = main(*(int(x) for x in sys.argv[1:3]))
    print(json.dumps(res, indent=1))
