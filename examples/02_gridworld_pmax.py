"""Build a grid world from an ASCII map, compute Pmax and an optimal policy, and plot them.

    python examples/02_gridworld_pmax.py [--map my_map.txt] [--spec "F key & F door & G !o"]

Map legend (``GridWorld.from_ascii``): ``S`` start, ``.`` free, ``#`` obstacle (atom ``o``),
a digit ``d`` is the region ``r<d>``, a lowercase letter is an atom of that name; the first
line is the top row.  ``max_satisfaction`` computes the maximal probability of satisfying the
task and a finite-memory optimal policy (memory = automaton state), exactly, on the product
MDP.  Both readings are printed: over the episode (finite traces, LTLf) the task can be
satisfied with high probability; over infinite words ``G !o`` eventually fails on a slippery
grid with obstacles, so Pmax is 0 there.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from ltlrl.envs import GridWorld, plot_gridworld  # noqa: E402
from ltlrl.product import max_satisfaction  # noqa: E402

MAP = """\
S......#.......
.......#.......
..kk...#....dd.
..kk........dd.
.......#.......
#####..#..#####
"""
TASK = "F(k & F d) & G !o"   # fetch the key k, then reach the door d, never touch o


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=None, help="ASCII map file (default: a built-in one)")
    parser.add_argument("--spec", default=TASK)
    parser.add_argument("--slip", type=float, default=0.1)
    parser.add_argument("--out", default="examples_output/02")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    text = Path(args.map).read_text() if args.map else MAP
    grid = GridWorld.from_ascii(text, slip=args.slip)   # errors give line and column
    mdp = grid.to_mdp()
    print(grid, "\n" + grid.to_ascii())

    results = {}
    for semantics in ("finite", "infinite"):
        sat = max_satisfaction(mdp, args.spec, semantics=semantics)
        results[semantics] = sat
        print(f"Pmax ({semantics} semantics) = {sat.probability:.4f}  "
              f"(product: {sat.product.n_states} states)")

    # Plot the finite-semantics values and policy for the initial automaton state.
    sat = results["finite"]
    product = sat.product
    q0 = int(product.automaton_state[product.initial])
    values = np.full(grid.n_states, np.nan)
    policy = np.full(grid.n_states, -1)
    here = product.automaton_state == q0
    values[product.mdp_state[here]] = sat.values[here]
    policy[product.mdp_state[here]] = np.where(sat.target[here], -1, sat.policy[here])
    png = out / "pmax.png"
    plot_gridworld(grid, values=values, policy=policy, path=png, value_label="Pmax",
                   title=f"{args.spec}: Pmax = {sat.probability:.3f} (finite traces), "
                         f"automaton state {q0}")
    print(f"wrote {png}")
    return {"grid": grid, "pmax": {k: v.probability for k, v in results.items()},
            "results": results, "png": png}


if __name__ == "__main__":
    main()
