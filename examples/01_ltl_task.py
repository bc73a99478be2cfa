"""Write a task as an LTL string, translate it to an automaton and draw the automaton.

    python examples/01_ltl_task.py [--spec "F(r1 & F r3) & G !o"] [--out examples_output/01]

The same formula has two readings (see docs/ltl.md): over infinite words (what Storm/PRISM
check; a Buchi or parity automaton) and over finite traces (LTLf, for episodic tasks; a
DFA whose accepting states mean "the trace so far satisfies the task").  Writes
``automaton_finite.dot`` / ``.png`` and ``automaton_infinite.dot`` and prints both automata.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402

from ltlrl.ltl import parse, translate  # noqa: E402

TASK = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"  # thesis Eq. 4.30


def draw_automaton(automaton, path: Path, title: str) -> Path:
    """A quick matplotlib drawing (accepting states double-circled, guards on the edges)."""
    graph = nx.DiGraph()
    for q, r, data in automaton.graph.edges(data=True):
        guard = str(data["guard"])
        old = graph.get_edge_data(q, r, {}).get("label")
        graph.add_edge(q, r, label=guard if old is None else f"{old} | {guard}")
    graph.add_nodes_from(range(automaton.n_states))
    pos = nx.spring_layout(graph, seed=0) if automaton.n_states > 2 else nx.circular_layout(graph)
    fig, ax = plt.subplots(figsize=(7, 5))
    accepting = [q for q in graph if automaton.is_accepting(q)]
    nx.draw_networkx_nodes(graph, pos, ax=ax, node_color="#ddeeff", edgecolors="black",
                           node_size=700)
    nx.draw_networkx_nodes(graph, pos, nodelist=accepting, ax=ax, node_color="none",
                           edgecolors="black", node_size=1000)
    nx.draw_networkx_labels(graph, pos, ax=ax,
                            labels={q: f"{q}*" if q == automaton.initial else str(q)
                                    for q in graph})
    nx.draw_networkx_edges(graph, pos, ax=ax, arrows=True, node_size=1000,
                           connectionstyle="arc3,rad=0.15")
    nx.draw_networkx_edge_labels(graph, pos, ax=ax, font_size=7,
                                 edge_labels=nx.get_edge_attributes(graph, "label"),
                                 connectionstyle="arc3,rad=0.15")
    ax.set_title(title + "  (* initial, double circle accepting)", fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default=TASK)
    parser.add_argument("--out", default="examples_output/01")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    formula = parse(args.spec)              # a parse error names the position
    print(f"formula: {formula}  atoms: {sorted(formula.atoms)}  co-safe: {formula.is_cosafe()}")
    finite = translate(formula, semantics="finite")       # DFA (LTLf)
    infinite = translate(formula, semantics="infinite")   # Buchi / parity automaton
    for name, aut in (("finite", finite), ("infinite", infinite)):
        print(f"\n--- {name} semantics: {aut.n_states} states, acceptance {aut.acceptance}")
        print(aut.to_text())
        (out / f"automaton_{name}.dot").write_text(aut.to_dot())
    png = draw_automaton(finite, out / "automaton_finite.png", f"LTLf automaton of {formula}")

    # Run the DFA on two finite traces (sets of atoms per step).
    good = [set(), {"r1"}, set(), {"r3"}]
    bad = [set(), {"r1"}, {"o"}, {"r3"}]
    verdicts = {"r1 then r3": finite.accepts_finite(good),
                "r1, obstacle, r3": finite.accepts_finite(bad)}
    for trace, ok in verdicts.items():
        print(f"trace {trace}: {'satisfies' if ok else 'violates'} the task")
    print(f"wrote {png}")
    return {"finite": finite, "infinite": infinite, "verdicts": verdicts, "png": png}


if __name__ == "__main__":
    main()
