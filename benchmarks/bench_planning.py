"""Exact planning speed: ltlrl's translate + compose + max_satisfaction beside Storm.

Grid worlds 15x10 (the chapter-4 world), 50x50, 100x100 and 200x200 (slip 0.1), two tasks:

- the thesis task ``(F(r1 & F r3) | F(r2 & F r3)) & G !o`` read with finite semantics (the
  episode stops when it is satisfied); Storm checks its co-safe rewrite
  ``(!o U (r1 & !o & (!o U (r3 & !o)))) | (!o U (r2 & !o & (!o U (r3 & !o))))``, which has
  the same maximal probability;
- the Büchi task ``G F r1 & G F r3`` (infinite words, both tools).

Times: ltlrl = translate + compose + max_satisfaction (solve); Storm = build (the stormpy
sparse MDP from the same arrays) + check (``Pmax=? [...]``, topological value iteration,
absolute precision 1e-12; Storm builds its own automaton and product inside the check). Best
of ``--repeat`` runs, the two tools interleaved; ``ratio`` = ltlrl / Storm wall-clock time,
``cpu r`` the same for process CPU time (less sensitive to a loaded machine). Peak memory of
ltlrl with tracemalloc (a separate run). Both probabilities are printed; they must agree to 1e-6.

Run: ``python benchmarks/bench_planning.py [--sizes 15 50 100 200] [--repeat 3]
[--json out.json]``. Needs stormpy and spot.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import tracemalloc

import numpy as np

from ltlrl.envs import chapter4_world
from ltlrl.envs.gridworld import GridWorld
from ltlrl.ltl import translate
from ltlrl.product import compose
from ltlrl.product.satisfaction import solve_product
from ltlrl.product.storm import storm_pmax, to_stormpy

THESIS = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"
THESIS_COSAFE = ("(!o U (r1 & !o & (!o U (r3 & !o)))) | "
                 "(!o U (r2 & !o & (!o U (r3 & !o))))")
BUCHI = "G F r1 & G F r3"

TASKS = [
    # name, our spec, our semantics, Storm formula
    ("thesis task, finite", THESIS, "finite", THESIS_COSAFE),
    ("G F r1 & G F r3", BUCHI, "infinite", BUCHI),
]


def scaled_world(n: int, slip: float = 0.1) -> GridWorld:
    """An n x n version of the chapter-4 layout: start top-left; a wall of obstacles ``o`` at
    a quarter of the height with a gap, ``r1`` on the left and ``r2`` on the right below it;
    a second wall at three quarters with a gap; ``r3`` in the bottom-right corner."""
    if n == 15:
        return chapter4_world(slip=slip)
    return GridWorld(n, n, labels=scaled_labels(n), start=(0, 0), slip=slip)


def scaled_labels(n: int, regions: tuple[str, str, str] = ("r1", "r2", "r3")
                  ) -> dict[tuple[int, int], set[str]]:
    """The cell labels of :func:`scaled_world` (``n != 15``), its three regions named
    ``regions``."""
    r1, r2, r3 = regions
    k = max(2, n // 10)
    labels = {}
    for x in range(n):
        if not n // 3 <= x < n // 3 + k:
            labels[(x, n // 4)] = {"o"}
        if not 2 * n // 3 <= x < 2 * n // 3 + k:
            labels[(x, 3 * n // 4)] = {"o"}
    for dx in range(k):
        for dy in range(k):
            labels[(1 + dx, n // 2 + dy)] = {r1}
            labels[(n - 2 - k + dx, n // 2 + dy)] = {r2}
            labels[(n - 1 - dx, n - 1 - dy)] = {r3}
    return labels


def run_ours(mdp, spec, semantics):
    c0, t0 = time.process_time(), time.perf_counter()
    aut = translate(spec, semantics=semantics)
    t1 = time.perf_counter()
    prod = compose(mdp, aut)
    t2 = time.perf_counter()
    sat = solve_product(prod, semantics=semantics)
    t3, c3 = time.perf_counter(), time.process_time()
    return sat, {"translate": t1 - t0, "compose": t2 - t1, "solve": t3 - t2, "total": t3 - t0,
                 "cpu": c3 - c0}


def run_storm(mdp, formula):
    c0, t0 = time.process_time(), time.perf_counter()
    model = to_stormpy(mdp)
    t1 = time.perf_counter()
    p = storm_pmax(model, formula)
    t2, c2 = time.perf_counter(), time.process_time()
    return p, {"build": t1 - t0, "check": t2 - t1, "total": t2 - t0, "cpu": c2 - c0}


def peak_memory(mdp, spec, semantics) -> float:
    tracemalloc.start()
    tracemalloc.reset_peak()
    run_ours(mdp, spec, semantics)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[15, 50, 100, 200],
                        help="grid sizes n (n x n; 15 = the 15 x 10 chapter-4 world)")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args(argv)

    rows = []
    print(f"{'world':>8} {'task':<20} {'product':>9} {'ltlrl s':>8} {'(tr/co/so)':>20} "
          f"{'Storm s':>8} {'(bu/ch)':>14} {'ratio':>6} {'cpu r':>6} {'MiB':>6}  "
          "Pmax ours / Storm")
    for n in args.sizes:
        grid = scaled_world(n)
        mdp = grid.to_mdp()
        name = f"{grid.width}x{grid.height}"
        for task, spec, semantics, storm_f in TASKS:
            best_ours = best_storm = None
            for _ in range(args.repeat):
                sat, t_ours = run_ours(mdp, spec, semantics)
                p_storm, t_storm = run_storm(mdp, storm_f)
                if best_ours is None or t_ours["total"] < best_ours["total"]:
                    best_ours = t_ours
                if best_storm is None or t_storm["total"] < best_storm["total"]:
                    best_storm = t_storm
            mem = peak_memory(mdp, spec, semantics)
            ratio = best_ours["total"] / best_storm["total"]
            cpu_ratio = best_ours["cpu"] / max(best_storm["cpu"], 1e-9)
            agree = abs(sat.probability - p_storm) <= 1e-6
            row = {"world": name, "task": task, "semantics": semantics,
                   "mdp_states": mdp.n_states, "product_states": sat.product.n_states,
                   "product_nonzeros": int(sat.product.transitions.nnz),
                   "ltlrl": best_ours, "storm": best_storm, "ratio": ratio,
                   "cpu_ratio": cpu_ratio,
                   "peak_mib": mem, "pmax": sat.probability, "pmax_storm": p_storm,
                   "agree": bool(agree)}
            rows.append(row)
            parts = "/".join(f"{best_ours[k]:.3f}" for k in ("translate", "compose", "solve"))
            sparts = "/".join(f"{best_storm[k]:.3f}" for k in ("build", "check"))
            print(f"{name:>8} {task:<20} {sat.product.n_states:>9} {best_ours['total']:>8.3f} "
                  f"{parts:>20} {best_storm['total']:>8.3f} {sparts:>14} {ratio:>6.2f} "
                  f"{cpu_ratio:>6.2f} "
                  f"{mem:>6.1f}  {sat.probability:.10f} / {p_storm:.10f}"
                  f"{'' if agree else '  DISAGREE'}", flush=True)
    if args.json:
        meta = {"machine": platform.platform(), "processor": platform.processor(),
                "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                "numpy": np.__version__}
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"meta": meta, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
