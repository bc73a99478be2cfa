"""Build a grid world from an ASCII map, compute Pmax and an optimal policy, and plot them.

    python examples/02_gridworld_pmax.py [--map examples/key_and_door.txt] [--spec "F(k & F d)"]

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

#: The key-and-door map of docs/tutorial.md, shipped next to this script.
MAP_FILE = Path(__file__).resolve().with_name("key_and_door.txt")
MAP = MAP_FILE.read_text(encoding="utf-8")
TASK = "F(k & F d) & G !o"   # fetch the key k, then reach the door d, never touch o
#: Outline colours of the key and the door, apart from each other, from the obstacles' blue
#: and from the heat map's blue-to-red scale.
COLOURS = {"k": "#8e24aa", "d": "#00a651"}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default=None,
                        help=f"ASCII map file (default: {MAP_FILE.name}, shipped here)")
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
    fig = plot_gridworld(grid, values=values, policy=policy, value_label="Pmax",
                         colours=COLOURS,
                         title=f"{args.spec}: Pmax = {sat.probability:.3f} (finite traces), "
                               f"automaton state {q0}")
    ax = fig.axes[0]
    ax.set_xlabel("x")
    if ax.get_legend() is not None:  # below the x label
        ax.get_legend().set_bbox_to_anchor((0.5, -0.2))
    fig.savefig(png, dpi=100, bbox_inches="tight")
    print(f"wrote {png}")
    return {"grid": grid, "pmax": {k: v.probability for k, v in results.items()},
            "results": results, "png": png, "figure": fig}


if __name__ == "__main__":
    main()
