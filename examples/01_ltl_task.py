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


def _layers(graph: nx.DiGraph, initial: int) -> dict[int, int]:
    """Column of each state: the longest path from the initial state in the graph without
    its cycles (BFS order breaks cycles), so that the task's steps read left to right."""
    order = list(nx.bfs_tree(graph, initial)) + [q for q in graph if q not in
                                                  nx.descendants(graph, initial) | {initial}]
    rank = {q: i for i, q in enumerate(order)}
    dag = nx.DiGraph([(q, r) for q, r in graph.edges if rank[q] < rank[r]])
    dag.add_nodes_from(graph)
    layer = {q: 0 for q in graph}
    for q in nx.topological_sort(dag):
        for r in dag.successors(q):
            layer[r] = max(layer[r], layer[q] + 1)
    return layer


def _layout(automaton, graph: nx.DiGraph) -> dict[int, tuple[float, float]]:
    """Layered positions: columns from :func:`_layers`, rejecting sinks in a row below."""
    sinks = set(automaton.rejecting_sinks())
    layer = _layers(graph, automaton.initial)
    columns: dict[int, list[int]] = {}
    for q in sorted(graph):
        if q not in sinks:
            columns.setdefault(layer[q], []).append(q)
    pos = {}
    for x, states in columns.items():
        for i, q in enumerate(states):
            pos[q] = (2.0 * x, 1.6 * (i - (len(states) - 1) / 2))
    width = max(columns, default=0)
    low = min((y for _, y in pos.values()), default=0.0)
    for i, q in enumerate(sorted(sinks)):
        pos[q] = (2.0 * (width / 2 + i), low - 1.8)
    return pos


def draw_automaton(automaton, path: Path, title: str) -> Path:
    """Save :func:`automaton_figure` as a PNG."""
    fig = automaton_figure(automaton, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def automaton_figure(automaton, title: str):
    """A matplotlib drawing: states in columns by how far they are along the task (rejecting
    sinks in a row below), accepting states double-circled, one guard per edge on a white
    box. Edges that skip a column are bent, so their labels do not sit on the straight
    ones."""
    graph = nx.DiGraph()
    graph.add_nodes_from(range(automaton.n_states))
    for q, r, data in automaton.graph.edges(data=True):
        guard = str(data["guard"])
        old = graph.get_edge_data(q, r, {}).get("label")
        graph.add_edge(q, r, label=guard if old is None else f"{old} | {guard}")
    pos = _layout(automaton, graph)
    xs = [x for x, _ in pos.values()]
    ys = [y for _, y in pos.values()]
    fig, ax = plt.subplots(figsize=(max(6.0, 2.2 * (max(xs) - min(xs)) / 2 + 4),
                                    max(4.0, 1.3 * (max(ys) - min(ys)) + 2.5)))
    accepting = [q for q in graph if automaton.is_accepting(q)]
    nx.draw_networkx_nodes(graph, pos, ax=ax, node_color="#ddeeff", edgecolors="black",
                           node_size=900)
    nx.draw_networkx_nodes(graph, pos, nodelist=accepting, ax=ax, node_color="none",
                           edgecolors="black", node_size=1300)
    nx.draw_networkx_labels(graph, pos, ax=ax,
                            labels={q: f"{q}*" if q == automaton.initial else str(q)
                                    for q in graph})
    box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.9}
    loops = [(q, r) for q, r in graph.edges if q == r]
    sinks = automaton.rejecting_sinks()
    for q, r in loops:  # self-loop guards above their state (below for the sinks at the
        x, y = pos[q]   # bottom), clear of the edges between states
        side = -1.0 if q in sinks else 1.0
        ax.annotate("", xy=(x + 0.12, y + side * 0.2), xytext=(x - 0.12, y + side * 0.2),
                    arrowprops={"arrowstyle": "->", "lw": 1.0,
                                "connectionstyle": f"arc3,rad={-1.6 * side}"})
        ax.text(x, y + side * 0.62, graph.edges[q, r]["label"], ha="center",
                va="bottom" if side > 0 else "top", fontsize=8, bbox=box)
    for bend, edges in _edge_groups(graph, pos).items():
        style = f"arc3,rad={bend}"
        nx.draw_networkx_edges(graph, pos, edgelist=edges, ax=ax, arrows=True,
                               node_size=1300, connectionstyle=style, arrowsize=14)
        nx.draw_networkx_edge_labels(graph, pos, ax=ax, font_size=8, bbox=box,
                                     edge_labels={e: graph.edges[e]["label"] for e in edges},
                                     connectionstyle=style, label_pos=0.5, rotate=False)
    ax.set_title(title + "\n(* initial state, double circle accepting)", fontsize=9)
    # bent edges are not part of the data limits: leave room for their tops (a quadratic
    # arc of bend b over a length L has its control point b L above) and the loop labels
    rise = max([0.55 * abs(pos[r][0] - pos[q][0]) for q, r in graph.edges
                if q != r and abs(pos[r][0] - pos[q][0]) > 2.5] + [0.0])
    ax.set_xlim(min(xs) - 1.0, max(xs) + 1.0)
    ax.set_ylim(min(ys) - 1.1, max(ys) + max(1.0, rise + 0.45))
    ax.axis("off")
    fig.tight_layout()
    return fig


def _edge_groups(graph: nx.DiGraph, pos) -> dict[float, list[tuple[int, int]]]:
    """Edges by bend: straight between neighbouring positions, bent when they skip one or
    run both ways between two states."""
    groups: dict[float, list[tuple[int, int]]] = {}
    for q, r in graph.edges:
        if q == r:
            continue
        (x0, y0), (x1, y1) = pos[q], pos[r]
        far = abs(x1 - x0) > 2.5 or graph.has_edge(r, q)
        groups.setdefault(-0.55 if far else 0.0, []).append((q, r))
    return groups


def example_traces(spec: str, automaton) -> dict[str, list[set[str]]]:
    """Traces to run the DFA on: for the thesis task the two of docs/tutorial.md, for any
    other task the shortest trace that satisfies it and the shortest that violates it for
    good (found by a breadth-first search over labels made of the task's own atoms)."""
    if spec == TASK:
        return {"r1 then r3": [set(), {"r1"}, set(), {"r3"}],
                "r1, obstacle, r3": [set(), {"r1"}, {"o"}, {"r3"}]}
    from itertools import combinations

    atoms = sorted(automaton.atoms)
    if len(atoms) <= 6:
        letters = [set(c) for k in range(len(atoms) + 1) for c in combinations(atoms, k)]
    else:  # too many atoms for every subset: nothing, or one atom at a time
        letters = [set()] + [{a} for a in atoms]
    sinks = automaton.rejecting_sinks()
    found: dict[str, list[set[str]]] = {}
    seen = {automaton.initial: []}
    frontier = [automaton.initial]
    while frontier and len(found) < 2:
        nxt = []
        for q in frontier:
            for letter in letters:
                r = automaton.step(q, letter)
                word = seen[q] + [letter]
                if automaton.is_accepting(r):
                    found.setdefault("shortest satisfying", word)
                if r in sinks:
                    found.setdefault("shortest violating for good", word)
                if r not in seen:
                    seen[r] = word
                    nxt.append(r)
        frontier = nxt
    return dict(sorted(found.items(), key=lambda kv: "violating" in kv[0]))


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

    # Run the DFA on finite traces (sets of atoms per step) built from the task's own atoms.
    traces = example_traces(args.spec, finite)
    verdicts = {name: finite.accepts_finite(trace) for name, trace in traces.items()}
    for name, ok in verdicts.items():
        shown = " ".join("{" + ",".join(sorted(x)) + "}" for x in traces[name])
        print(f"trace {name} ({shown}): {'satisfies' if ok else 'violates'} the task")
    print(f"wrote {png}")
    return {"finite": finite, "infinite": infinite, "verdicts": verdicts, "traces": traces,
            "png": png}


if __name__ == "__main__":
    main()
