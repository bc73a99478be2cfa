"""Deterministic, complete automata with state-based acceptance (thesis, chapter 2: the
automaton of an LTL task, composed with the labelled MDP in the product).

An :class:`Automaton` holds a ``networkx.MultiDiGraph`` whose nodes are ``0..n_states-1``
and whose edges carry a propositional ``guard`` (:class:`~ltlrl.ltl.formula.Formula`) over
:attr:`Automaton.atoms`. Acceptance is state based:

``"buchi"``
    node attribute ``accepting``; an infinite run is accepting iff it visits accepting
    states infinitely often.
``"parity"``
    node attribute ``priority`` (int >= 0), convention **parity min even**: an infinite run
    is accepting iff the least priority seen infinitely often is even.
``"finite"``
    node attribute ``accepting``; a finite trace is accepted iff its run *ends* in an
    accepting state, i.e. ``accepting`` means "the trace read so far satisfies the formula"
    (LTLf).

Label valuations are encoded as integer masks: bit ``i`` is set when
``atom_order[i]`` (the sorted atoms) is true. For up to :data:`MAX_DENSE_ATOMS` atoms the
automaton keeps a dense table ``(n_states, 2**len(atoms))`` of successors, built with
vectorised guard evaluation; :meth:`Automaton.step` and
:meth:`Automaton.transition_table` are then table look-ups.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import networkx as nx
import numpy as np

from .formula import FALSE, And, Formula, Not, Or

__all__ = ["Automaton", "MAX_DENSE_ATOMS", "parity_min_even_acceptance"]

#: automata over at most this many atoms keep a dense successor table
MAX_DENSE_ATOMS = 16
_ACCEPTANCES = ("buchi", "parity", "finite")


def parity_min_even_acceptance(n_colors: int) -> str:
    """HOA acceptance condition of "parity min even" with ``n_colors`` colours, written as
    Spot writes it, e.g. 3 -> ``Inf(0) | (Fin(1) & Inf(2))``."""
    n_colors = max(int(n_colors), 1)

    def term(i: int) -> str:
        atom = f"Inf({i})" if i % 2 == 0 else f"Fin({i})"
        if i == n_colors - 1:
            return atom
        inner = term(i + 1)
        if i + 1 < n_colors - 1:
            inner = f"({inner})"
        return f"{atom} | {inner}" if i % 2 == 0 else f"{atom} & {inner}"

    return term(0)


class Automaton:
    """A deterministic, complete automaton with state-based acceptance.

    Parameters
    ----------
    graph:
        ``networkx.MultiDiGraph`` with nodes ``0..n_states-1``; node attribute
        ``accepting`` (bool, acceptance ``"buchi"``/``"finite"``) or ``priority``
        (int, acceptance ``"parity"``, min even), optional node attribute ``residual``
        (a :class:`Formula`); edge attribute ``guard`` (propositional :class:`Formula`).
    initial:
        The initial state.
    atoms:
        The atomic propositions (a superset of the atoms of the guards).
    acceptance:
        ``"buchi"``, ``"parity"`` or ``"finite"``.
    formula:
        The translated formula, when known.

    Raises ``ValueError`` naming the state when the graph is malformed, nondeterministic or
    incomplete (checked exhaustively for up to :data:`MAX_DENSE_ATOMS` atoms).
    """

    def __init__(self, graph: nx.MultiDiGraph, *, initial: int, atoms: Iterable[str],
                 acceptance: str, formula: Formula | None = None, backend: str | None = None,
                 check: bool = True) -> None:
        if not isinstance(graph, nx.MultiDiGraph):
            raise TypeError(f"Expected a networkx.MultiDiGraph, got {type(graph).__name__}")
        if acceptance not in _ACCEPTANCES:
            raise ValueError(f"Expected acceptance among {_ACCEPTANCES}, got {acceptance!r}")
        n = graph.number_of_nodes()
        if set(graph.nodes) != set(range(n)):
            raise ValueError(f"Expected nodes 0..{n - 1}, got {sorted(graph.nodes)[:10]}...")
        if not (isinstance(initial, (int, np.integer)) and 0 <= int(initial) < n):
            raise ValueError(f"Expected an initial state in 0..{n - 1}, got {initial!r}")
        guard_atoms: set[str] = set()
        out: list[list[tuple[Formula, int]]] = [[] for _ in range(n)]
        for u, v, data in graph.edges(data=True):
            g = data.get("guard")
            if not isinstance(g, Formula) or not g.is_propositional():
                raise ValueError(f"Expected a propositional Formula as 'guard' of the "
                                 f"edge {u} -> {v}, got {g!r}")
            guard_atoms |= g.atoms
            out[u].append((g, int(v)))
        for q in range(n):
            data = graph.nodes[q]
            if acceptance == "parity":
                p = data.get("priority")
                if not isinstance(p, (int, np.integer)) or isinstance(p, bool) or p < 0:
                    raise ValueError(f"Expected an int priority >= 0 on state {q}, got {p!r}")
            else:
                if not isinstance(data.get("accepting"), (bool, np.bool_)):
                    raise ValueError(f"Expected a bool 'accepting' on state {q}, got "
                                     f"{data.get('accepting')!r}")
        self._setup(n, initial, frozenset(atoms) | frozenset(guard_atoms), acceptance,
                    [graph.nodes[q] for q in range(n)], formula, backend)
        self._graph = graph
        self._out = out
        if check and len(self.atom_order) <= MAX_DENSE_ATOMS:
            self._build_table()

    def _setup(self, n: int, initial: int, atoms: frozenset[str], acceptance: str,
               node_attrs: list[dict], formula: Formula | None, backend: str | None) -> None:
        self.initial = int(initial)
        self.acceptance = acceptance
        self.formula = formula
        self.backend = backend
        self.n_states = n
        self.atoms: frozenset[str] = atoms
        self.atom_order: tuple[str, ...] = tuple(sorted(atoms))
        self._index = {a: i for i, a in enumerate(self.atom_order)}
        self._nodes = node_attrs
        self._table: np.ndarray | None = None
        self._cache: dict[tuple[int, int], int] = {}
        self._sinks: tuple[frozenset[int], frozenset[int]] | None = None
        self._graph: nx.MultiDiGraph | None = None
        self._out: list[list[tuple[Formula, int]]] | None = None
        self._edge_factory = None

    @classmethod
    def _from_backend(cls, *, initial: int, atoms: Iterable[str], acceptance: str,
                      node_attrs: list[dict], table: np.ndarray | None, edge_factory,
                      formula: Formula | None = None, backend: str | None = None) -> Automaton:
        """Trusted constructor for the backends: the successor ``table`` (over masks of the
        sorted atoms, or ``None`` beyond :data:`MAX_DENSE_ATOMS`) is given and the guards
        are built on first use by ``edge_factory() -> list of [(guard, target), ...] per
        state``. The tests check that guards and table agree."""
        self = object.__new__(cls)
        self._setup(len(node_attrs), initial, frozenset(atoms), acceptance, node_attrs,
                    formula, backend)
        if table is not None:
            table = np.asarray(table, dtype=np.int64)
            expected = (len(node_attrs), 1 << len(self.atom_order))
            if table.shape != expected:
                raise ValueError(f"Expected a table of shape {expected}, got {table.shape}")
        self._table = table
        self._edge_factory = edge_factory
        return self

    @property
    def graph(self) -> nx.MultiDiGraph:
        """The automaton as a ``networkx.MultiDiGraph`` (see the class docstring); built
        on first access for backend-made automata."""
        if self._graph is None:
            g = nx.MultiDiGraph()
            g.add_nodes_from(enumerate(self._nodes))
            g.add_edges_from((q, v, {"guard": guard})
                             for q, edges in enumerate(self._outgoing()) for guard, v in edges)
            self._nodes = [g.nodes[q] for q in range(self.n_states)]
            self._graph = g
        return self._graph

    def _outgoing(self) -> list[list[tuple[Formula, int]]]:
        if self._out is None:
            self._out = self._edge_factory()
            self._edge_factory = None
        return self._out

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        """Picklable state (process pools and dask pickle their arguments): the lazily
        built guards are materialised first; backend objects (Spot's automaton) are not
        kept."""
        self._outgoing()
        state = dict(self.__dict__)
        state["_edge_factory"] = None
        state["_cache"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    # ------------------------------------------------------------------ basics
    def __repr__(self) -> str:
        f = f", formula={str(self.formula)!r}" if self.formula is not None else ""
        return (f"Automaton(n_states={self.n_states}, acceptance={self.acceptance!r}, "
                f"atoms={sorted(self.atoms)}{f})")

    @property
    def n_edges(self) -> int:
        return sum(len(e) for e in self._outgoing())

    def is_accepting(self, q: int) -> bool:
        """``accepting`` of state ``q`` (Büchi and finite acceptance)."""
        return bool(self._nodes[q]["accepting"])

    def priority(self, q: int) -> int:
        """``priority`` of state ``q`` (parity acceptance, min even)."""
        return int(self._nodes[q]["priority"])

    def residual(self, q: int) -> Formula | None:
        """The residual formula of state ``q`` when the backend knows it, else ``None``."""
        return self._nodes[q].get("residual")

    @property
    def accepting_mask(self) -> np.ndarray:
        """Bool array ``(n_states,)`` of ``accepting`` (Büchi/finite); for parity, the
        states with an even priority."""
        if self.acceptance == "parity":
            return np.array([self.priority(q) % 2 == 0 for q in range(self.n_states)], dtype=bool)
        return np.array([self.is_accepting(q) for q in range(self.n_states)], dtype=bool)

    # ------------------------------------------------------------------ labels
    def label_mask(self, label: Iterable[str]) -> int:
        """The valuation mask of ``label`` (names outside ``atoms`` are ignored)."""
        if isinstance(label, str):
            raise TypeError(f"Expected an iterable of atom names, got the str {label!r} "
                            f"(write {{{label!r}}} for a single atom)")
        idx = self._index
        m = 0
        for a in label:
            i = idx.get(a)
            if i is not None:
                m |= 1 << i
        return m

    def _build_table(self) -> np.ndarray:
        k = len(self.atom_order)
        if k > MAX_DENSE_ATOMS:
            raise ValueError(f"Expected at most {MAX_DENSE_ATOMS} atoms for a dense table, got {k}")
        masks = np.arange(1 << k, dtype=np.int64)
        table = np.full((self.n_states, 1 << k), -1, dtype=np.int64)
        evaluated: dict[Formula, np.ndarray] = {}
        for q, edges in enumerate(self._outgoing()):
            for g, v in edges:
                hit = evaluated.get(g)
                if hit is None:
                    hit = g.evaluate_masks(self.atom_order, masks)
                    evaluated[g] = hit
                clash = hit & (table[q] >= 0)
                if clash.any():
                    m = int(np.flatnonzero(clash)[0])
                    raise ValueError(f"Expected a deterministic automaton, got state {q} with "
                                     f"two edges for the label {self._mask_label(m)}")
                table[q, hit] = v
            if (table[q] < 0).any():
                m = int(np.flatnonzero(table[q] < 0)[0])
                raise ValueError(f"Expected a complete automaton, got state {q} without an "
                                 f"edge for the label {self._mask_label(m)}")
        self._table = table
        return table

    def _mask_label(self, m: int) -> set[str]:
        return {a for i, a in enumerate(self.atom_order) if (m >> i) & 1}

    def valuation_table(self) -> np.ndarray:
        """Dense successor table ``(n_states, 2**len(atoms))``: ``table[q, m]`` is the
        successor of ``q`` on the valuation with mask ``m`` (see :attr:`atom_order`)."""
        if self._table is None:
            self._build_table()
        return self._table

    def _step_mask(self, q: int, m: int) -> int:
        if self._table is not None:
            return int(self._table[q, m])
        key = (q, m)
        hit = self._cache.get(key)
        if hit is None:
            label = self._mask_label(m)
            targets = [v for g, v in self._outgoing()[q] if g.evaluate(label)]
            if len(targets) != 1:
                raise ValueError(f"Expected exactly one edge from state {q} for the label "
                                 f"{sorted(label)}, got {len(targets)}")
            hit = targets[0]
            self._cache[key] = hit
        return hit

    def _check_state(self, q) -> int:
        if not isinstance(q, (int, np.integer)) or not 0 <= int(q) < self.n_states:
            raise ValueError(f"Expected a state in 0..{self.n_states - 1}, got {q!r}")
        return int(q)

    def step(self, q: int, label: Iterable[str]) -> int:
        """Successor of state ``q`` on ``label`` (an iterable of the true atom names;
        names outside :attr:`atoms` are ignored)."""
        q = self._check_state(q)
        return self._step_mask(q, self.label_mask(label))

    def run(self, word: Iterable[Iterable[str]], start: int | None = None) -> list[int]:
        """The states visited reading ``word`` from ``start`` (default: initial), including
        ``start``: a list of ``len(word) + 1`` states."""
        q = self.initial if start is None else self._check_state(start)
        out = [q]
        for label in word:
            q = self._step_mask(q, self.label_mask(label))
            out.append(q)
        return out

    def accepts_finite(self, word: Sequence[Iterable[str]]) -> bool:
        """For ``acceptance == "finite"``: whether the finite trace ``word`` is accepted."""
        if self.acceptance != "finite":
            raise ValueError(f"Expected an automaton with finite acceptance, got {self.acceptance!r}")
        return self.is_accepting(self.run(word)[-1])

    def transition_table(self, labels: Sequence[Iterable[str]]) -> np.ndarray:
        """Successors for a batch of labels: int array ``(n_states, len(labels))`` with
        ``table[q, j] = step(q, labels[j])``."""
        masks = np.array([self.label_mask(lab) for lab in labels], dtype=np.int64)
        if len(self.atom_order) <= MAX_DENSE_ATOMS:
            return self.valuation_table()[:, masks]
        out = np.empty((self.n_states, len(masks)), dtype=np.int64)
        for q in range(self.n_states):
            for j, m in enumerate(masks):
                out[q, j] = self._step_mask(q, int(m))
        return out

    def successors(self, q: int) -> list[tuple[Formula, int]]:
        """The outgoing edges of ``q`` as ``(guard, target)`` pairs."""
        return list(self._outgoing()[self._check_state(q)])

    # ------------------------------------------------------------------ sinks
    def accepting_sinks(self) -> frozenset[int]:
        """States from which every word is accepted (every continuation, for finite
        acceptance)."""
        return self._compute_sinks()[0]

    def rejecting_sinks(self) -> frozenset[int]:
        """States from which no word is accepted."""
        return self._compute_sinks()[1]

    def _digraph(self) -> nx.DiGraph:
        d = nx.DiGraph()
        d.add_nodes_from(range(self.n_states))
        if self._table is not None:
            pairs = np.unique(np.stack([np.repeat(np.arange(self.n_states),
                                                  self._table.shape[1]),
                                        self._table.reshape(-1)], axis=1), axis=0)
            d.add_edges_from(map(tuple, pairs.tolist()))
            return d
        for q, edges in enumerate(self._outgoing()):
            for g, v in edges:
                if g != FALSE:
                    d.add_edge(q, v)
        return d

    def _compute_sinks(self) -> tuple[frozenset[int], frozenset[int]]:
        if self._sinks is not None:
            return self._sinks
        d = self._digraph()
        n = self.n_states
        if self.acceptance == "finite":
            acc = self.accepting_mask
            good = {q for q in range(n) if acc[q]}
            bad = {q for q in range(n) if not acc[q]}
        else:
            good, bad = self._cycle_states(d)
        # States that can reach a "good" (resp. "bad") target.
        rev = d.reverse(copy=False)

        def can_reach(targets: set[int]) -> set[int]:
            seen = set(targets)
            stack = list(targets)
            while stack:
                u = stack.pop()
                for w in rev.successors(u):
                    if w not in seen:
                        seen.add(w)
                        stack.append(w)
            return seen

        reach_good = can_reach(good)
        reach_bad = can_reach(bad)
        all_states = set(range(n))
        self._sinks = (frozenset(all_states - reach_bad), frozenset(all_states - reach_good))
        return self._sinks

    def _cycle_states(self, d: nx.DiGraph) -> tuple[set[int], set[int]]:
        """States lying on an accepting cycle, and states lying on a rejecting cycle."""
        if self.acceptance == "buchi":
            acc = self.accepting_mask
            prio = {q: (0 if acc[q] else 1) for q in range(self.n_states)}
        else:
            prio = {q: self.priority(q) for q in range(self.n_states)}
        good: set[int] = set()
        bad: set[int] = set()
        for p in sorted(set(prio.values())):
            # A cycle whose least priority is p: inside the subgraph of priorities >= p,
            # a non-trivial SCC containing a state of priority p.
            sub = d.subgraph([q for q in d.nodes if prio[q] >= p])
            for comp in nx.strongly_connected_components(sub):
                if len(comp) == 1:
                    (u,) = comp
                    if not sub.has_edge(u, u):
                        continue
                if any(prio[q] == p for q in comp):
                    (good if p % 2 == 0 else bad).update(comp)
        return good, bad

    # ------------------------------------------------------------------ export
    def to_hoa(self) -> str:
        """HOA v1 text (states numbered as in :attr:`graph`), which Spot parses.

        Finite acceptance is written as Büchi acceptance over the accepting states with the
        extra header ``ltlrl-acceptance: finite`` (Spot's ``to_finite`` convention);
        parity as ``parity min even``.
        """
        aps = self.atom_order
        idx = {a: i for i, a in enumerate(aps)}
        lines = ["HOA: v1"]
        if self.formula is not None:
            lines.append(f'name: "{_hoa_escape(str(self.formula))}"')
        lines.append(f"States: {self.n_states}")
        lines.append(f"Start: {self.initial}")
        lines.append(f"AP: {len(aps)}" + "".join(f' "{_hoa_escape(a)}"' for a in aps))
        if self.acceptance == "parity":
            k = max(self.priority(q) for q in range(self.n_states)) + 1
            lines.append(f"acc-name: parity min even {k}")
            lines.append(f"Acceptance: {k} {parity_min_even_acceptance(k)}")
        else:
            if self.acceptance == "finite":
                lines.append("ltlrl-acceptance: finite")
            lines.append("acc-name: Buchi")
            lines.append("Acceptance: 1 Inf(0)")
        lines.append("properties: trans-labels explicit-labels state-acc deterministic complete")
        lines.append("--BODY--")
        for q in range(self.n_states):
            if self.acceptance == "parity":
                mark = f" {{{self.priority(q)}}}"
            else:
                mark = " {0}" if self.is_accepting(q) else ""
            lines.append(f"State: {q}{mark}")
            for g, v in self._outgoing()[q]:
                lines.append(f"[{_hoa_label(g, idx)}] {v}")
        lines.append("--END--")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_hoa(cls, text: str, *, complete: bool = True) -> Automaton:
        """Read a deterministic automaton with state-based Büchi (``Inf(0)``, ``t``, ``f``)
        or parity acceptance from HOA v1 text (as written by :meth:`to_hoa` or Spot).

        With ``complete=True`` missing edges go to a new rejecting sink. The header
        ``ltlrl-acceptance: finite`` marks finite acceptance. Raises ``ValueError``
        naming the line for anything else.
        """
        from .hoa import read_hoa

        return read_hoa(text, complete=complete)

    def to_dot(self) -> str:
        """Graphviz dot text: accepting states double circles (parity: the priority in the
        label), the initial state marked by an arrow from an invisible node."""
        lines = ["digraph automaton {", "  rankdir=LR;", '  node [shape=circle];',
                 '  __init [shape=point, style=invis];', f"  __init -> {self.initial};"]
        for q in range(self.n_states):
            label = str(q)
            if self.acceptance == "parity":
                p = self.priority(q)
                label += f"\\np={p}"
                shape = "doublecircle" if p % 2 == 0 else "circle"
            else:
                shape = "doublecircle" if self.is_accepting(q) else "circle"
            res = self.residual(q)
            tooltip = f', tooltip="{_dot_escape(str(res))}"' if res is not None else ""
            lines.append(f'  {q} [label="{label}", shape={shape}{tooltip}];')
        for q, edges in enumerate(self._outgoing()):
            for g, v in edges:
                lines.append(f'  {q} -> {v} [label="{_dot_escape(str(g))}"];')
        lines.append("}")
        return "\n".join(lines) + "\n"

    def to_text(self) -> str:
        """A human-readable listing of states, acceptance and edges."""
        reading = {"buchi": "infinite words, Büchi", "finite": "finite traces (LTLf)",
                   "parity": "infinite words, parity min even"}[self.acceptance]
        out = []
        if self.formula is not None:
            out.append(f"formula:    {self.formula}")
        out.append(f"acceptance: {self.acceptance} ({reading})")
        out.append(f"atoms:      {', '.join(self.atom_order) or '(none)'}")
        out.append(f"states:     {self.n_states} (initial {self.initial}), edges: {self.n_edges}")
        acc_sinks, rej_sinks = self.accepting_sinks(), self.rejecting_sinks()
        for q in range(self.n_states):
            tags = []
            if self.acceptance == "parity":
                tags.append(f"priority {self.priority(q)}")
            elif self.is_accepting(q):
                tags.append("accepting")
            if q == self.initial:
                tags.append("initial")
            if q in acc_sinks:
                tags.append("accepting sink")
            if q in rej_sinks:
                tags.append("rejecting sink")
            res = self.residual(q)
            line = f"state {q}" + (f" [{', '.join(tags)}]" if tags else "")
            if res is not None:
                line += f"  residual: {res}"
            out.append(line)
            for g, v in self._outgoing()[q]:
                out.append(f"  --[{g}]--> {v}")
        return "\n".join(out)


def _hoa_escape(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _dot_escape(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _hoa_label(g: Formula, idx: dict[str, int]) -> str:
    op = g.op
    if op == "true":
        return "t"
    if op == "false":
        return "f"
    if op == "ap":
        return str(idx[g.name])
    if op == "!":
        return "!" + _hoa_atomic(g.args[0], idx)
    if op == "&":
        return "&".join(_hoa_atomic(a, idx) for a in g.args)
    if op == "|":
        return " | ".join(_hoa_atomic(a, idx) for a in g.args)
    a, b = g.args
    if op == "->":
        return _hoa_label(Or(Not(a), b), idx)
    if op == "<->":
        return _hoa_label(Or(And(a, b), And(Not(a), Not(b))), idx)
    if op == "^":
        return _hoa_label(Or(And(a, Not(b)), And(Not(a), b)), idx)
    raise ValueError(f"Expected a propositional guard, got {g}")  # pragma: no cover


def _hoa_atomic(g: Formula, idx: dict[str, int]) -> str:
    s = _hoa_label(g, idx)
    if g.op in ("ap", "true", "false", "!"):
        return s
    return f"({s})"

