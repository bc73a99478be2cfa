"""Oracles shared by the ltl tests: Spot (language equivalence through HOA) and an exact
DFA-equivalence check for finite-trace automata.

How finite semantics is compared with Spot (documented in docs/ltl.md): a DFA ``A`` over
atoms ``AP`` is lifted to a Büchi automaton over ``AP + {alive}`` -- ``q --[g & alive]-->
q'`` for every edge, ``q --[!alive]--> END`` for accepting ``q``, ``END`` accepting with a
``!alive`` self-loop, and a fresh initial copy of the initial state without the ``!alive``
exit (LTLf traces are non-empty). ``A`` accepts the trace ``w`` iff the lifted automaton
accepts ``(w & alive) (!alive)^omega``, which is exactly how ``spot.from_ltlf`` encodes
LTLf, so ``spot.are_equivalent(lift(A), spot.translate(spot.from_ltlf(f)))`` decides
whether ``A`` is the LTLf automaton of ``f`` -- independently of ``spot.to_finite``.
"""

from __future__ import annotations

import itertools
from collections import deque

from ltlrl.ltl import Automaton
from ltlrl.ltl.automaton import _hoa_escape, _hoa_label

THESIS_TASK = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"


def lift_finite_to_buchi_hoa(aut: Automaton, alive: str = "alive") -> str:
    """HOA of the Büchi automaton over atoms + alive accepting (w & alive)(!alive)^omega
    for the finite traces w accepted by ``aut`` (see the module docstring)."""
    assert aut.acceptance == "finite"
    aps = list(aut.atom_order) + [alive]
    idx = {a: i for i, a in enumerate(aps)}
    al = len(aps) - 1
    n = aut.n_states
    end, start = n, n + 1
    lines = ["HOA: v1", f"States: {n + 2}", f"Start: {start}",
             f"AP: {len(aps)}" + "".join(f' "{_hoa_escape(a)}"' for a in aps),
             "acc-name: Buchi", "Acceptance: 1 Inf(0)",
             "properties: trans-labels explicit-labels state-acc", "--BODY--"]
    for q in range(n):
        lines.append(f"State: {q}")
        for g, v in aut.successors(q):
            lines.append(f"[({_hoa_label(g, idx)}) & {al}] {v}")
        if aut.is_accepting(q):
            lines.append(f"[!{al}] {end}")
    lines.append(f"State: {end} {{0}}")
    lines.append(f"[!{al}] {end}")
    lines.append(f"State: {start}")
    for g, v in aut.successors(aut.initial):
        lines.append(f"[({_hoa_label(g, idx)}) & {al}] {v}")
    lines.append("--END--")
    return "\n".join(lines) + "\n"


def all_labels(atoms) -> list[frozenset[str]]:
    atoms = sorted(atoms)
    return [frozenset(a for a, bit in zip(atoms, bits) if bit)
            for bits in itertools.product((0, 1), repeat=len(atoms))]


def dfa_counterexample(a: Automaton, b: Automaton):
    """Exact equivalence of two finite-acceptance automata by breadth-first search of
    their product over all valuations of the union of their atoms. Returns ``None`` when
    they accept the same non-empty traces, else a shortest distinguishing trace."""
    assert a.acceptance == b.acceptance == "finite"
    labels = all_labels(a.atoms | b.atoms)
    ta, tb = a.transition_table(labels), b.transition_table(labels)
    start = (a.initial, b.initial)
    parent = {start: None}
    queue = deque([start])
    while queue:
        p, q = queue.popleft()
        for j in range(len(labels)):
            nxt = (int(ta[p, j]), int(tb[q, j]))
            if nxt in parent:
                continue
            parent[nxt] = ((p, q), j)
            if a.is_accepting(nxt[0]) != b.is_accepting(nxt[1]):
                word = []
                cur = nxt
                while parent[cur] is not None:
                    cur, jj = parent[cur]
                    word.append(set(labels[jj]))
                return word[::-1]
            queue.append(nxt)
    return None


def assert_residuals_are_state_languages(aut: Automaton, spec: str) -> None:
    """Every state's ``residual`` formula has, by Spot, the language of the automaton started
    in that state (infinite words; ``aut`` imported through its HOA)."""
    import spot

    hoa = aut.to_hoa()
    for q in range(aut.n_states):
        a = spot.automaton(hoa)
        a.set_init_state(q)
        res = aut.residual(q)
        assert spot.are_equivalent(a, spot.translate(str(res))), (spec, q, str(res))


def spot_equivalent(aut: Automaton, spot_formula) -> bool:
    """Language equivalence (infinite words) of ``aut`` with Spot's automaton of
    ``spot_formula``, importing ``aut`` through its HOA."""
    import spot

    ours = spot.automaton(aut.to_hoa())
    # spot.translate simplifies the formula object it is given *in place* (for infinite
    # words), so hand it a copy: the caller may still need the formula as written.
    f = spot.formula(str(spot_formula))
    if not ours.is_deterministic():
        return spot.are_equivalent(ours, spot.translate(f))
    # L(ours) = L(f) iff ours meets no word of !f and its complement (the dual of a
    # deterministic automaton, cheap) none of f: no complementation of Spot's automata
    # (spot.are_equivalent complements both sides, slow for large parity automata)
    return (not ours.intersects(spot.translate(spot.formula.Not(f)))
            and not spot.dualize(ours).intersects(
                spot.translate(spot.formula(str(spot_formula)))))


def spot_finite_equivalent(aut: Automaton, spot_formula) -> bool:
    """Equivalence of the finite-trace automaton ``aut`` with Spot's LTLf reading of
    ``spot_formula`` (lifting, see the module docstring)."""
    import spot

    alive = "alive"
    while alive in aut.atoms:
        alive += "_"
    ours = spot.automaton(lift_finite_to_buchi_hoa(aut, alive))
    ref = spot.translate(spot.from_ltlf(spot.formula(str(spot_formula)), alive))
    return spot.are_equivalent(ours, ref)
