"""The graph searches of ``ltlrl.product.graph`` on the numpy path and as compiled kernels.

Each cell (a map family of ``bench_planning_families.py`` and a task, or a PRISM model of
``bench_prism_models.py``) is solved once (translate + compose + ``solve_product``) with
every call to the graph functions recorded (its arguments copied); each recorded call is then
replayed on the numpy path (``ltlrl._compiled._STATE["ok"] = False``) and on the compiled one,
best of ``--repeat`` runs each after one untimed call (JIT compile excluded), and the two
results are checked equal (``np.array_equal``, dtypes too). Printed per function: calls and
the summed best times; nested calls (``prob1_max`` calls ``closed_subset`` and
``attractor``) count in both, ``top`` counts each top-level call once.

Compile times: ``--compile`` runs one small workload of every kernel in a fresh process with
an empty numba cache (``NUMBA_CACHE_DIR``), then again with the cache filled.

Run: ``python benchmarks/bench_graph_compiled.py [--sizes 100 200] [--families rooms]
[--tasks reach] [--prism] [--repeat 5] [--compile]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict

import numpy as np
import scipy.sparse as sp

from ltlrl import _compiled
from ltlrl.product import graph as G
from ltlrl.product import reachability, satisfaction

FUNCS = ["attractor", "prob0_max", "prob1_max", "closed_subset", "maximal_end_components",
         "quotient", "gather_rows"]
METHODS = ["from_transitions", "rows_inside"]


def _copy(x):
    return x.copy() if isinstance(x, np.ndarray) else x


class Recorder:
    """Patches the graph functions (in ``graph`` and in the modules that imported them) to
    record ``(name, depth, fn, args, kwargs)`` of every call."""

    def __init__(self):
        self.calls = []
        self.depth = 0
        self.saved = []

    def wrap(self, name, fn):
        def wrapper(*args, **kwargs):
            self.calls.append((name, self.depth, fn, tuple(_copy(a) for a in args),
                               {k: _copy(v) for k, v in kwargs.items()}))
            self.depth += 1
            try:
                return fn(*args, **kwargs)
            finally:
                self.depth -= 1
        return wrapper

    def __enter__(self):
        for name in FUNCS:
            fn = getattr(G, name)
            w = self.wrap(name, fn)
            for mod in (G, reachability, satisfaction):
                if getattr(mod, name, None) is fn:
                    self.saved.append((mod, name, fn))
                    setattr(mod, name, w)
        ft = G.SparseGraph.__dict__["from_transitions"]
        ri = G.SparseGraph.__dict__["rows_inside"]
        self.saved.append((G.SparseGraph, "from_transitions", ft))
        self.saved.append((G.SparseGraph, "rows_inside", ri))
        G.SparseGraph.from_transitions = classmethod(
            self.wrap("from_transitions", lambda cls, T, A: ft.__func__(cls, T, A)))
        G.SparseGraph.rows_inside = self.wrap("rows_inside", ri)
        return self

    def __exit__(self, *exc):
        for mod, name, fn in reversed(self.saved):
            setattr(mod, name, fn)
        return False


def same(a, b) -> bool:
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, G.SparseGraph):
        return (a.n_states == b.n_states and a.n_actions == b.n_actions
                and same(a.T, b.T) and same(a.entry_row, b.entry_row) and same(a.rev, b.rev))
    if sp.issparse(a):
        return all(getattr(a, k).dtype == getattr(b, k).dtype
                   and np.array_equal(getattr(a, k), getattr(b, k))
                   for k in ("indptr", "indices", "data"))
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and np.array_equal(a, b)


def best_of(fn, args, kwargs, repeat):
    out = fn(*args, **kwargs)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(*args, **kwargs)
        best = min(best, time.perf_counter() - t0)
    return best, out


def replay(calls, repeat):
    """Per function: [calls, numpy s, compiled s]; and the top-level sums."""
    per = defaultdict(lambda: [0, 0.0, 0.0])
    top = [0.0, 0.0]
    for name, depth, fn, args, kwargs in calls:
        _compiled._STATE["ok"] = False
        t_np, ref = best_of(fn, args, kwargs, repeat)
        _compiled._STATE["ok"] = True
        t_c, got = best_of(fn, args, kwargs, repeat)
        if not same(ref, got):
            raise AssertionError(f"{name}: the compiled path differs")
        row = per[name]
        row[0] += 1
        row[1] += t_np
        row[2] += t_c
        if depth == 0:
            top[0] += t_np
            top[1] += t_c
    return per, top


def record(run):
    _compiled._STATE["ok"] = False
    with Recorder() as rec:
        run()
    return rec.calls


def family_cells(sizes, families, tasks):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_planning_families import FAMILIES, TASKS, run_ours

    for n in sizes:
        for fam in families:
            mdp = FAMILIES[fam](n, 0).to_mdp()
            for task in tasks:
                spec, semantics, _ = TASKS[task]
                yield f"{fam} {n}", task, (lambda m=mdp, s=spec, se=semantics:
                                           run_ours(m, s, se))


def prism_cells():
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_prism_models import CASES, MDP_DIR

    from ltlrl.ltl import translate
    from ltlrl.product import compose
    from ltlrl.product.io import read_prism

    for name, consts, formula in CASES:
        cdict = dict(kv.split("=") for kv in consts.split(",")) if consts else None
        mdp = read_prism(os.path.join(MDP_DIR, name), cdict).mdp
        yield name, formula, (lambda m=mdp, f=formula:
                              satisfaction.solve_product(compose(m, translate(f))))


def compile_times() -> None:
    """First-call time of every kernel in a fresh process: cold (empty numba cache) and warm."""
    code = r"""
import time, numpy as np, scipy.sparse as sp
t0 = time.perf_counter(); import numba; t_import = time.perf_counter() - t0
from ltlrl.product import graph as G
from ltlrl.product import _graph_kernels as K
rng = np.random.default_rng(0)
S, A = 50, 2
T = sp.random(S * A, S, density=0.1, random_state=0, format="csr")
T = sp.csr_matrix(T + sp.csr_matrix((np.ones(S * A), (np.arange(S * A), np.arange(S * A) // A)),
                                    shape=T.shape))
T = sp.csr_matrix(T.multiply(1 / T.sum(axis=1)))
tgt = rng.random(S) < 0.2
out = {}
def first(name, f):
    t0 = time.perf_counter(); f(); out[name] = time.perf_counter() - t0
first("from_transitions", lambda: G.SparseGraph.from_transitions(T, A))
g = G.SparseGraph.from_transitions(T, A)
first("gather_rows", lambda: G.gather_rows(T.indptr, np.arange(4)))
first("rows_inside", lambda: g.rows_inside(tgt))
first("attractor (bfs + witness)", lambda: G.attractor(g, tgt, greedy=True))
G.ATTRACTOR_LAYERS_NNZ = -1
first("attractor (layers)", lambda: G.attractor(g, tgt, greedy=True))
first("closed_subset", lambda: G.closed_subset(g, ~tgt, tgt))
first("maximal_end_components", lambda: G.maximal_end_components(g))
first("quotient", lambda: G.quotient(T, A, ~tgt, tgt))
print(f"  import numba {1e3 * t_import:.0f} ms; " +
      "; ".join(f"{k} {1e3 * v:.0f} ms" for k, v in out.items()) +
      f"; total {1e3 * sum(out.values()):.0f} ms")
"""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        env.pop("LTLRL_NO_NUMBA", None)
        for label in ("cold (empty cache)", "warm (cache filled)"):
            print(label, flush=True)
            subprocess.run([sys.executable, "-c", code], env=env, check=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 200])
    parser.add_argument("--families", nargs="+",
                        default=["open5", "open30", "maze", "rooms", "detour", "scaled"])
    parser.add_argument("--tasks", nargs="+",
                        default=["reach", "thesis", "cosafe", "buchi", "parity", "safety"])
    parser.add_argument("--prism", action="store_true", help="the PRISM models instead")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--compile", action="store_true", help="compile times only")
    args = parser.parse_args(argv)
    if args.compile:
        compile_times()
        return
    if not _compiled.available():
        raise SystemExit("numba unavailable (or LTLRL_NO_NUMBA set)")
    cells = prism_cells() if args.prism else family_cells(args.sizes, args.families, args.tasks)
    total = defaultdict(lambda: [0, 0.0, 0.0])
    tops = [0.0, 0.0]
    print(f"{'cell':>14} {'task':<44} {'graph top ms np/compiled':>26}  per function "
          "(calls: np ms -> compiled ms)  load", flush=True)
    for cell, task, run in cells:
        calls = record(run)
        per, top = replay(calls, args.repeat)
        for k, v in per.items():
            t = total[k]
            t[0] += v[0]
            t[1] += v[1]
            t[2] += v[2]
        tops[0] += top[0]
        tops[1] += top[1]
        parts = ", ".join(f"{k} {v[0]}: {1e3 * v[1]:.2f}->{1e3 * v[2]:.2f}"
                          for k, v in sorted(per.items(), key=lambda kv: -kv[1][1]))
        print(f"{cell:>14} {task:<44} {1e3 * top[0]:>12.2f} / {1e3 * top[1]:<11.2f}  {parts}"
              f"  load {os.getloadavg()[0]:.1f}", flush=True)
    _compiled._STATE.pop("ok", None)
    print("all cells (summed best times, ms):")
    for k, v in sorted(total.items(), key=lambda kv: -kv[1][1]):
        print(f"  {k:<24} calls {v[0]:>5}  numpy {1e3 * v[1]:9.2f}  compiled {1e3 * v[2]:9.2f}"
              f"  x{v[1] / max(v[2], 1e-12):.1f}")
    print(f"  {'top-level total':<24} {'':>11}  numpy {1e3 * tops[0]:9.2f}  compiled "
          f"{1e3 * tops[1]:9.2f}  x{tops[0] / max(tops[1], 1e-12):.1f}")


if __name__ == "__main__":
    main()
