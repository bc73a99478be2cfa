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
from contextlib import contextmanager
from functools import lru_cache

from .automaton import Automaton
from .formula import Formula
from .parser import MAX_DEPTH, parse
from .spot_backend import is_available, translate_spot  # imports Spot only when used

__all__ = ["translate", "SEMANTICS", "BACKENDS"]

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
    for ``backend="spot"`` without Spot, :class:`UnsupportedFormulaError` when the builtin
    backend cannot translate the formula, ``ValueError`` for unknown options.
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
        if backend == "spot":
            return translate_spot(formula, semantics)
        from .builtin import translate_builtin

        return translate_builtin(formula, semantics)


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
