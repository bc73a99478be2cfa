"""``translate``: LTL formula -> deterministic automaton, with a choice of reading and
backend (thesis, chapter 2; the task automaton of chapter 4).

``semantics="infinite"``
    LTL over infinite words, what Storm and PRISM check: Büchi acceptance when the formula
    is recognisable by a deterministic Büchi automaton, else parity (min even).
``semantics="finite"``
    LTLf (De Giacomo and Vardi), LTL over finite, non-empty traces: a DFA whose accepting
    states mean "the trace read so far satisfies the formula"; ``X`` is the weak next and
    ``X[!]`` the strong next, as in ``spot.from_ltlf``.

Backends: ``"spot"`` (every LTL formula), ``"builtin"`` (formula progression and
minimisation; co-safe/safety fragment for infinite words, all of LTLf), ``"auto"``
(Spot when importable, else builtin).
"""

from __future__ import annotations

import sys
import warnings
from contextlib import contextmanager
from functools import lru_cache
from typing import NamedTuple

from .automaton import Automaton
from .errors import LargeAutomatonWarning, shorten
from .formula import Formula
from .parser import MAX_DEPTH, parse
from .spot_backend import is_available, translate_spot  # imports Spot only when used

__all__ = ["translate", "size_estimate", "SizeEstimate", "SEMANTICS", "BACKENDS",
           "WARN_LOG2_ENTRIES"]

SEMANTICS = ("infinite", "finite")
BACKENDS = ("auto", "spot", "builtin")

#: ``parse`` of the texts translated lately (formulas are immutable, so sharing one parse is
#: safe; malformed texts raise and are not cached)
_parse_text = lru_cache(maxsize=1024)(parse)


def translate(spec: str | Formula, *, semantics: str = "infinite",
              backend: str = "auto") -> Automaton:
    """Translate ``spec`` (LTL text in Spot syntax or a :class:`Formula`) into a
    deterministic, complete :class:`Automaton` over ``spec``'s atoms.

    Raises :class:`LTLSyntaxError` for malformed text, :class:`BackendNotAvailableError`
    for ``backend="spot"`` without Spot, :class:`SpotError` when Spot fails (e.g. more
    than 32 acceptance sets), :class:`UnsupportedFormulaError` when the builtin backend
    cannot translate the formula, ``ValueError`` for unknown options. Warns
    (:class:`LargeAutomatonWarning`) before a translation that :func:`size_estimate`
    predicts to have at least ``2**WARN_LOG2_ENTRIES`` table entries.
    """
    if semantics not in SEMANTICS:
        raise ValueError(f"Expected semantics 'infinite' or 'finite', got {semantics!r}")
    if backend not in BACKENDS:
        raise ValueError(f"Expected backend 'auto', 'spot' or 'builtin', got {backend!r}")
    if isinstance(spec, str):
        formula = _parse_text(spec)
    elif isinstance(spec, Formula):
        formula = spec
    else:
        formula = parse(spec)  # raises the TypeError naming the type
    if backend == "auto":
        backend = "spot" if is_available() else "builtin"
    with _deep_recursion():
        _warn_if_large(formula, semantics)
        if backend == "spot":
            return translate_spot(formula, semantics)
        from .builtin import translate_builtin

        return translate_builtin(formula, semantics)


#: translate() warns (LargeAutomatonWarning) when size_estimate predicts a successor table
#: (states x letters) of at least 2**WARN_LOG2_ENTRIES entries. Measured (2 cores, load
#: 3.5): ``F p0 & ... & F p{n-1}`` with n = 10 (2**20 entries) takes 1.3-1.9 s with Spot
#: and 3.7-4.2 s builtin, n = 11 (2**22) 5-7 s and 15-17 s, n = 12 (2**24) over 60 s.
WARN_LOG2_ENTRIES = 22


class SizeEstimate(NamedTuple):
    """A rough prediction of a formula's deterministic automaton (see
    :func:`size_estimate`): ``2**states_log2`` states over ``2**atoms`` letters, a
    successor table of ``2**entries_log2`` entries."""

    states_log2: int
    atoms: int
    entries_log2: int


def size_estimate(spec: str | Formula, *, semantics: str = "infinite") -> SizeEstimate:
    """Predict the size of the automaton of ``spec`` from its top-level Boolean structure.

    After negation normal form, the formula is a positive Boolean combination of temporal
    parts (as the builtin backend splits it). Each part counts one bit of state, except
    that parts which cannot all be pending at once collapse: in a conjunction, the
    safety parts (``G``, ``R``, ``W``) together count as one (once one fails, all is
    lost), in a disjunction the co-safe parts (``F``, ``U``, ``M``) do. So ``F p1 & ... &
    F p12`` predicts 2**12 states (one per set of goals reached, which is exact), ``G p1
    & ... & G p12`` and ``F p1 | ... | F p12`` one bit. It is a heuristic: blow-ups
    inside one part (``F(a & X X X b)``) are not seen.
    """
    if semantics not in SEMANTICS:
        raise ValueError(f"Expected semantics 'infinite' or 'finite', got {semantics!r}")
    formula = _parse_text(spec) if isinstance(spec, str) else parse(spec)
    return _estimate(formula, semantics)


@lru_cache(maxsize=1024)
def _estimate(formula: Formula, semantics: str) -> SizeEstimate:
    from .builtin import _decompose, _nnf

    with _deep_recursion():
        g = _nnf(formula, semantics == "finite")[0]
        comps: dict[Formula, int] = {}
        structure = _decompose(g, comps)
        kinds = []
        for c in comps:
            if c.is_propositional():
                kinds.append(("prop", 0))
            elif c.is_cosafe():
                kinds.append(("cosafe", 1))
            elif c.is_safety():
                kinds.append(("safety", 1))
            else:
                kinds.append(("general", 1))
        memo: dict[int, tuple[str, int]] = {}

        def walk(node) -> tuple[str, int]:
            if node.op == "comp":
                return kinds[node.index]
            hit = memo.get(id(node))
            if hit is not None:
                return hit
            parts = []
            for c in node.args:
                parts.append(walk(c))
            # the kind whose parts collapse in this connective
            collapsing = "safety" if node.op == "&" else "cosafe"
            bits = sum(b for k, b in parts if k not in ("prop", collapsing))
            bits += max((b for k, b in parts if k == collapsing), default=0)
            temporal = {k for k, _ in parts if k != "prop"}
            kind = (temporal.pop() if len(temporal) == 1 else
                    "prop" if not temporal else "general")
            memo[id(node)] = (kind, bits)
            return kind, bits

        bits = walk(structure)[1]
    k = len(formula.atoms)
    return SizeEstimate(bits, k, bits + k)


def _warn_if_large(formula: Formula, semantics: str) -> None:
    est = _estimate(formula, semantics)
    if est.entries_log2 < WARN_LOG2_ENTRIES:
        return
    warnings.warn(LargeAutomatonWarning(
        f"translate: the automaton of {shorten(str(formula))} ({semantics} semantics) is "
        f"predicted to be large: about 2**{est.states_log2} = {2 ** est.states_log2:,} "
        f"states over 2**{est.atoms} = {2 ** est.atoms:,} letters ({est.atoms} atoms), a "
        f"table of 2**{est.entries_log2} = {2 ** est.entries_log2:,} entries; this may take "
        f"minutes and gigabytes (Spot cannot be interrupted while it runs). Split the task "
        f"or use fewer atoms; see docs/ltl.md (warnings.filterwarnings('ignore', "
        f"category=ltlrl.ltl.LargeAutomatonWarning) silences it)."), stacklevel=3)


#: the recursion limit while translating: parse() refuses formulas nested deeper than
#: MAX_DEPTH (300) levels, and the negation normal form of ``<->``/``^`` nests twice as
#: deep; the recursive walks over formulas take one or two frames per level
_RECURSION_LIMIT = 8 * MAX_DEPTH + 1000


@contextmanager
def _deep_recursion():
    """Raise Python's recursion limit to :data:`_RECURSION_LIMIT` for the block (never
    lowers it; restores the previous value unless someone else changed it meanwhile)."""
    before = sys.getrecursionlimit()
    if before >= _RECURSION_LIMIT:
        yield
        return
    sys.setrecursionlimit(_RECURSION_LIMIT)
    try:
        yield
    finally:
        if sys.getrecursionlimit() == _RECURSION_LIMIT:
            sys.setrecursionlimit(before)
