"""Chapter 4, thesis reward setting: which principled change makes the shaped runs converge?

Trains the shaped actor-critic (Eq. 4.33 critic from the automatic decomposition) on the
chapter-4 world with the thesis's soft obstacles (product ``violation="stay"``,
``TaskReward(violation="penalty", penalty=-5)``) or, with ``--setting terminate``, with
terminating violations, 2,000 episodes per run, for each candidate of :data:`CANDIDATES` (in
the order they were tried; the chosen one, now the ``ActorCritic`` default, is
``"seq beta0.05 alpha3"``) over ``runs`` seeds of ``SeedSequence(seed).spawn(runs)`` (seed 0:
the seeds of ``ltlrl compare``, used to choose; seeds 1000 and 2000: fresh sets to confirm),
and prints per candidate the number of runs whose final policy reaches 90% of Pmax, the
mean / min exact success probability, how many runs ended below 90% avoiding everything
(violation rate < 0.2 over the last 10 iterations) or crossing obstacles, and the median
first success. Results of the 2026-12-13 runs: ``docs/chapter4/tuning.json``.

Run by hand::

    python benchmarks/bench_chapter4_penalty.py [--seed 0] [--runs 20] [--setting penalty]
        [--only NAME ...] [--out FILE.json]

A candidate is a dict: actor-critic keyword arguments (``alpha``, ``beta``, ``gamma``,
``horizon``, ``rollouts``, ``critic_update``), and optionally ``violating_init`` (the
initial critic value of the violating product copies: ``"eq433"`` (default, Eq. 4.33's value
of the cell) or a number). The iterations are ``2000 // rollouts`` (2,000 episodes).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ltlrl.experiments.comparison import build_task, thesis_critic
from ltlrl.learners import ActorCritic, TaskReward, reachability_probability

EPISODES = 2000
BASE = {"gamma": 0.95, "alpha": 10.0, "beta": 0.5, "rollouts": 10, "horizon": 100}
SEQ = {**BASE, "beta": 0.1, "critic_update": "sequential"}
CANDIDATES: dict[str, dict] = {
    "mean beta0.5 (old default)": {**BASE, "critic_update": "mean"},
    "seq beta0.1": SEQ,
    "seq beta0.05": {**SEQ, "beta": 0.05},
    "seq beta0.2": {**SEQ, "beta": 0.2},
    "seq beta0.1 T200": {**SEQ, "horizon": 200},
    "seq beta0.1 alpha5": {**SEQ, "alpha": 5.0},
    "seq beta0.1 alpha20": {**SEQ, "alpha": 20.0},
    "seq beta0.1 gamma0.99": {**SEQ, "gamma": 0.99},
    "seq beta0.1 gamma0.9": {**SEQ, "gamma": 0.9},
    "seq beta0.1 m5": {**SEQ, "rollouts": 5},
    "seq beta0.1 m20": {**SEQ, "rollouts": 20},
    "seq beta0.1 viol-init -5": {**SEQ, "violating_init": -5.0},
    "seq beta0.02": {**SEQ, "beta": 0.02},
    "seq beta0.03": {**SEQ, "beta": 0.03},
    "seq beta0.05 m5": {**SEQ, "beta": 0.05, "rollouts": 5},
    "seq beta0.05 gamma0.9": {**SEQ, "beta": 0.05, "gamma": 0.9},
    "seq beta0.05 alpha20": {**SEQ, "beta": 0.05, "alpha": 20.0},
    "mean beta0.05": {**SEQ, "beta": 0.05, "critic_update": "mean"},
    "seq beta0.05 T200": {**SEQ, "beta": 0.05, "horizon": 200},
    "seq beta0.05 alpha5": {**SEQ, "beta": 0.05, "alpha": 5.0},
    "seq beta0.03 alpha5": {**SEQ, "beta": 0.03, "alpha": 5.0},
    "seq beta0.05 alpha3": {**SEQ, "beta": 0.05, "alpha": 3.0},
    "seq beta0.05 alpha5 gamma0.9": {**SEQ, "beta": 0.05, "alpha": 5.0, "gamma": 0.9},
    "seq beta0.05 alpha2": {**SEQ, "beta": 0.05, "alpha": 2.0},
    "seq beta0.1 alpha3": {**SEQ, "beta": 0.1, "alpha": 3.0},
}

_TASKS: dict[str, tuple] = {}


def _task(setting: str):
    if setting not in _TASKS:
        setup = build_task(violation=setting)
        reward = TaskReward(violation=setting, penalty=-5.0 if setting == "penalty" else 0.0)
        _TASKS[setting] = (setup, reward)
    return _TASKS[setting]


def run_one(setting: str, cand: dict, seed) -> dict:
    setup, reward = _task(setting)
    p = setup.product
    cand = dict(cand)
    vinit = cand.pop("violating_init", "eq433")
    init = thesis_critic(p, cand["gamma"])
    if vinit != "eq433":
        init = init.copy()
        init[np.asarray(p.violating) & ~np.asarray(p.accepting)] = float(vinit)
    iterations = EPISODES // cand["rollouts"]
    t0 = time.perf_counter()
    agent = ActorCritic(p, reward, critic_init=init, seed=np.random.default_rng(seed), **cand)
    h = agent.train(iterations, progress=False)
    fail = p.rejecting | p.violating
    prob = float(reachability_probability(p, h.policy, p.accepting, avoid=fail)[p.initial])
    return {"p": prob, "first": h.first_success, "viol_last": float(h.violation_rate[-10:].mean()),
            "succ_last": float(h.success_rate[-10:].mean()), "seconds": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--setting", default="penalty", choices=["penalty", "terminate"])
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out")
    args = ap.parse_args()
    names = args.only or list(CANDIDATES)
    setup, _ = _task(args.setting)
    pmax = setup.pmax
    seeds = np.random.SeedSequence(args.seed).spawn(args.runs)
    out = {}
    with ProcessPoolExecutor(args.workers) as ex:
        futs = {n: [ex.submit(run_one, args.setting, CANDIDATES[n], s) for s in seeds]
                for n in names}
        for n in names:
            rs = [f.result() for f in futs[n]]
            p = np.array([r["p"] for r in rs])
            fs = [r["first"] for r in rs if r["first"] is not None]
            stuck_avoid = sum(1 for r in rs if r["p"] < 0.9 * pmax and r["viol_last"] < 0.2)
            stuck_cross = sum(1 for r in rs if r["p"] < 0.9 * pmax and r["viol_last"] >= 0.2)
            row = {"runs_reaching_90pct_pmax": int(np.sum(p >= 0.9 * pmax)),
                   "mean": float(p.mean()), "min": float(p.min()),
                   "runs_with_a_success": len(fs),
                   "median_first_success": float(np.median(fs)) if fs else None,
                   "stuck_avoiding": stuck_avoid, "stuck_crossing": stuck_cross,
                   "p": [float(x) for x in p],
                   "seconds_per_run": float(np.mean([r["seconds"] for r in rs]))}
            out[n] = row
            print(f"{args.setting} seed={args.seed} {n:<28} "
                  f">=90% {row['runs_reaching_90pct_pmax']:>2}/{args.runs} "
                  f"mean {row['mean']:.3f} min {row['min']:.3f} success-runs {len(fs):>2} "
                  f"first {row['median_first_success']} "
                  f"stuck avoid/cross {stuck_avoid}/{stuck_cross} "
                  f"{row['seconds_per_run']:.1f}s/run", flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"setting": args.setting, "seed": args.seed, "runs": args.runs, "pmax": pmax,
                       "candidates": CANDIDATES, "results": out}, fh, indent=1)


if __name__ == "__main__":
    main()
