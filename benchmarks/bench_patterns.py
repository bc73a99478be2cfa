"""Spot's LTL pattern families (spot.gen.ltl_patterns) through the builtin backend over
infinite words: translated / refused, language equivalence with Spot, states against the
Spot backend's, translation time (process CPU time, one run). Prints markdown for
benchmarks/RESULTS.md.

    PYTHONPATH=. python benchmarks/bench_patterns.py
"""

from __future__ import annotations

import statistics
import sys
import time

import spot.gen as sg

from ltlrl.ltl import UnsupportedFormulaError, translate

FAMILIES = ["LTL_DAC_PATTERNS", "LTL_EH_PATTERNS", "LTL_HKRSS_PATTERNS", "LTL_LILY_PATTERNS",
            "LTL_P_PATTERNS", "LTL_SB_PATTERNS", "LTL_SEJK_PATTERNS"]


def main() -> None:
    sys.path.insert(0, ".")
    from tests.ltl.helpers import spot_equivalent

    summary = []
    dwyer = []
    for fam in FAMILIES:
        pats = list(sg.ltl_patterns(getattr(sg, fam)))
        done = wrong = 0
        ratios = []
        for i, sf in enumerate(pats, start=1):
            t = time.process_time()
            try:
                aut = translate(str(sf), backend="builtin")
            except UnsupportedFormulaError:
                if fam == "LTL_DAC_PATTERNS":
                    dwyer.append((i, str(sf), None, translate(str(sf), backend="spot").n_states,
                                  None, None))
                continue
            dt = time.process_time() - t
            theirs = translate(str(sf), backend="spot").n_states
            eq = spot_equivalent(aut, sf) if aut.n_states < 3000 else None
            done += 1
            wrong += eq is False
            ratios.append(aut.n_states / theirs)
            if fam == "LTL_DAC_PATTERNS":
                dwyer.append((i, str(sf), aut.n_states, theirs, dt, eq))
        summary.append((fam, len(pats), done, wrong, ratios))
    print("| family | patterns | translated | not equivalent | states / Spot's: median | max |")
    print("|---|---:|---:|---:|---:|---:|")
    for fam, n, done, wrong, ratios in summary:
        med = f"{statistics.median(ratios):.2f}" if ratios else "-"
        mx = f"{max(ratios):.1f}" if ratios else "-"
        print(f"| {fam} | {n} | {done} | {wrong} | {med} | {mx} |")
    print()
    print("| Dwyer | formula | builtin states | Spot states | builtin CPU (ms) |")
    print("|---:|---|---:|---:|---:|")
    for i, text, ours, theirs, dt, eq in dwyer:
        text = text.replace("|", "\\|")
        if ours is None:
            print(f"| {i} | `{text}` | refused | {theirs} | |")
        else:
            print(f"| {i} | `{text}` | {ours} | {theirs} | {1000 * dt:.1f} |")


if __name__ == "__main__":
    main()
