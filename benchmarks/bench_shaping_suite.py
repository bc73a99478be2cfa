"""Shaped learning on the generated suite (issue 10): defaults of ``ltlrl compare`` on maps and
tasks they were not tuned on.

For every instance of :mod:`ltlrl.experiments.suite` (tuning seeds 0-39, held-out seeds
1000-1039; finite semantics, violations terminate, +10 on acceptance) it runs the variants
``shaped``, ``unshaped`` and ``q-learning`` of the ``"ltlrl"`` preset (and optionally
``thesis``) with ``runs`` seeds each and 2,000 episodes per run for maps up to 20 x 20, and
``2,000 * (side / 20)`` episodes above (the budget rule), and reports per instance the exact
final success probability within the derived horizon against the step-bounded Pmax, the
episodes until the exact success probability first reached 90% of it, and the greedy policy
of the initial heuristic alone (what the learning adds to the heuristic).

Usage::

    python benchmarks/bench_shaping_suite.py --seeds held-out --runs 5 --out benchmarks/suite
    python benchmarks/bench_shaping_suite.py --seeds tune --runs 3 --variants shaped

Writes ``OUT/suite_<seeds>.json`` and prints the table; ``--workers`` processes (default 2).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _budget(inst) -> int:
    """Iterations of 10 episodes: 200 up to 20 x 20, then proportional to the longer side."""
    side = max(inst.width, inst.height)
    return 200 if side <= 20 else int(math.ceil(200 * side / 20))


def _heuristic_alone(product, accept, hyper_gamma, horizon) -> float:
    """Bounded success of the greedy policy of the initial action values (no learning)."""
    import scipy.sparse as sp

    from ltlrl.learners.compare import _product_arrays, bounded_success_probability
    from ltlrl.shaping import critic_init

    v = critic_init(product, gamma=hyper_gamma, method="risk") * accept
    acc = np.asarray(product.accepting)
    fail = np.asarray(product.rejecting) | np.asarray(product.violating)
    after = np.where(acc, accept, 0.0) + hyper_gamma * np.where(acc | fail, 0.0, v)
    q = np.asarray(sp.csr_matrix(product.transitions) @ after).reshape(product.n_states,
                                                                       product.n_actions)
    pi = np.zeros_like(q)
    pi[np.arange(q.shape[0]), q.argmax(axis=1)] = 1.0
    return bounded_success_probability(_product_arrays(product), pi, horizon)


def run_instance(seed: int, variants: list[str], runs: int) -> dict:
    from ltlrl.experiments.comparison import run_comparison
    from ltlrl.experiments.suite import make_instance

    t0 = time.perf_counter()
    inst = make_instance(seed)
    iters = _budget(inst)
    run = run_comparison(inst.grid, inst.spec, runs=runs, iterations=iters, seed=seed,
                         out=None, variants=variants, progress=False, executor="serial",
                         slip=inst.grid.slip)
    res = run.result
    ref = res.reference
    gamma = float(res.variants[variants[0]].description["hyperparameters"].get("gamma", 0.95))
    out = {"instance": inst.describe(), "pmax": res.pmax, "pmax_bounded": res.pmax_bounded,
           "horizon": res.horizon, "iterations": iters, "episodes": iters * 10,
           "heuristic_alone": _heuristic_alone(run.setup.product, 10.0, gamma, res.horizon),
           "variants": {}, "seconds": time.perf_counter() - t0}
    for name, v in res.variants.items():
        p = v.final_bounded_success_probability
        out["variants"][name] = {
            "final": [float(x) for x in p], "ratio": [float(x / ref) for x in p],
            "episodes_to_90": v.episodes_to_reach(0.9 * ref),
            "seconds": [float(x) for x in v.seconds],
            "hyperparameters": v.description["hyperparameters"]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="held-out", help="'tune', 'held-out' or a:b")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--variants", nargs="+", default=["shaped", "unshaped", "q-learning"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="benchmarks/suite")
    args = ap.parse_args(argv)
    from ltlrl.experiments.suite import HELD_OUT_SEEDS, TUNE_SEEDS

    if args.seeds == "tune":
        seeds = list(TUNE_SEEDS)
    elif args.seeds == "held-out":
        seeds = list(HELD_OUT_SEEDS)
    else:
        lo, hi = (int(x) for x in args.seeds.split(":"))
        seeds = list(range(lo, hi))
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(args.workers) as ex:
        futs = [ex.submit(run_instance, s, args.variants, args.runs) for s in seeds]
        for f in futs:
            r = f.result()
            rows.append(r)
            inst = r["instance"]
            cells = " ".join(f"{n}:{sum(x >= 0.9 for x in v['ratio'])}/{len(v['ratio'])}"
                             f"(min {min(v['ratio']):.2f})" for n, v in r["variants"].items())
            print(f"{inst['name']:<36} Pmax_T={r['pmax_bounded']:.3f} T={r['horizon']:<4} "
                  f"heur={r['heuristic_alone'] / r['pmax_bounded']:.2f} {cells} "
                  f"{r['seconds']:.0f}s", flush=True)
    wall = time.perf_counter() - t0
    summary = {}
    for n in args.variants:
        for label, keep in (("<=20", lambda r: max(r["instance"]["width"],
                                                    r["instance"]["height"]) <= 20),
                            (">20", lambda r: max(r["instance"]["width"],
                                                  r["instance"]["height"]) > 20)):
            sel = [r for r in rows if keep(r)]
            ratios = [x for r in sel for x in r["variants"][n]["ratio"]]
            eps = [e for r in sel for e in r["variants"][n]["episodes_to_90"] if e is not None]
            if ratios:
                summary[f"{n} {label}"] = {
                    "pairs": len(ratios), "reach_90": float(np.mean(np.array(ratios) >= 0.9)),
                    "worst_ratio": float(min(ratios)),
                    "median_episodes_to_90": float(np.median(eps)) if eps else None}
    for k, v in summary.items():
        print(f"{k:<22} {v}")
    print(f"wall time {wall:.0f} s on {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"suite_{args.seeds.replace(':', '-')}.json"
    path.write_text(json.dumps({"seeds": args.seeds, "runs": args.runs, "rows": rows,
                                "summary": summary, "wall_seconds": wall,
                                "machine": platform.platform(),
                                "date": time.strftime("%Y-%m-%d")}, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
