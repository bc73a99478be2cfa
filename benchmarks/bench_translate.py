"""Benchmark of ``ltlrl.ltl.translate`` (issue 2), run by hand:

    python benchmarks/bench_translate.py [--repeat 7] [--max-k 10] [--json out.json]

Times ``translate`` for the thesis task, ``F(a1 & F(a2 & ... F ak))`` and ``F p1 & ... &
F pk`` (k = 2..10), with both backends and both readings, beside raw Spot
(``spot.translate`` with the options the Spot backend uses, from the text; for finite
traces ``from_ltlf`` + ``translate`` + ``to_finite``). Each figure is the minimum wall time
over ``--repeat`` runs of the process CPU time (``--clock cpu``, default: the machine is
shared, and CPU time is not inflated by waiting for a core) or of the wall time
(``--clock wall``).
The "spot/raw" column is the Spot backend's time over raw Spot (goal: at most 2 for
automata with up to 1,000 edges); "+graph" also materialises ``Automaton.graph`` (the
guards are built lazily on first use). The builtin backend is skipped for larger k once
one size took more than ``--builtin-budget`` seconds.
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


def best(fn, repeat: int) -> float:
    out = float("inf")
    for _ in range(repeat):
        t = CLOCK()
        fn()
        out = min(out, CLOCK() - t)
    return out


def raw_spot(spot, text: str, semantics: str):
    f = spot.formula(text)
    if semantics == "infinite":
        a = spot.translate(f, "deterministic", "complete", "sbacc", "buchi")
        if not a.is_deterministic():
            a = spot.translate(f, "deterministic", "complete", "sbacc", "parity min even",
                               "colored")
        return a
    return spot.to_finite(spot.translate(spot.from_ltlf(f, "alive"), "deterministic",
                                         "sbacc", "buchi"), "alive")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--max-k", type=int, default=10)
    ap.add_argument("--builtin-budget", type=float, default=5.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--clock", choices=["cpu", "wall"], default="cpu")
    args = ap.parse_args()
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter

    import spot

    from ltlrl.ltl import translate

    translate("F a", backend="spot")
    translate("F a", backend="builtin")  # imports, warm-up
    cases = [("thesis", THESIS)]
    cases += [(f"nested k={k}", nested(k)) for k in range(2, args.max_k + 1)]
    cases += [(f"conj k={k}", conjunction(k)) for k in range(2, args.max_k + 1)]
    rows = []
    over_budget: set[tuple[str, str]] = set()
    print(f"{'formula':<14}{'sem':<9}{'states':>7}{'edges':>7}{'raw spot':>11}"
          f"{'spot':>10}{'spot/raw':>9}{'+graph':>10}{'builtin':>11}{'b.states':>9}")
    for name, text in cases:
        family = name.split()[0]
        for semantics in ("infinite", "finite"):
            raw_t = best(lambda: raw_spot(spot, text, semantics), args.repeat)
            raw_a = raw_spot(spot, text, semantics)
            spot_t = best(lambda: translate(text, semantics=semantics, backend="spot"),
                          args.repeat)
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
                   "raw_spot_ms": raw_t * 1e3, "spot_ms": spot_t * 1e3,
                   "spot_over_raw": spot_t / raw_t, "spot_with_graph_ms": graph_t * 1e3,
                   "builtin_ms": None if b_t is None else b_t * 1e3,
                   "builtin_states": b_n}
            rows.append(row)
            bt = "skipped" if b_t is None else f"{b_t * 1e3:.2f}ms"
            print(f"{name:<14}{semantics:<9}{aut.n_states:>7}{raw_a.num_edges():>7}"
                  f"{raw_t * 1e3:>9.2f}ms{spot_t * 1e3:>8.2f}ms{spot_t / raw_t:>9.2f}"
                  f"{graph_t * 1e3:>8.2f}ms{bt:>11}{b_n if b_n is not None else '-':>9}")
    small = [r for r in rows if r["edges"] <= 1000]
    worst = max(small, key=lambda r: r["spot_over_raw"])
    print(f"\nworst spot/raw ratio for automata with <= 1000 edges: "
          f"{worst['spot_over_raw']:.2f} ({worst['formula']}, {worst['semantics']})")
    print(f"clock: {args.clock}; machine: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, spot {spot.version()}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
