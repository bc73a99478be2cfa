"""MaxEnt IRL seconds per gradient step at several discounts: the soft-VI inner solver by
sweeps (``method="sweeps"``, what ``maxent_irl`` used before) against soft policy iteration
(Newton, ``method="auto"``, the default from ``gamma >= NEWTON_MIN_GAMMA``).

Same problems as ``bench_irl.py`` part 3 (``grid_problem``: slippery grids, one-hot state
features, 100 demonstrations of length 30), warm-started soft VI (the default), ``--steps``
gradient steps after one warm-up step; prints ms per step and the inner iterations per step
(sweeps, or linear solves plus any finishing sweeps).

Run: ``python benchmarks/bench_soft_vi.py [--sizes 15 50 100] [--gammas 0.9 0.95 0.99]
[--steps 5] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from ltlrl import irl
from ltlrl.learners import dp

from bench_irl import _count_sweeps, grid_problem


def per_step(mdp, F, demos, gamma: float, steps: int) -> tuple[float, float]:
    irl.maxent_irl(mdp, F, demos, gamma=gamma, max_iter=1, tol=1e-12, seed=0, progress=False)
    counts, restore = _count_sweeps()
    try:
        t0 = time.perf_counter()
        irl.maxent_irl(mdp, F, demos, gamma=gamma, max_iter=steps, tol=1e-12, seed=0,
                       progress=False)
        wall = time.perf_counter() - t0
    finally:
        restore()
    return wall / steps, float(np.mean(counts))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 50, 100])
    parser.add_argument("--gammas", type=float, nargs="+", default=[0.9, 0.95, 0.99])
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    rows = []
    default = dp.NEWTON_MIN_GAMMA
    print(f"{'grid':>8} {'gamma':>6} {'sweeps ms/step':>15} {'(iters)':>8} "
          f"{'newton ms/step':>15} {'(iters)':>8} {'speed-up':>8}", flush=True)
    for size in args.sizes:
        mdp, F, demos, _ = grid_problem(size)
        for gamma in args.gammas:
            dp.NEWTON_MIN_GAMMA = 2.0          # never: sweeps
            try:
                t_sw, it_sw = per_step(mdp, F, demos, gamma, args.steps)
            finally:
                dp.NEWTON_MIN_GAMMA = default
            t_nw, it_nw = per_step(mdp, F, demos, gamma, args.steps)
            rows.append({"grid": size, "gamma": gamma, "sweeps_s_per_step": t_sw,
                         "sweeps_iters": it_sw, "newton_s_per_step": t_nw,
                         "newton_iters": it_nw})
            print(f"{size:>5}x{size:<3} {gamma:>6} {1e3 * t_sw:>15.1f} {it_sw:>8.0f} "
                  f"{1e3 * t_nw:>15.1f} {it_nw:>8.1f} {t_sw / t_nw:>8.1f}", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"load": os.getloadavg(),
                       "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                       "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
