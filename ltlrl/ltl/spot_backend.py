"""The Spot backend: the ONE module of ltlrl that imports ``spot`` (lazily).

Infinite words (thesis, chapter 2): ``spot.translate(f, "deterministic", "complete",
"sbacc", "buchi")``; when the result is deterministic (Büchi-recognisable formulas) it is the
automaton, else ``spot.translate(f, "deterministic", "complete", "sbacc", "parity min
even", "colored")`` gives a deterministic parity automaton (one priority per state, parity
min even).

Finite traces (LTLf): ``spot.from_ltlf(f, alive)`` (a fresh ``alive`` atom), then
``spot.translate(..., "deterministic", "sbacc", "buchi")`` and ``spot.to_finite(aut,
alive)``, which removes ``alive`` again; missing edges go to a rejecting sink, so the DFA
is complete over the formula's own atoms. Spot reads ``X`` as the *weak* next of LTLf and
``X[!]`` as the strong next; so does the builtin backend.
"""

from __future__ import annotations

from typing import Any

from .automaton import Automaton
from .errors import BackendNotAvailableError
from .formula import FALSE, TRUE, And, Equiv, Formula, Implies, Not, Or, Xor, ap

__all__ = ["is_available", "import_spot", "to_spot_formula", "from_spot_formula",
           "translate_spot", "raw_spot_translate"]

INSTALL_HINT = ('the Spot backend needs Spot\'s Python bindings: pip install "ltlrl[spot]" '
                '(Linux x86_64 wheels), or use backend="builtin"')

_spot: Any = None


def import_spot():
    """Import and return the ``spot`` module, or raise :class:`BackendNotAvailableError`."""
    global _spot
    if _spot is None:
        try:
            import spot  # noqa: PLC0415 - the one place ltlrl imports Spot
        except ImportError as exc:
            raise BackendNotAvailableError(f"Expected Spot to be installed, got "
                                           f"ImportError ({exc}); {INSTALL_HINT}") from exc
        _spot = spot
    return _spot


def is_available() -> bool:
    """Whether ``import spot`` works."""
    try:
        import_spot()
    except BackendNotAvailableError:
        return False
    return True


# ---------------------------------------------------------------------- formulas
def to_spot_formula(f: Formula):
    """Build the ``spot.formula`` of ``f`` with Spot's constructors (not via text)."""
    spot = import_spot()
    sf = spot.formula
    memo: dict[Formula, Any] = {}
    strong_x = spot.formula("X[!]a").kind()

    def conv(g: Formula):
        hit = memo.get(g)
        if hit is not None:
            return hit
        op = g.op
        if op == "ap":
            out = sf.ap(g.name)
        elif op == "true":
            out = sf.tt()
        elif op == "false":
            out = sf.ff()
        else:
            args = [conv(a) for a in g.args]
            if op == "!":
                out = sf.Not(args[0])
            elif op == "&":
                out = sf.And(args)
            elif op == "|":
                out = sf.Or(args)
            elif op == "^":
                out = sf.Xor(*args)
            elif op == "->":
                out = sf.Implies(*args)
            elif op == "<->":
                out = sf.Equiv(*args)
            elif op == "X":
                out = sf.X(args[0])
            elif op == "X[!]":
                out = sf.unop(strong_x, args[0])
            elif op == "F":
                out = sf.F(args[0])
            elif op == "G":
                out = sf.G(args[0])
            else:
                out = getattr(sf, op)(*args)  # U R W M
        memo[g] = out
        return out

    return conv(f)


def from_spot_formula(sf) -> Formula:
    """Convert an LTL ``spot.formula`` into a :class:`Formula` (``ValueError`` for SERE
    and other non-LTL operators)."""
    spot = import_spot()
    strong_x = spot.formula("X[!]a").kind()
    unary = {spot.op_X: "X", strong_x: "X[!]", spot.op_F: "F", spot.op_G: "G"}
    binary = {spot.op_U: "U", spot.op_R: "R", spot.op_W: "W", spot.op_M: "M",
              spot.op_Xor: "^", spot.op_Implies: "->", spot.op_Equiv: "<->"}

    def conv(g) -> Formula:
        k = g.kind()
        if k == spot.op_ap:
            return ap(g.ap_name())
        if k == spot.op_tt:
            return TRUE
        if k == spot.op_ff:
            return FALSE
        kids = [conv(g[i]) for i in range(g.size())]
        if k == spot.op_Not:
            return Not(kids[0])
        if k == spot.op_And:
            return And(*kids)
        if k == spot.op_Or:
            return Or(*kids)
        if k in unary:
            return Formula(unary[k], kids)
        if k in binary:
            op = binary[k]
            if op == "^":
                return Xor(*kids)
            if op == "->":
                return Implies(*kids)
            if op == "<->":
                return Equiv(*kids)
            return Formula(op, kids)
        raise ValueError(f"Expected an LTL formula, got the Spot operator {g.kindstr()} in {g}")

    return conv(sf)


# ---------------------------------------------------------------------- translation
def raw_spot_translate(f: Formula, semantics: str = "infinite"):
    """Spot's own automaton (a ``spot.twa_graph``) exactly as :func:`translate_spot`
    builds it, without conversion (used by the benchmark as the 'raw Spot' baseline)."""
    spot = import_spot()
    sf = to_spot_formula(f)
    if semantics == "infinite":
        aut = spot.translate(sf, "deterministic", "complete", "sbacc", "buchi")
        if not aut.is_deterministic():
            aut = spot.translate(sf, "deterministic", "complete", "sbacc", "parity min even",
                                 "colored")
        return aut
    alive = _fresh_alive(f)
    aut = spot.translate(spot.from_ltlf(sf, alive), "deterministic", "sbacc", "buchi")
    return spot.to_finite(aut, alive)


def _fresh_alive(f: Formula) -> str:
    name = "alive"
    i = 0
    while name in f.atoms:
        i += 1
        name = f"alive_{i}"
    return name


def translate_spot(f: Formula, semantics: str = "infinite") -> Automaton:
    """Translate with Spot; see the module docstring for the exact Spot calls.

    Returns a deterministic complete :class:`Automaton` over ``f.atoms`` with acceptance
    ``"buchi"``, ``"parity"`` (min even) or ``"finite"``.
    """
    from .hoa import read_hoa

    aut = raw_spot_translate(f, semantics)
    if not aut.is_deterministic():  # pragma: no cover - Spot guarantees it here
        raise RuntimeError(f"Expected Spot to return a deterministic automaton for {f}, got a "
                           f"nondeterministic one")
    spot = import_spot()
    if semantics == "infinite" and not aut.acc().is_buchi() and not aut.acc().is_t() \
            and not aut.acc().is_f():
        kind = aut.acc().is_parity()
        if not (kind[0] and not kind[1] and not kind[2]):
            aut = spot.change_parity(aut, spot.parity_kind_min, spot.parity_style_even)
        aut = spot.colorize_parity(aut, True)
    text = aut.to_str("hoa")
    return read_hoa(text, complete=True, atoms=f.atoms, formula=f,
                    finite=(semantics == "finite"), backend="spot")
