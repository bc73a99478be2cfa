"""``compose`` (the product construction) on the numpy path and with the compiled kernels.

Maps and tasks of ``bench_planning_families.py``. Per cell: one warm-up call of each path (so
the JIT compile is excluded), then ``--repeat`` rounds that run the two paths one after the
other; printed are the best wall time and the best CPU time (``time.thread_time``) of each
path, their ratios and the 1-minute load. Every compiled product is checked to equal the
numpy one (states, CSR arrays, masks).

``--compile`` instead measures the one-off cost of the compiled path in this process: numba's
import and the first call of each kernel set (full search, frontier search); run it once with
an empty ``NUMBA_CACHE_DIR`` (compile) and once more (cache load).

Run: ``python benchmarks/bench_compose_compiled.py [--sizes 100 200] [--families rooms open5
maze scaled] [--tasks reach thesis] [--repeat 5]`` or ``... --compile``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from bench_planning_families import FAMILIES, TASKS

from ltlrl import _compiled
from ltlrl.ltl import translate
from ltlrl.product import compose

compose_module = sys.modules["ltlrl.product.compose"]


def same(a, b) -> bool:
    if a.n_states != b.n_states:
        return False
    arrays = ("mdp_state", "automaton_state", "accepting", "rejecting", "violating",
              "_sorted_keys", "_sorted_ids")
    if not all(np.array_equal(getattr(a, k), getattr(b, k)) for k in arrays):
        return False
    P, R = a.transitions, b.transitions
    return all(getattr(P, k).dtype == getattr(R, k).dtype
               and np.array_equal(getattr(P, k), getattr(R, k))
               for k in ("indptr", "indices", "data"))


def one_off() -> None:
    mdp = FAMILIES["rooms"](100, 0).to_mdp()
    aut = translate(TASKS["reach"][0], semantics="finite")
    _compiled._STATE["ok"] = False
    compose(mdp, aut)
    _compiled._STATE["ok"] = True
    t0 = time.perf_counter()
    import numba  # noqa: F401

    t_import = time.perf_counter() - t0
    out = {}
    for method, limit in (("full", compose_module.FULL_PRODUCT_LIMIT), ("frontier", 0)):
        compose_module.FULL_PRODUCT_LIMIT = limit
        t0 = time.perf_counter()
        compose(mdp, aut)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        compose(mdp, aut)
        out[method] = (first, time.perf_counter() - t0)
    print(f"numba import {t_import:.3f} s; " + "; ".join(
        f"{m}: first call {f:.3f} s, second {s * 1e3:.1f} ms" for m, (f, s) in out.items())
        + f"  (NUMBA_CACHE_DIR={os.environ.get('NUMBA_CACHE_DIR', '')!r}, load "
        f"{os.getloadavg()[0]:.2f})")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 200])
    parser.add_argument("--families", nargs="+", default=["rooms", "open5", "maze", "scaled"])
    parser.add_argument("--tasks", nargs="+", default=["reach", "thesis"])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args(argv)
    if not _compiled.available():
        raise SystemExit("numba is not available (or LTLRL_NO_NUMBA is set)")
    if args.compile:
        one_off()
        return
    print(f"{'map':>11} {'task':<7} {'states':>7} {'numpy ms':>9} {'numba ms':>9} {'x':>5} "
          f"{'cpu np':>7} {'cpu nb':>7} {'x':>5}  load", flush=True)
    for n in args.sizes:
        for fam in args.families:
            mdp = FAMILIES[fam](n, 0).to_mdp()
            for task in args.tasks:
                aut = translate(TASKS[task][0], semantics=TASKS[task][1])
                wall = {False: [], True: []}
                cpu = {False: [], True: []}
                prods = {}
                for mode in (False, True):
                    _compiled._STATE["ok"] = mode
                    prods[mode] = compose(mdp, aut)
                assert same(prods[False], prods[True]), (fam, n, task)
                for _ in range(args.repeat):
                    for mode in (False, True):
                        _compiled._STATE["ok"] = mode
                        c0, t0 = time.thread_time(), time.perf_counter()
                        compose(mdp, aut)
                        wall[mode].append(time.perf_counter() - t0)
                        cpu[mode].append(time.thread_time() - c0)
                w = {m: min(v) * 1e3 for m, v in wall.items()}
                c = {m: min(v) * 1e3 for m, v in cpu.items()}
                print(f"{fam + ' ' + str(n):>11} {task:<7} {prods[True].n_states:>7} "
                      f"{w[False]:>9.2f} {w[True]:>9.2f} {w[False] / w[True]:>5.1f} "
                      f"{c[False]:>7.2f} {c[True]:>7.2f} {c[False] / c[True]:>5.1f}  "
                      f"{os.getloadavg()[0]:.2f}", flush=True)
    _compiled._STATE["ok"] = True


if __name__ == "__main__":
    main()
