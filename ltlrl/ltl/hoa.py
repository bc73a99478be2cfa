"""Reading HOA v1 (the Hanoi Omega-Automata format) into :class:`Automaton`.

Supported: explicit edge labels, one initial state, state-based acceptance ``t``, ``f``,
``Inf(0)`` (Büchi, or finite with the header ``ltlrl-acceptance: finite``) and parity min
even (``Inf(0) | (Fin(1) & ...)``; a state's priority is its least colour, or ``n`` for a
state without colour under ``n`` colours). This covers
what :meth:`Automaton.to_hoa` writes and what Spot writes for deterministic state-based
automata. Anything else is a ``ValueError`` naming the problem and the offset in the text.
"""

from __future__ import annotations

import re

import networkx as nx
import numpy as np

from .boolean import guard_from_truth
from .formula import FALSE, TRUE, And, Formula, Not, Or, ap

__all__ = ["read_hoa"]

_TOKEN = re.compile(r"""
    (?P<space>\s+|/\*.*?\*/)
  | (?P<header>[A-Za-z_][A-Za-z0-9_-]*:)
  | (?P<string>"(?:[^"\\]|\\.)*")
  | (?P<int>\d+)
  | (?P<sep>--BODY--|--END--|--ABORT--)
  | (?P<ident>[A-Za-z_@][A-Za-z0-9_-]*)
  | (?P<punct>[\[\]{}()!&|])
""", re.VERBOSE | re.DOTALL)


def _tokens(text: str) -> list[tuple[str, str, int]]:
    out = []
    pos = 0
    n = len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        if m is None:
            raise ValueError(f"Expected a HOA token, got {text[pos:pos + 10]!r} at offset {pos}")
        kind = m.lastgroup
        if kind != "space":
            out.append((kind, m.group(), pos))
        pos = m.end()
    out.append(("eof", "", n))
    return out


def _unquote(s: str) -> str:
    return re.sub(r"\\(.)", r"\1", s[1:-1])


class _HOAParser:
    def __init__(self, text: str) -> None:
        self.toks = _tokens(text)
        self.i = 0

    def peek(self):
        return self.toks[self.i]

    def take(self):
        t = self.toks[self.i]
        self.i += 1
        return t

    def expect(self, kind: str, value: str | None = None):
        t = self.take()
        if t[0] != kind or (value is not None and t[1] != value):
            want = value if value is not None else kind
            raise ValueError(f"Expected {want!r} in HOA text, got {t[1] or 'the end'!r} at "
                             f"offset {t[2]}")
        return t

    # label expression: or-expr
    def label(self, aps: list[Formula]) -> Formula:
        left = self.label_and(aps)
        parts = [left]
        while self.peek()[1] == "|":
            self.take()
            parts.append(self.label_and(aps))
        return Or(*parts) if len(parts) > 1 else left

    def label_and(self, aps: list[Formula]) -> Formula:
        parts = [self.label_not(aps)]
        while self.peek()[1] == "&":
            self.take()
            parts.append(self.label_not(aps))
        return And(*parts) if len(parts) > 1 else parts[0]

    def label_not(self, aps: list[Formula]) -> Formula:
        t = self.take()
        if t[1] == "!":
            return Not(self.label_not(aps))
        if t[1] == "(":
            inner = self.label(aps)
            self.expect("punct", ")")
            return inner
        if t[0] == "ident" and t[1] == "t":
            return TRUE
        if t[0] == "ident" and t[1] == "f":
            return FALSE
        if t[0] == "int":
            k = int(t[1])
            if k >= len(aps):
                raise ValueError(f"Expected an AP index below {len(aps)}, got {k} at offset {t[2]}")
            return aps[k]
        raise ValueError(f"Expected a label expression, got {t[1]!r} at offset {t[2]}")

    def acc_sets(self) -> list[int]:
        self.expect("punct", "{")
        sets = []
        while self.peek()[1] != "}":
            sets.append(int(self.expect("int")[1]))
        self.take()
        return sets


def read_hoa(text: str, *, complete: bool = True, atoms=(), formula: Formula | None = None,
             finite: bool = False, backend: str | None = None):
    """Parse HOA v1 ``text`` into an :class:`~ltlrl.ltl.automaton.Automaton` (see the
    module docstring for the supported subset).

    ``atoms`` are added to the automaton's atoms, ``formula`` (else the ``name:`` header
    when it parses) is recorded, ``finite=True`` forces finite acceptance."""
    from .automaton import Automaton

    if not isinstance(text, str):
        raise TypeError(f"Expected HOA text as str, got {type(text).__name__}")
    p = _HOAParser(text)
    head = _read_header(p)
    kind = _acceptance_kind(head)
    aps = [ap(a) for a in head["ap_names"]]
    marks, edges = _read_body(p, aps)
    n_states = _check_states(head["n_states"], marks, edges)
    attrs = _state_attrs(kind, marks, n_states, head["n_sets"])
    if complete:
        _complete_with_sink(kind, head["ap_names"], edges, attrs, n_states)
    g = nx.MultiDiGraph()
    for q in range(len(attrs)):
        g.add_node(q, **attrs[q])
    for q in range(len(attrs)):
        for guard, v in edges[q]:
            g.add_edge(q, v, guard=guard)
    finite = finite or head["finite"]
    acceptance = "parity" if kind == "parity" else ("finite" if finite else "buchi")
    if formula is None and head["name"] is not None:
        try:
            from .parser import parse

            formula = parse(head["name"])
        except ValueError:
            formula = None
    return Automaton(g, initial=head["start"][0], atoms=set(head["ap_names"]) | set(atoms),
                     acceptance=acceptance, formula=formula, backend=backend)


def _read_header(p: _HOAParser) -> dict:
    """The header up to ``--BODY--``: states, start, AP names, acceptance, name."""
    p.expect("header", "HOA:")
    version = p.take()
    if version[1] != "v1":
        raise ValueError(f"Expected HOA version v1, got {version[1]!r}")
    head: dict = {"n_states": None, "start": [], "ap_names": [], "acc_text": None,
                  "n_sets": None, "finite": False, "name": None}
    while p.peek()[0] != "sep":
        h = p.expect("header")[1]
        values = []
        while p.peek()[0] not in ("header", "sep", "eof"):
            values.append(p.take())
        if h == "States:":
            head["n_states"] = int(values[0][1])
        elif h == "Start:":
            if len(values) != 1:
                raise ValueError(f"Expected one initial state, got {' '.join(v[1] for v in values)!r}")
            head["start"].append(int(values[0][1]))
        elif h == "AP:":
            head["ap_names"] = [_unquote(v[1]) for v in values[1:]]
            if len(head["ap_names"]) != int(values[0][1]):
                raise ValueError(f"Expected {values[0][1]} AP names, got "
                                 f"{len(head['ap_names'])}")
        elif h == "Acceptance:":
            head["n_sets"] = int(values[0][1])
            head["acc_text"] = "".join(v[1] for v in values[1:])
        elif h == "ltlrl-acceptance:":
            head["finite"] = bool(values) and values[0][1] == "finite"
        elif h == "name:" and values:
            head["name"] = _unquote(values[0][1])
        elif h == "Alias:":
            raise ValueError("Expected no Alias: header (aliases are not supported)")
    p.expect("sep", "--BODY--")
    if len(head["start"]) != 1:
        raise ValueError(f"Expected exactly one Start: state, got {len(head['start'])}")
    if head["acc_text"] is None:
        raise ValueError("Expected an Acceptance: header, got none")
    return head


def _acceptance_kind(head: dict) -> str:
    """``"all"`` (``t``), ``"none"`` (``f``), ``"buchi"`` or ``"parity"`` (min even)."""
    from .automaton import parity_min_even_acceptance

    acc_text, n_sets = head["acc_text"], head["n_sets"]
    if acc_text == "t":
        return "all"
    if acc_text == "f":
        return "none"
    if acc_text == "Inf(0)":
        return "buchi"
    if acc_text == parity_min_even_acceptance(n_sets).replace(" ", ""):
        return "parity"
    raise ValueError(f"Expected Büchi (Inf(0)), t, f or parity min even acceptance, got "
                     f"{n_sets} {acc_text}")


def _read_body(p: _HOAParser, aps: list[Formula]
               ) -> tuple[dict[int, list[int]], dict[int, list[tuple[Formula, int]]]]:
    """The states up to ``--END--``: acceptance marks and labelled edges per state."""
    marks: dict[int, list[int]] = {}
    edges: dict[int, list[tuple[Formula, int]]] = {}
    while p.peek()[1] == "State:":
        p.take()
        if p.peek()[1] == "[":
            raise ValueError(f"Expected a state without a label, got a state label at offset "
                             f"{p.peek()[2]}")
        q = int(p.expect("int")[1])
        if p.peek()[0] == "string":
            p.take()
        marks[q] = p.acc_sets() if p.peek()[1] == "{" else []
        out = edges.setdefault(q, [])
        while True:
            t = p.peek()
            if t[1] == "[":
                p.take()
                guard = p.label(aps)
                p.expect("punct", "]")
                dst = p.take()
                if dst[0] != "int":
                    raise ValueError(f"Expected a target state, got {dst[1]!r} at offset {dst[2]}")
                if p.peek()[1] == "{":
                    raise ValueError(f"Expected state-based acceptance, got an edge mark at "
                                     f"offset {p.peek()[2]}")
                out.append((guard, int(dst[1])))
            elif t[0] == "int":
                raise ValueError(f"Expected an explicit edge label '[...]', got an implicit "
                                 f"label at offset {t[2]}")
            else:
                break
    p.expect("sep", "--END--")
    return marks, edges


def _check_states(n_states: int | None, marks: dict, edges: dict) -> int:
    """The number of states (``States:``, else from the body), every state and target in
    range; fills states without edges or marks."""
    if n_states is None:
        n_states = (max(edges) + 1) if edges else 0
    if n_states == 0:
        raise ValueError("Expected at least one state, got none")
    for q in range(n_states):
        edges.setdefault(q, [])
        marks.setdefault(q, [])
    for q in edges:
        if q >= n_states:
            raise ValueError(f"Expected states 0..{n_states - 1}, got State: {q}")
    for q in range(n_states):
        for _, v in edges[q]:
            if not 0 <= v < n_states:
                raise ValueError(f"Expected a target state in 0..{n_states - 1}, got {v} "
                                 f"(state {q})")
    return n_states


def _state_attrs(kind: str, marks: dict, n_states: int, n_sets: int) -> dict[int, dict]:
    attrs: dict[int, dict] = {}
    for q in range(n_states):
        m = marks[q]
        if kind == "parity":
            # Parity min even: only the least colour of a state matters; a state without a
            # colour behaves as the colour n_sets (the condition seen with no colour).
            attrs[q] = {"priority": int(min(m)) if m else int(n_sets)}
        elif kind == "buchi":
            attrs[q] = {"accepting": 0 in m}
        else:
            attrs[q] = {"accepting": kind == "all"}
    return attrs


def _complete_with_sink(kind: str, ap_names: list[str], edges: dict, attrs: dict,
                        n_states: int) -> None:
    """Send the letters no edge covers to a new rejecting sink (in place)."""
    from .automaton import MAX_DENSE_ATOMS

    if len(ap_names) > MAX_DENSE_ATOMS:
        return
    sink = None
    order = tuple(sorted(ap_names))
    masks = np.arange(1 << len(order), dtype=np.int64)
    for q in range(n_states):
        covered = np.zeros(len(masks), dtype=bool)
        for guard, _ in edges[q]:
            covered |= guard.evaluate_masks(order, masks)
        if not covered.all():
            if sink is None:
                sink = n_states
                attrs[sink] = ({"priority": 1} if kind == "parity" else {"accepting": False})
                edges[sink] = [(TRUE, sink)]
            edges[q].append((guard_from_truth(order, ~covered), sink))
