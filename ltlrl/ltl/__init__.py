"""ltlrl.ltl: LTL formulas (Spot syntax) and their deterministic automata.

Public API::

    parse(text) -> Formula
    translate(spec, *, semantics="infinite" | "finite", backend="auto" | "spot" | "builtin")
        -> Automaton
    size_estimate(spec, *, semantics) -> SizeEstimate (predicted states, atoms, table size)
    Automaton (deterministic, complete, state-based acceptance "buchi" | "parity" | "finite")
    LTLSyntaxError, UnsupportedFormulaError, BackendNotAvailableError, SpotError (ValueErrors
    and an ImportError), LargeAutomatonWarning (a UserWarning)

See docs/ltl.md for the two readings (infinite words vs finite traces).
"""

from .automaton import Automaton
from .errors import (BackendNotAvailableError, LargeAutomatonWarning, LTLSyntaxError, SpotError,
                     UnsupportedFormulaError)
from .formula import Formula
from .parser import parse
from .translate import size_estimate, translate

__all__ = ["parse", "Formula", "translate", "Automaton", "LTLSyntaxError",
           "UnsupportedFormulaError", "BackendNotAvailableError", "SpotError",
           "LargeAutomatonWarning", "size_estimate"]
