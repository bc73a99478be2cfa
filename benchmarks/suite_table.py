"""Markdown tables of a bench_shaping_suite.py result: per instance, and episodes to 90% of
the step-bounded Pmax against map size (``python benchmarks/suite_table.py FILE``)."""

from __future__ import annotations

import json
import sys

import numpy as np


def tables(path: str) -> str:
    d = json.loads(open(path).read())
    names = list(d["rows"][0]["variants"])
    head = ("| instance | slip | Pmax (T steps) | heuristic alone | "
            + " | ".join(f"{n}: runs >= 90% (worst)" for n in names)
            + f" | {names[0]}: episodes to 90% (median) |")
    lines = [head, "|" + "---|" * (5 + len(names))]
    by_size: dict[int, list[int]] = {}
    for r in d["rows"]:
        inst = r["instance"]
        ref = r["pmax_bounded"]
        cells = []
        for n in names:
            v = r["variants"][n]
            cells.append(f"{sum(x >= 0.9 for x in v['ratio'])}/{len(v['ratio'])} "
                         f"({min(v['ratio']):.2f})")
        eps = [e for e in r["variants"][names[0]]["episodes_to_90"] if e is not None]
        side = max(inst["width"], inst["height"])
        by_size.setdefault(side, []).extend(eps)
        last = f"{np.median(eps):.0f}" if eps else "never"
        lines.append(f"| {inst['name']} | {inst['slip']} | {ref:.3f} ({r['horizon']}) | "
                     f"{r['heuristic_alone'] / ref:.2f} | " + " | ".join(cells)
                     + f" | {last} |")
    lines += ["", f"| map side | instances | {names[0]}: episodes to 90% (median, max) |",
              "|---|---|---|"]
    for side in sorted(by_size):
        e = by_size[side]
        n = sum(1 for r in d["rows"] if max(r["instance"]["width"],
                                             r["instance"]["height"]) == side)
        lines.append(f"| {side} | {n} | " + (f"{np.median(e):.0f}, {max(e)}" if e else "never")
                     + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(tables(sys.argv[1]))
