"""Immutable LTL formulas (thesis, chapter 2: syntax of LTL).

A :class:`Formula` is a node ``(op, args, name)``: ``op`` is one of the operator strings
below, ``args`` the tuple of sub-formulas, ``name`` the atom name for ``op == "ap"``.
Formulas are immutable and hashable with structural equality; conjunctions and
disjunctions are n-ary and flattened (``a & (b & c)`` and ``(a & b) & c`` are the same
formula ``a & b & c``), everything else is kept as written.

``str(f)`` prints Spot's syntax, which both :func:`ltlrl.ltl.parse` and ``spot.formula``
read back as the same formula.

Operators (Spot's precedences, lowest first): ``->`` and ``<->`` (right associative),
``|``, ``^`` (xor), ``&``, then ``U R W M`` (right associative), then the prefix operators
``! X X[!] F G``. ``X[!]`` is Spot's *strong* next: over infinite words it is ``X``; over
finite traces (LTLf) ``X a`` is the weak next (true at the last position) and ``X[!] a``
the strong next (needs a next position), exactly as ``spot.from_ltlf`` reads them.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

__all__ = [
    "Formula", "TRUE", "FALSE", "ap", "Not", "And", "Or", "Xor", "Implies", "Equiv",
    "X", "StrongX", "F", "G", "U", "R", "W", "M", "OPERATORS",
]

#: op -> arity (None = n-ary, at least two arguments)
OPERATORS: dict[str, int | None] = {
    "true": 0, "false": 0, "ap": 0,
    "!": 1, "X": 1, "X[!]": 1, "F": 1, "G": 1,
    "&": None, "|": None, "^": 2, "->": 2, "<->": 2,
    "U": 2, "R": 2, "W": 2, "M": 2,
}
_TEMPORAL = frozenset({"X", "X[!]", "F", "G", "U", "R", "W", "M"})
#: binary operator -> (precedence, right associative)
_BINARY_PRECEDENCE: dict[str, tuple[int, bool]] = {
    "->": (1, True), "<->": (1, True), "|": (2, False), "^": (3, False), "&": (4, False),
    "U": (5, True), "R": (5, True), "W": (5, True), "M": (5, True),
}
_UNARY_PRECEDENCE = 6
_BARE_ATOM = re.compile(r"[a-z_][a-zA-Z0-9_]*\Z")
#: words Spot reads as keywords (``true``/``false`` in any case): atoms with these names
#: (compared in lower case) are printed quoted.
_KEYWORDS = frozenset({"true", "false", "xor", "first_match"})


class Formula:
    """An immutable LTL formula node. Build formulas with :func:`ltlrl.ltl.parse` or the
    constructors of this module (:func:`ap`, :func:`And`, :func:`U`, ...)."""

    __slots__ = ("op", "args", "name", "_hash", "_str", "_atoms", "_classes")

    op: str
    args: tuple[Formula, ...]
    name: str | None

    def __init__(self, op: str, args: Iterable[Formula] = (), name: str | None = None) -> None:
        if op not in OPERATORS:
            raise ValueError(f"Expected an operator among {sorted(OPERATORS)}, got {op!r}")
        args = tuple(args)
        for a in args:
            if not isinstance(a, Formula):
                raise TypeError(f"Expected Formula arguments, got {type(a).__name__}")
        arity = OPERATORS[op]
        if arity is None:
            if len(args) < 2:
                raise ValueError(f"Expected at least 2 arguments for {op!r}, got {len(args)}")
        elif len(args) != arity:
            raise ValueError(f"Expected {arity} arguments for {op!r}, got {len(args)}")
        if op == "ap":
            _check_name(name)
        elif name is not None:
            raise ValueError(f"Expected no name for operator {op!r}, got {name!r}")
        object.__setattr__(self, "op", op)
        object.__setattr__(self, "args", args)
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "_hash", None)
        object.__setattr__(self, "_str", None)
        object.__setattr__(self, "_atoms", None)
        object.__setattr__(self, "_classes", None)

    @classmethod
    def _make(cls, op: str, args: tuple[Formula, ...] = (), name: str | None = None) -> Formula:
        """Trusted fast constructor (no validation) used by the module's constructors."""
        self = object.__new__(cls)
        sa = object.__setattr__
        sa(self, "op", op)
        sa(self, "args", args)
        sa(self, "name", name)
        sa(self, "_hash", None)
        sa(self, "_str", None)
        sa(self, "_atoms", None)
        sa(self, "_classes", None)
        return self

    # ------------------------------------------------------------------ immutability
    def __setattr__(self, key: str, value: object) -> None:
        raise AttributeError("Formula is immutable")

    def __delattr__(self, key: str) -> None:
        raise AttributeError("Formula is immutable")

    def __reduce__(self):  # copy/deepcopy support (never used for loading files)
        return (Formula, (self.op, self.args, self.name))

    # ------------------------------------------------------------------ equality
    def __hash__(self) -> int:
        h = self._hash
        if h is None:  # computed lazily, once (iteratively: no recursion limit)
            _fill(self, "_hash", _hash_of)
            h = self._hash
        return h

    def __eq__(self, other: object) -> bool:
        if self is other:
            return True
        if not isinstance(other, Formula):
            return NotImplemented
        return (self.op == other.op and self.name == other.name
                and len(self.args) == len(other.args) and hash(self) == hash(other)
                and self.args == other.args)

    def __ne__(self, other: object) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    # ------------------------------------------------------------------ printing
    def __str__(self) -> str:
        s = self._str
        if s is None:
            _fill(self, "_str", _to_str)
            s = self._str
        return s

    def __repr__(self) -> str:
        return f"Formula({str(self)!r})"

    # ------------------------------------------------------------------ queries
    @property
    def atoms(self) -> frozenset[str]:
        """The atomic propositions occurring in the formula."""
        a = self._atoms
        if a is None:
            _fill(self, "_atoms", _atoms_of)
            a = self._atoms
        return a

    def is_propositional(self) -> bool:
        """True when the formula has no temporal operator."""
        return self._class()[2]

    def is_cosafe(self) -> bool:
        """Syntactic co-safety (guarantee), as Spot's ``is_syntactic_guarantee``.

        Grammar: atoms and constants; ``&``, ``|``, ``X``, ``X[!]``, ``F``, ``U``, ``M`` of
        co-safe formulas; ``!`` of a syntactic safety formula; ``a -> b`` with ``a`` safety
        and ``b`` co-safe; ``<->``/``^`` of formulas that are both.
        """
        return self._class()[0]

    def is_safety(self) -> bool:
        """Syntactic safety, as Spot's ``is_syntactic_safety`` (the dual of
        :meth:`is_cosafe`: ``G``, ``R``, ``W`` instead of ``F``, ``U``, ``M``)."""
        return self._class()[1]

    def _class(self) -> tuple[bool, bool, bool]:
        """(syntactic guarantee, syntactic safety, propositional), cached."""
        c = self._classes
        if c is None:
            _fill(self, "_classes", _class_of)
            c = self._classes
        return c

    def evaluate(self, label: Iterable[str]) -> bool:

        """Truth value of a propositional formula under ``label`` (the set of true atoms).

        Raises ``ValueError`` for a formula with temporal operators.
        """
        if not self.is_propositional():
            raise ValueError(f"Expected a propositional formula, got the temporal formula {self}")
        true_atoms = label if isinstance(label, (set, frozenset)) else frozenset(label)
        return _eval(self, true_atoms)

    def evaluate_masks(self, atom_order: tuple[str, ...], masks) -> "object":
        """Vectorised :meth:`evaluate`: ``masks`` is an int array of valuations, bit ``i``
        set when ``atom_order[i]`` is true. Returns a bool array of the same shape."""
        import numpy as np

        masks = np.asarray(masks, dtype=np.int64)
        if not self.is_propositional():
            raise ValueError(f"Expected a propositional formula, got the temporal formula {self}")
        index = {a: i for i, a in enumerate(atom_order)}
        return _eval_masks(self, index, masks)


# ---------------------------------------------------------------------- cached attributes
def _fill(root: Formula, slot: str, compute) -> None:
    """Set the cached ``slot`` of ``root`` and of its uncached descendants, children
    first, with ``compute(node)`` (which reads the children's cached values): an explicit
    stack instead of recursion, so deep formulas do not meet Python's recursion limit."""
    get = object.__getattribute__
    stack = [(root, False)]
    while stack:
        node, ready = stack.pop()
        if get(node, slot) is not None:
            continue
        if ready:
            object.__setattr__(node, slot, compute(node))
            continue
        stack.append((node, True))
        for c in node.args:
            if get(c, slot) is None:
                stack.append((c, False))


def _hash_of(f: Formula) -> int:
    return hash((f.op, f.name, tuple(a._hash for a in f.args)))


def _atoms_of(f: Formula) -> frozenset[str]:
    if f.op == "ap":
        return frozenset((f.name,))
    if not f.args:
        return frozenset()
    if len(f.args) == 1:
        return f.args[0]._atoms
    return frozenset().union(*(c._atoms for c in f.args))


def _class_of(f: Formula) -> tuple[bool, bool, bool]:
    op = f.op
    if op in ("true", "false", "ap"):
        return (True, True, True)
    ch = [a._classes for a in f.args]
    if all(x[2] for x in ch) and op not in _TEMPORAL:
        return (True, True, True)
    if op == "!":
        return (ch[0][1], ch[0][0], False)
    if op in ("&", "|", "X", "X[!]"):
        return (all(x[0] for x in ch), all(x[1] for x in ch), False)
    if op in ("F", "U", "M"):
        return (all(x[0] for x in ch), False, False)
    if op in ("G", "R", "W"):
        return (False, all(x[1] for x in ch), False)
    if op == "->":
        return (ch[0][1] and ch[1][0], ch[0][0] and ch[1][1], False)
    both = all(x[0] and x[1] for x in ch)  # "<->", "^"
    return (both, both, False)


def _eval(f: Formula, label) -> bool:
    op = f.op
    if op == "ap":
        return f.name in label
    if op == "true":
        return True
    if op == "false":
        return False
    if op == "!":
        return not _eval(f.args[0], label)
    if op == "&":
        return all(_eval(a, label) for a in f.args)
    if op == "|":
        return any(_eval(a, label) for a in f.args)
    if op == "^":
        return _eval(f.args[0], label) != _eval(f.args[1], label)
    if op == "->":
        return (not _eval(f.args[0], label)) or _eval(f.args[1], label)
    if op == "<->":
        return _eval(f.args[0], label) == _eval(f.args[1], label)
    raise ValueError(f"Expected a propositional formula, got operator {op}")  # pragma: no cover


def _eval_masks(f: Formula, index: dict[str, int], masks):
    import numpy as np

    op = f.op
    if op == "ap":
        i = index.get(f.name)
        if i is None:
            return np.zeros(masks.shape, dtype=bool)
        return ((masks >> i) & 1).astype(bool)
    if op == "true":
        return np.ones(masks.shape, dtype=bool)
    if op == "false":
        return np.zeros(masks.shape, dtype=bool)
    vals = [_eval_masks(a, index, masks) for a in f.args]
    if op == "!":
        return ~vals[0]
    if op == "&":
        out = vals[0].copy()
        for v in vals[1:]:
            out &= v
        return out
    if op == "|":
        out = vals[0].copy()
        for v in vals[1:]:
            out |= v
        return out
    if op == "^":
        return vals[0] ^ vals[1]
    if op == "->":
        return ~vals[0] | vals[1]
    if op == "<->":
        return ~(vals[0] ^ vals[1])
    raise ValueError(f"Expected a propositional formula, got operator {op}")  # pragma: no cover


# ---------------------------------------------------------------------- printing
def _atom_str(name: str) -> str:
    if _BARE_ATOM.match(name) and name.lower() not in _KEYWORDS:
        return name
    return _quote(name)


def _quote(name: str) -> str:
    """``name`` quoted so that Spot reads it back (see ``parser._read_string``): a
    backslash before '\\', '"' and carriage returns, and before the first character of a
    run of name characters that Spot would drop (blanks only) or read as a comment
    ('/*')."""
    out = ['"']
    i, n = 0, len(name)
    while i < n:
        ch = name[i]
        j = i
        while j < n and name[j] not in '\\"\r':
            j += 1
        run = name[i:j]
        if ch in '\\"\r' or not run.strip(" \t") or run.startswith("/*"):
            out.append("\\" + ch)
            i += 1
        else:
            out.append(run)
            i = j
    out.append('"')
    return "".join(out)


def _prec(f: Formula) -> int:
    if f.op in _BINARY_PRECEDENCE:
        return _BINARY_PRECEDENCE[f.op][0]
    return 7 if not f.args else _UNARY_PRECEDENCE


def _to_str(f: Formula) -> str:
    op = f.op
    if op == "ap":
        return _atom_str(f.name)
    if op == "true":
        return "true"
    if op == "false":
        return "false"
    if op in ("!", "X", "X[!]", "F", "G"):
        child = f.args[0]
        cs = child._str  # filled first by _fill
        if _prec(child) < _UNARY_PRECEDENCE:
            return f"{op}({cs})"
        return f"!{cs}" if op == "!" else f"{op} {cs}"
    prec, right = _BINARY_PRECEDENCE[op]
    parts = []
    last = len(f.args) - 1
    for i, child in enumerate(f.args):
        cs = child._str
        cp = _prec(child)
        if cp < prec:
            cs = f"({cs})"
        elif cp == prec:
            # Same level: only the associative side of the same operator goes bare.
            assoc_side = (i == last) if right else (i == 0)
            if not (child.op == op and assoc_side):
                cs = f"({cs})"
        parts.append(cs)
    return f" {op} ".join(parts)


# ---------------------------------------------------------------------- constructors
TRUE = Formula("true")
FALSE = Formula("false")


def _check_name(name: object) -> None:
    if not isinstance(name, str):
        raise TypeError(f"Expected an atom name as str, got {type(name).__name__}")
    if "\n" in name:
        raise ValueError(f"Expected an atom name without a newline (Spot's syntax cannot "
                         f"write one: it drops line breaks inside quotes), got {name!r}")


def ap(name: str) -> Formula:
    """The atomic proposition ``name``: any text without a newline (Spot's syntax prints
    it bare, ``a``, or quoted with backslash escapes, ``"a b"``, ``"a\\"b"``)."""
    _check_name(name)
    return Formula._make("ap", (), name)


def _check(*args: Formula) -> tuple[Formula, ...]:
    for a in args:
        if not isinstance(a, Formula):
            raise TypeError(f"Expected Formula arguments, got {type(a).__name__}")
    return args


def Not(a: Formula) -> Formula:  # noqa: N802 - operator names
    return Formula._make("!", _check(a))


def _nary(op: str, args: tuple[Formula, ...], unit: Formula) -> Formula:
    flat: list[Formula] = []
    for a in _check(*args):
        if a.op == op:
            flat.extend(a.args)
        else:
            flat.append(a)
    if not flat:
        return unit
    if len(flat) == 1:
        return flat[0]
    return Formula._make(op, tuple(flat))


def And(*args: Formula) -> Formula:  # noqa: N802
    """n-ary conjunction, flattened (``And()`` is ``true``)."""
    return _nary("&", args, TRUE)


def Or(*args: Formula) -> Formula:  # noqa: N802
    """n-ary disjunction, flattened (``Or()`` is ``false``)."""
    return _nary("|", args, FALSE)


def Xor(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("^", _check(a, b))


def Implies(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("->", _check(a, b))


def Equiv(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("<->", _check(a, b))


def X(a: Formula) -> Formula:  # noqa: N802
    return Formula._make("X", _check(a))


def StrongX(a: Formula) -> Formula:  # noqa: N802
    return Formula._make("X[!]", _check(a))


def F(a: Formula) -> Formula:  # noqa: N802
    return Formula._make("F", _check(a))


def G(a: Formula) -> Formula:  # noqa: N802
    return Formula._make("G", _check(a))


def U(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("U", _check(a, b))


def R(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("R", _check(a, b))


def W(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("W", _check(a, b))


def M(a: Formula, b: Formula) -> Formula:  # noqa: N802
    return Formula._make("M", _check(a, b))
