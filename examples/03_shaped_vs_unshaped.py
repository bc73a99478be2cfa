"""Compare shaped and unshaped actor-critic learning of an LTL task (thesis Sec. 4.5).

    python examples/03_shaped_vs_unshaped.py [--runs 20] [--iterations 200] [--executor local]

The chapter-4 world (15 x 10 slippery grid) and task ``(F(r1 & F r3) | F(r2 & F r3)) & G !o``
read over the episode (finite traces).  The ``shaped`` variant starts its critic from the
automaton-derived values of Eq. 4.33 (``ltlrl.shaping.critic_init``); ``unshaped`` starts
from zero.  Each variant is trained ``--runs`` times from independent seeds (in parallel,
through ``--executor``), and the final policy of every run is scored *exactly* (its
probability of satisfying the task, by a linear solve on the product) against Pmax.
Writes ``critic_init.png``, ``learning_curves.png`` and ``results.json``.

The same comparison as an experiment file: ``ltlrl run examples/chapter4.toml``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from ltlrl.envs import CHAPTER4_TASK, chapter4_world, plot_gridworld  # noqa: E402
from ltlrl.experiments.sweep import executor_scope  # noqa: E402
from ltlrl.learners import TaskReward, Variant, compare  # noqa: E402
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product import compose  # noqa: E402
from ltlrl.shaping import critic_init  # noqa: E402


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--rollouts", type=int, default=10, help="episodes per iteration")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--executor", default=None,
                        help="local (default), local:N, serial, dask://HOST:PORT")
    parser.add_argument("--out", default="examples_output/03")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    grid = chapter4_world()
    automaton = translate(CHAPTER4_TASK, semantics="finite")
    product = compose(grid.to_mdp(), automaton)
    gamma = 0.95

    # The critic initialisation of Eq. 4.33 in the initial automaton state (Task 1: reach r1
    # or r2), drawn over the map.
    v0 = critic_init(product, gamma=gamma, method="thesis")
    q0 = int(product.automaton_state[product.initial])
    cells = np.full(grid.n_states, np.nan)
    here = product.automaton_state == q0
    cells[product.mdp_state[here]] = v0[here]
    plot_gridworld(grid, values=cells, path=out / "critic_init.png", value_label="V0",
                   title=f"Eq. 4.33 critic initialisation, automaton state {q0}")

    variants = [Variant("shaped", critic_init="thesis",
                        hyperparameters={"gamma": gamma, "rollouts": args.rollouts}),
                Variant("unshaped", critic_init="zero",
                        hyperparameters={"gamma": gamma, "rollouts": args.rollouts})]
    with executor_scope(args.executor) as ex:
        result = compare(product, variants, runs=args.runs, iterations=args.iterations,
                         seed=args.seed, executor=ex, reward=TaskReward(accept=10.0),
                         spec=CHAPTER4_TASK, semantics="finite", progress=not args.quiet)
    result.save_json(out / "results.json")
    result.plot(out / "learning_curves.png")
    print(result.summary())
    print(f"wrote {out / 'critic_init.png'}, {out / 'learning_curves.png'}, "
          f"{out / 'results.json'}")
    return {"result": result, "critic_init": v0, "product": product}


if __name__ == "__main__":
    main()
