"""Automatic reach-avoid decomposition of a task automaton (thesis section 4.3, made automatic).

The thesis decomposes its chapter-4 task by hand into *Task 1* (Eq. 4.31, reach ``r1`` or
``r2`` avoiding ``o``) and *Task 2* (Eq. 4.32, reach ``r3`` avoiding ``o``), and lists the
automatic decomposition as future work (section 4.6). Here it is read off the automaton:

1. The *target set* ``R`` (:func:`recurrent_targets`):

   - the accepting states, for finite (LTLf) semantics (the episode may stop there);
   - the accepting states that lie on a cycle, for Büchi acceptance (for a co-safe task the
     accepting sinks; for ``G F a`` the state that has just read ``a``);
   - the states of even priority ``p`` on a cycle through priorities ``>= p``, for parity
     acceptance (parity *min even*, see :mod:`ltlrl.ltl`).

2. Every automaton state ``q`` gets a *distance to acceptance* ``d(q)``
   (:func:`distance_to_acceptance`): the shortest path to ``R`` in the automaton graph where a
   letter costs the number of atoms it makes true (at least 1), so a path counts *events*. A
   plain step count would let the letter ``{r1, r3}`` (both regions at once, which no cell of
   the chapter-4 world carries) short-cut the task and make ``r1`` alone look useless; with
   event counting ``d = 2, 1, 0`` along ``q0 -r1-> q1 -r3-> accept``, as the thesis reads it.

3. A letter makes *progress* from ``q`` when it takes ``q`` strictly closer to ``R``:
   ``d(step(q, l)) < h(q)``, where ``h(q) = min_l cost(l) + d(step(q, l))`` is the cost of
   (re-)entering ``R`` in at least one step. Outside ``R``, ``h(q) = d(q)``; on ``R`` (a Büchi
   state that must be revisited, an LTLf accepting state the trace may leave) the progress
   letters are those that stay in / return to ``R`` at once.

4. The set of progress letters of ``q`` is brought to a minimal disjunctive normal form
   (prime implicants, Quine-McCluskey, then essential primes and a deterministic greedy
   cover) over the atoms the guards leaving ``q`` mention; each disjunct (a cube of literals)
   is one :class:`ReachAvoid` subtask: its ``goal`` is the cube, its ``avoid`` the union of
   the guards from ``q`` into a rejecting sink (minimal DNF; ``false`` if none), its ``target``
   the state reached on the smallest letter satisfying the cube (its positive literals only).

For the chapter-4 task ``(F(r1 & F r3) | F(r2 & F r3)) & G !o`` (either semantics) the initial
state has the two subtasks ``r1 & !o`` and ``r2 & !o`` (Task 1), the state after ``r1`` or
``r2`` the single subtask ``r3 & !o`` (Task 2), and both avoid ``o``.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np



__all__ = ["ReachAvoid", "decompose", "distance_to_acceptance", "minimal_dnf",
           "recurrent_targets", "MAX_GUARD_ATOMS"]

#: The DNF of the progress guard of a state is computed from its truth table over the atoms its
#: outgoing guards mention; more atoms than this is refused with a clear error.
MAX_GUARD_ATOMS = 14


@dataclass(frozen=True)
class ReachAvoid:
    """One reach-avoid subtask of an automaton state (thesis Eqs. 4.31-4.32).

    Attributes:
        source: the automaton state the subtask belongs to.
        target: the automaton state one step closer to acceptance that the goal leads to (the
            state reached on the smallest label satisfying ``goal``).
        goal: a propositional ``Formula``, a conjunction of literals (one disjunct of the
            minimal DNF of the progress guard of ``source``). The *goal cells* of an MDP are
            the states whose label satisfies it.
        avoid: a propositional ``Formula``, the guard that takes ``source`` into a rejecting
            sink (``false`` when no letter does).
    """

    source: int
    target: int
    goal: object
    avoid: object

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}: reach {self.goal}, avoid {self.avoid}"


# ------------------------------------------------------------------------------ distances
def _on_cycle(graph: nx.MultiDiGraph, nodes: Iterable[int]) -> set[int]:
    """Nodes of ``graph`` (restricted to ``nodes``) that lie on a cycle of that subgraph."""
    sub = graph.subgraph(list(nodes))
    out: set[int] = set()
    for comp in nx.strongly_connected_components(sub):
        if len(comp) > 1:
            out |= {int(c) for c in comp}
        else:
            (c,) = tuple(comp)
            if sub.has_edge(c, c):
                out.add(int(c))
    return out


def recurrent_targets(automaton) -> frozenset[int]:
    """The automaton states that count as "accepted" for the distance of :func:`decompose`.

    Finite semantics: the accepting states. Büchi: accepting states on a cycle. Parity (min
    even): states of even priority ``p`` on a cycle through states of priority ``>= p``.
    """
    g = automaton.graph
    acc = automaton.acceptance
    if acc == "finite":
        return frozenset(int(q) for q, a in g.nodes(data="accepting") if a)
    if acc == "buchi":
        return frozenset(_on_cycle(g, [q for q, a in g.nodes(data="accepting") if a]))
    if acc == "parity":
        prio = {int(q): int(p) for q, p in g.nodes(data="priority")}
        out: set[int] = set()
        for p in sorted({p for p in prio.values() if p % 2 == 0}):
            cyc = _on_cycle(g, [q for q, pq in prio.items() if pq >= p])
            out |= {q for q in cyc if prio[q] == p}
        return frozenset(out)
    raise ValueError(f"Expected automaton acceptance 'finite', 'buchi' or 'parity', got {acc!r}")


class _Letters:
    """Per automaton state: the atoms its outgoing guards mention, the successor and the cost
    (number of true atoms, at least 1) of every letter over those atoms."""

    def __init__(self, automaton):
        self.atoms: list[list[str]] = []
        self.nxt: list[np.ndarray] = []
        self.cost: list[np.ndarray] = []
        for q in range(automaton.n_states):
            atoms = sorted({a for _, _, gd in automaton.graph.out_edges(q, data="guard")
                            if gd is not None for a in gd.atoms})
            if len(atoms) > MAX_GUARD_ATOMS:
                raise ValueError(
                    f"Expected at most {MAX_GUARD_ATOMS} atoms in the guards leaving automaton "
                    f"state {q}, got {len(atoms)} ({', '.join(atoms)})")
            m = np.arange(1 << len(atoms))
            ones = np.zeros(m.shape, dtype=np.int64)
            for i in range(len(atoms)):
                ones += (m >> i) & 1
            self.atoms.append(atoms)
            self.nxt.append(np.array(
                [automaton.step(q, [a for i, a in enumerate(atoms) if k >> i & 1])
                 for k in range(1 << len(atoms))], dtype=np.int64))
            self.cost.append(np.maximum(ones, 1).astype(np.float64))


def _distances(automaton, letters: _Letters) -> np.ndarray:
    n = automaton.n_states
    pred: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for q in range(n):
        best: dict[int, float] = {}
        for v, c in zip(letters.nxt[q].tolist(), letters.cost[q].tolist()):
            if c < best.get(v, np.inf):
                best[v] = c
        for v, c in best.items():
            pred[v].append((q, c))
    dist = np.full(n, np.inf)
    heap = []
    for q in sorted(recurrent_targets(automaton)):
        dist[q] = 0.0
        heap.append((0.0, q))
    heapq.heapify(heap)
    while heap:
        dv, v = heapq.heappop(heap)
        if dv > dist[v]:
            continue
        for u, c in pred[v]:
            if dv + c < dist[u]:
                dist[u] = dv + c
                heapq.heappush(heap, (dv + c, u))
    return dist


def distance_to_acceptance(automaton) -> np.ndarray:
    """Event-counting distance from each automaton state to :func:`recurrent_targets`.

    The shortest path in the automaton graph where a letter costs the number of atoms it makes
    true (at least 1); see the module docstring. Returns a float array ``(n_states,)``: ``0``
    on the targets, ``inf`` where none is reachable (rejecting sinks).
    """
    return _distances(automaton, _Letters(automaton))


# ------------------------------------------------------------------------------ minimal DNF
def _prime_implicants(ones: set[int], k: int) -> list[tuple[int, int]]:
    """Prime implicants of the Boolean function with on-set ``ones`` over ``k`` variables.

    A cube is ``(value, care)``: bit ``i`` of ``care`` set means variable ``i`` is fixed to bit
    ``i`` of ``value``. Quine-McCluskey merging of cubes that differ in one cared-for bit.
    """
    full = (1 << k) - 1
    current = {(m, full) for m in ones}
    primes: set[tuple[int, int]] = set()
    while current:
        merged: set[tuple[int, int]] = set()
        used: set[tuple[int, int]] = set()
        by_care: dict[int, list[int]] = {}
        for v, c in current:
            by_care.setdefault(c, []).append(v)
        for c, values in by_care.items():
            vs = set(values)
            for v in values:
                bits = c
                while bits:
                    b = bits & -bits
                    bits ^= b
                    if not v & b and (v | b) in vs:
                        merged.add((v, c & ~b))
                        used.add((v, c))
                        used.add((v | b, c))
        primes |= current - used
        current = merged
    return sorted(primes, key=lambda vc: (-bin(~vc[1] & full).count("1"), vc[1], vc[0]))


def _cover(ones: set[int], primes: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """A small set of primes covering ``ones``: the essential primes, then greedy."""
    covers = {p: {m for m in ones if m & p[1] == p[0]} for p in primes}
    chosen: list[tuple[int, int]] = []
    left = set(ones)
    for m in sorted(ones):
        having = [p for p in primes if m in covers[p]]
        if len(having) == 1 and having[0] not in chosen:
            chosen.append(having[0])
    for p in chosen:
        left -= covers[p]
    while left:
        best = max(primes, key=lambda p: (len(covers[p] & left), -bin(p[1]).count("1")))
        chosen.append(best)
        left -= covers[best]
    return chosen


def _quote(atom: str) -> str:
    """``atom`` in Spot's syntax, as ltlrl.ltl prints it (bare or quoted and escaped)."""
    from ltlrl.ltl.formula import ap

    return str(ap(atom))


def _cube_text(cube: tuple[int, int], atoms: Sequence[str]) -> str:
    value, care = cube
    lits = [(_quote(a) if value >> i & 1 else "!" + _quote(a))
            for i, a in enumerate(atoms) if care >> i & 1]
    return " & ".join(lits) if lits else "true"


def _minimal_cubes(truth: np.ndarray, atoms: Sequence[str]) -> list[tuple[int, int]]:
    ones = {int(m) for m in np.flatnonzero(truth)}
    if not ones:
        return []
    return _cover(ones, _prime_implicants(ones, len(atoms)))


def minimal_dnf(truth: np.ndarray, atoms: Sequence[str]) -> list[str]:
    """Disjuncts (Spot syntax) of a minimal DNF of the function with truth table ``truth``.

    ``truth`` has shape ``(2 ** len(atoms),)``; entry ``m`` is the value on the label that
    holds atom ``atoms[i]`` iff bit ``i`` of ``m`` is set. ``[]`` means ``false``, ``["true"]``
    means ``true``.
    """
    truth = np.asarray(truth, dtype=bool)
    if truth.shape != (1 << len(atoms),):
        raise ValueError(f"Expected a truth table of shape ({1 << len(atoms)},), "
                         f"got {truth.shape}")
    return [_cube_text(c, atoms) for c in _minimal_cubes(truth, atoms)]


def parse(text: str):
    """``ltlrl.ltl.parse``, imported on first use."""
    from ltlrl.ltl import parse as _parse

    return _parse(text)


def _formula_of(disjuncts: list[str]):
    if not disjuncts:
        return parse("false")
    if len(disjuncts) == 1:
        return parse(disjuncts[0])
    return parse(" | ".join(f"({d})" if "&" in d else d for d in disjuncts))


# ------------------------------------------------------------------------------ decompose
def decompose(automaton) -> dict[int, tuple[ReachAvoid, ...]]:
    """Reach-avoid subtasks of every automaton state that is not a sink (thesis section 4.3).

    See the module docstring for the construction. Returns ``{q: (ReachAvoid, ...)}`` for every
    state ``q`` outside ``automaton.accepting_sinks() | automaton.rejecting_sinks()``; the
    subtasks of ``q`` are ordered as the cubes of its minimal DNF (fewest literals first).
    Works for finite, Büchi and parity automata.
    """
    letters = _Letters(automaton)
    d = _distances(automaton, letters)
    rejecting = set(automaton.rejecting_sinks())
    sinks = set(automaton.accepting_sinks()) | rejecting
    rej = np.array(sorted(rejecting), dtype=np.int64)
    out: dict[int, tuple[ReachAvoid, ...]] = {}
    for q in range(automaton.n_states):
        if q in sinks:
            continue
        atoms, nxt, cost = letters.atoms[q], letters.nxt[q], letters.cost[q]
        h = float(np.min(cost + d[nxt]))
        if not np.isfinite(h):
            out[q] = ()
            continue
        progress = d[nxt] < h
        avoid = _formula_of(minimal_dnf(np.isin(nxt, rej), atoms))
        subtasks = []
        for cube in _minimal_cubes(progress, atoms):
            target = int(nxt[cube[0] & cube[1]])
            subtasks.append(ReachAvoid(source=q, target=target,
                                       goal=parse(_cube_text(cube, atoms)), avoid=avoid))
        out[q] = tuple(subtasks)
    return out
