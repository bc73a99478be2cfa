"""Benchmark of ``ltlrl.ltl.translate`` (issue 2), run by hand:

    python benchmarks/bench_translate.py [--repeat 7] [--max-k 10] [--json out.json]

Times ``translate`` for the thesis task, ``F(a1 & F(a2 & ... F ak))`` and ``F p1 & ... &
F pk`` (k = 2..10), with both backends and both readings, beside raw Spot doing the same
job from the text: ``spot.translate(spot.formula(text), "deterministic", "complete",
"sbacc", "buchi")``, if not deterministic the parity translation + ``change_parity`` +
``colorize_parity``; for finite traces ``from_ltlf`` + ``translate(..., "deterministic",
"sbacc", "buchi")`` + ``to_finite``. "lean" is the same Spot work with one reused
``spot.translator`` (options set once, caches cleared after each run, as the backend
does): the cheapest way to get the same automaton from Spot's Python bindings.

Each figure is the minimum over at least ``--repeat`` runs (and at least ``--min-time``
seconds of runs, at most 3000) of the process CPU time (``--clock cpu``, default: the
machine is shared, and CPU time is not inflated by waiting for a core) or of the wall time
(``--clock wall``). "spot" is ``translate(text, backend="spot")`` as called repeatedly
(the text's parse is cached); "cold" clears that cache before every run (parse included).
"spot/raw" and "cold/raw" divide by raw Spot, "cold/lean" by the lean baseline (goal: at
most 2 for automata with up to 1,000 edges). "+graph" also materialises
``Automaton.graph`` (the guards are built lazily on first use). The builtin backend is
skipped for larger k once one size took more than ``--builtin-budget`` seconds.
"""

from __future__ import annotations

import argparse
import json
import platform
import time


def nested(k: int) -> str:
    s = f"a{k}"
    for i in range(k - 1, 0, -1):
        s = f"a{i} & F({s})"
    return f"F({s})"


def conjunction(k: int) -> str:
    return " & ".join(f"F p{i}" for i in range(1, k + 1))


THESIS = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"


CLOCK = time.process_time


MIN_TIME = 0.0


def best(fn, repeat: int) -> float:
    out = float("inf")
    start = time.perf_counter()
    done = 0
    while done < repeat or (time.perf_counter() - start < MIN_TIME and done < 3000):
        t = CLOCK()
        fn()
        out = min(out, CLOCK() - t)
        done += 1
    return out


def _parity(spot, a):
    kind = a.acc().is_parity()
    if not (kind[0] and not kind[1] and not kind[2]):
        a = spot.change_parity(a, spot.parity_kind_min, spot.parity_style_even)
    return spot.colorize_parity(a, True)


def raw_spot(spot, text: str, semantics: str):
    f = spot.formula(text)
    if semantics == "infinite":
        a = spot.translate(f, "deterministic", "complete", "sbacc", "buchi")
        if not a.is_deterministic():
            a = _parity(spot, spot.translate(f, "deterministic", "complete", "sbacc",
                                             "parity min even", "colored"))
        return a
    return spot.to_finite(spot.translate(spot.from_ltlf(f, "alive"), "deterministic",
                                         "sbacc", "buchi"), "alive")


class LeanSpot:
    """The same Spot calls with reused ``spot.translator`` objects (options set once,
    caches cleared after each run)."""

    def __init__(self, spot):
        pp = spot.postprocessor
        self.spot = spot
        self.tr = {}
        for kind, typ, pref in (
                ("buchi", pp.Buchi, pp.Deterministic | pp.Complete | pp.SBAcc),
                ("parity", pp.ParityMinEven,
                 pp.Deterministic | pp.Complete | pp.SBAcc | pp.Colored),
                ("finite", pp.Buchi, pp.Deterministic | pp.SBAcc)):
            t = spot.translator(spot._bdd_dict)
            t.set_type(typ)
            t.set_pref(pref)
            t.set_level(pp.High)
            self.tr[kind] = t

    def run(self, kind, f):
        t = self.tr[kind]
        a = t.run(f)
        t.clear_caches()
        return a

    def __call__(self, text: str, semantics: str):
        spot = self.spot
        f = spot.formula(text)
        if semantics == "infinite":
            a = self.run("buchi", f)
            if not a.is_deterministic():
                a = _parity(spot, self.run("parity", f))
            return a
        return spot.to_finite(self.run("finite", spot.from_ltlf(f, "alive")), "alive")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--max-k", type=int, default=10)
    ap.add_argument("--builtin-budget", type=float, default=5.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--clock", choices=["cpu", "wall"], default="cpu")
    ap.add_argument("--min-time", type=float, default=0.3)
    ap.add_argument("--only-small", action="store_true",
                    help="only automata with at most 1,000 edges (conj k <= 6)")
    args = ap.parse_args()
    global CLOCK, MIN_TIME
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    MIN_TIME = args.min_time

    import spot

    import importlib

    from ltlrl.ltl import translate

    # the module (the package's attribute `translate` is the function)
    translate_module = importlib.import_module("ltlrl.ltl.translate")

    lean = LeanSpot(spot)

    def cold(text, semantics):
        translate_module._parse_text.cache_clear()
        return translate(text, semantics=semantics, backend="spot")

    translate("F a", backend="spot")
    translate("F a", backend="builtin")  # imports, warm-up
    cases = [("thesis", THESIS)]
    cases += [(f"nested k={k}", nested(k)) for k in range(2, args.max_k + 1)]
    cases += [(f"conj k={k}", conjunction(k))
              for k in range(2, (min(args.max_k, 6) if args.only_small else args.max_k) + 1)]
    rows = []
    over_budget: set[tuple[str, str]] = set()
    print(f"{'formula':<14}{'sem':<9}{'states':>7}{'edges':>7}{'raw spot':>11}{'lean':>10}"
          f"{'spot':>10}{'cold':>10}{'spot/raw':>9}{'cold/raw':>9}{'cold/lean':>10}"
          f"{'+graph':>10}{'builtin':>11}{'b.states':>9}")
    for name, text in cases:
        family = name.split()[0]
        for semantics in ("infinite", "finite"):
            raw_t = best(lambda: raw_spot(spot, text, semantics), args.repeat)
            raw_a = raw_spot(spot, text, semantics)
            lean_t = best(lambda: lean(text, semantics), args.repeat)
            spot_t = best(lambda: translate(text, semantics=semantics, backend="spot"),
                          args.repeat)
            cold_t = best(lambda: cold(text, semantics), args.repeat)
            graph_t = best(lambda: translate(text, semantics=semantics,
                                             backend="spot").graph, args.repeat)
            aut = translate(text, semantics=semantics, backend="spot")
            b_t = b_n = None
            if (family, semantics) not in over_budget:
                b_t = best(lambda: translate(text, semantics=semantics, backend="builtin"),
                           max(1, args.repeat // 2))
                b_n = translate(text, semantics=semantics, backend="builtin").n_states
                if b_t > args.builtin_budget:
                    over_budget.add((family, semantics))
            row = {"formula": name, "text": text, "semantics": semantics,
                   "states": aut.n_states, "edges": raw_a.num_edges(),
                   "raw_spot_ms": raw_t * 1e3, "lean_spot_ms": lean_t * 1e3,
                   "spot_ms": spot_t * 1e3, "cold_ms": cold_t * 1e3,
                   "spot_over_raw": spot_t / raw_t, "cold_over_raw": cold_t / raw_t,
                   "cold_over_lean": cold_t / lean_t, "spot_with_graph_ms": graph_t * 1e3,
                   "builtin_ms": None if b_t is None else b_t * 1e3,
                   "builtin_states": b_n}
            rows.append(row)
            bt = "skipped" if b_t is None else f"{b_t * 1e3:.2f}ms"
            print(f"{name:<14}{semantics:<9}{aut.n_states:>7}{raw_a.num_edges():>7}"
                  f"{raw_t * 1e3:>9.3f}ms{lean_t * 1e3:>8.3f}ms{spot_t * 1e3:>8.3f}ms"
                  f"{cold_t * 1e3:>8.3f}ms{spot_t / raw_t:>9.2f}{cold_t / raw_t:>9.2f}"
                  f"{cold_t / lean_t:>10.2f}{graph_t * 1e3:>8.2f}ms{bt:>11}"
                  f"{b_n if b_n is not None else '-':>9}", flush=True)
    small = [r for r in rows if r["edges"] <= 1000]
    for key in ("spot_over_raw", "cold_over_raw", "cold_over_lean"):
        worst = max(small, key=lambda r: r[key])
        met = sum(r[key] <= 2 for r in small)
        print(f"{key}: <= 2 on {met}/{len(small)} automata with <= 1000 edges; worst "
              f"{worst[key]:.2f} ({worst['formula']}, {worst['semantics']})")
    print(f"clock: {args.clock}; machine: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, spot {spot.version()}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
