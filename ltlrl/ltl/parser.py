"""Parser for LTL formulas in Spot's syntax.

Grammar (Spot's precedences, lowest binding first)::

    formula := formula ('->' | '<->') formula        right associative
             | formula ('|' | '||') formula           left
             | formula ('^' | 'xor') formula          left
             | formula ('&' | '&&') formula           left
             | formula ('U' | 'R' | 'W' | 'M') formula right associative
             | ('!' | 'X' | 'X[!]' | 'F' | 'G') formula   prefix, binds tightest
             | '(' formula ')' | atom | 'true' | 'false' | '1' | '0'
    atom    := [a-z_][a-zA-Z0-9_]*  |  '"' any characters but '"' '"'
               (also, as Spot reads them, identifiers starting with an upper-case letter
               other than X F G U R W M, e.g. ``Big``)

Operator letters may be glued to their operand as Spot prints them (``GFa`` is
``G(F(a))``). Every malformed input raises :class:`LTLSyntaxError` with the 0-based
position of the offending character.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from .errors import LTLSyntaxError
from .formula import (FALSE, TRUE, And, Equiv, Formula, Implies, Not, Or, Xor, ap)

__all__ = ["parse"]

#: deeper nesting is refused (keeps every operation on formulas far from Python's
#: recursion limit)
MAX_DEPTH = 300

_UNARY = {"!", "X", "X[!]", "F", "G"}
_BINARY = {  # token -> (precedence, right associative)
    "->": (1, True), "<->": (1, True), "|": (2, False), "^": (3, False), "&": (4, False),
    "U": (5, True), "R": (5, True), "W": (5, True), "M": (5, True),
}
_LETTER_OPS = {"X", "F", "G", "U", "R", "W", "M"}


class _Token(NamedTuple):
    kind: str  # "atom", "true", "false", "(", ")", "end", or an operator
    text: str
    pos: int


def _describe(tok: _Token) -> str:
    if tok.kind == "end":
        return "the end of the formula"
    return repr(tok.text)


# One regex for well-formed text (the common case); anything it does not read (group 6)
# sends the text to the character loop of _tokenize, which words the error.
_FAST = re.compile(r'\s*(?:(<->|->|&&|\|\||X\[!\]|[!&|^()])|([a-z_A-EH-LN-QSTVYZ][a-zA-Z0-9_]*)'
                   r'|([01])(?![0-9])|([XFGURWM])|"([^"]+)"|(\S))', re.S)
_WORDS = {"true": "true", "True": "true", "TRUE": "true", "false": "false",
          "False": "false", "FALSE": "false", "xor": "^"}
_KINDS = {"&&": "&", "||": "|", "0": "false", "1": "true"}


def _tokenize_fast(text: str) -> list[_Token] | None:
    toks: list[_Token] = []
    append = toks.append
    kinds = _KINDS
    new = tuple.__new__  # _Token(...) without NamedTuple's Python-level __new__
    for m in _FAST.finditer(text):  # every non-space character is in some match
        g = m.lastindex
        if g is None:
            continue
        w = m.group(g)
        if g == 2:
            append(new(_Token, (_WORDS.get(w, "atom"), w, m.start(g))))
        elif g == 5:
            append(new(_Token, ("atom", w, m.start(g) - 1)))
        elif g == 6:
            return None
        else:
            append(new(_Token, (kinds.get(w, w), w, m.start(g))))
    append(_Token("end", "", len(text)))
    return toks


def _tokenize(text: str) -> list[_Token]:
    fast = _tokenize_fast(text)
    if fast is not None:
        return fast
    toks: list[_Token] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c.isspace():
            i += 1
            continue
        if c == '"':
            j = text.find('"', i + 1)
            if j < 0:
                raise LTLSyntaxError("Expected a closing '\"' for the quoted atom, got the end "
                                     "of the formula", text, i)
            if j == i + 1:
                raise LTLSyntaxError("Expected a non-empty atom name between the quotes, "
                                     "got '\"\"'", text, i)
            toks.append(_Token("atom", text[i + 1:j], i))
            i = j + 1
            continue
        if c.islower() or c == "_" or (c.isupper() and c.isascii() and c not in _LETTER_OPS):
            # Atoms as Spot reads them: [a-z_][a-zA-Z0-9_]*, and also upper-case initials
            # other than the operator letters (Spot prints such atoms bare).
            j = i + 1
            while j < n and (text[j].isascii() and (text[j].isalnum() or text[j] == "_")):
                j += 1
            word = text[i:j]
            if not word.isascii():
                raise LTLSyntaxError(f"Expected an atom of ASCII letters, digits and '_' "
                                     f"(or a quoted name), got {word!r}", text, i)
            if word in ("true", "True", "TRUE"):  # Spot's spellings of the constants
                toks.append(_Token("true", word, i))
            elif word in ("false", "False", "FALSE"):
                toks.append(_Token("false", word, i))
            elif word == "xor":
                toks.append(_Token("^", word, i))
            else:
                toks.append(_Token("atom", word, i))
            i = j
            continue
        if c.isdigit():
            j = i + 1
            while j < n and text[j].isdigit():
                j += 1
            word = text[i:j]
            if word not in ("0", "1"):
                raise LTLSyntaxError(f"Expected the constant 0 or 1 (atoms start with a "
                                     f"lower-case letter or '_'), got {word!r}", text, i)
            toks.append(_Token("true" if word == "1" else "false", word, i))
            i = j
            continue
        if c in _LETTER_OPS:
            if c == "X" and text.startswith("X[!]", i):
                toks.append(_Token("X[!]", "X[!]", i))
                i += 4
                continue
            if c == "X" and i + 1 < n and text[i + 1] == "[":
                raise LTLSyntaxError("Expected 'X[!]' (strong next), got 'X[' (bounded "
                                     "operators are not supported)", text, i)
            toks.append(_Token(c, c, i))
            i += 1
            continue
        two = text[i:i + 2]
        three = text[i:i + 3]
        if three == "<->":
            toks.append(_Token("<->", three, i))
            i += 3
        elif two == "->":
            toks.append(_Token("->", two, i))
            i += 2
        elif two == "&&":
            toks.append(_Token("&", two, i))
            i += 2
        elif two == "||":
            toks.append(_Token("|", two, i))
            i += 2
        elif c in "!&|^()":
            toks.append(_Token(c, c, i))
            i += 1
        else:
            raise LTLSyntaxError(f"Expected an atom, an operator or a parenthesis, got {c!r}",
                                 text, i)
    toks.append(_Token("end", "", n))
    return toks


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokenize(text)
        self.i = 0
        self.atoms: set[str] = set()

    def peek(self) -> _Token:
        return self.toks[self.i]

    def take(self) -> _Token:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def error(self, reason: str, tok: _Token) -> LTLSyntaxError:
        return LTLSyntaxError(reason, self.text, tok.pos)

    def expr(self, min_prec: int, depth: int) -> Formula:
        left = self.unary(depth)
        while True:
            tok = self.peek()
            info = _BINARY.get(tok.kind)
            if info is None or info[0] < min_prec:
                return left
            prec, right_assoc = info
            self.take()
            if self.peek().kind == "end":
                raise self.error(f"Expected a formula after {tok.text!r}, got the end of the "
                                 f"formula", self.peek())
            rhs = self.expr(prec if right_assoc else prec + 1, depth + 1)
            left = _combine(tok.kind, left, rhs)

    def unary(self, depth: int) -> Formula:
        tok = self.peek()
        if depth > MAX_DEPTH:
            raise self.error(f"Expected a formula nested at most {MAX_DEPTH} levels deep, got "
                             f"a deeper one", tok)
        kind = tok.kind
        if kind in _UNARY:
            self.take()
            if self.peek().kind == "end":
                raise self.error(f"Expected a formula after {tok.text!r}, got the end of the "
                                 f"formula", self.peek())
            sub = self.unary(depth + 1)
            return Not(sub) if kind == "!" else Formula._make(kind, (sub,))
        if kind == "(":
            self.take()
            inner = self.expr(1, depth + 1)
            close = self.peek()
            if close.kind != ")":
                raise self.error(f"Expected ')' to close the '(' at position {tok.pos}, got "
                                 f"{_describe(close)}", close)
            self.take()
            return inner
        if kind == "atom" or (kind == "^" and tok.text == "xor"):
            # Like Spot, a bare 'xor' where a formula is expected is an atom.
            self.take()
            self.atoms.add(tok.text)
            return Formula._make("ap", (), tok.text)  # a non-empty name without '"'
        if kind == "true":
            self.take()
            return TRUE
        if kind == "false":
            self.take()
            return FALSE
        raise self.error(f"Expected a formula (an atom, a constant, a prefix operator or "
                         f"'('), got {_describe(tok)}", tok)


def _combine(kind: str, a: Formula, b: Formula) -> Formula:
    if kind == "&":
        return And(a, b)
    if kind == "|":
        return Or(a, b)
    if kind == "^":
        return Xor(a, b)
    if kind == "->":
        return Implies(a, b)
    if kind == "<->":
        return Equiv(a, b)
    return Formula._make(kind, (a, b))  # U R W M


def parse(text: str) -> Formula:
    """Parse an LTL formula written in Spot's syntax.

    Raises :class:`LTLSyntaxError` (a ``ValueError``) with ``.position`` for malformed
    text, ``TypeError`` when ``text`` is not a string.
    """
    if isinstance(text, Formula):
        return text
    if not isinstance(text, str):
        raise TypeError(f"Expected an LTL formula as str, got {type(text).__name__}")
    p = _Parser(text)
    if p.peek().kind == "end":
        raise LTLSyntaxError("Expected a formula, got an empty text", text, 0)
    f = p.expr(1, 0)
    tok = p.peek()
    if tok.kind != "end":
        if tok.kind == ")":
            raise p.error("Expected the end of the formula, got an unmatched ')'", tok)
        raise p.error(f"Expected an operator or the end of the formula, got {_describe(tok)}",
                      tok)
    if f._atoms is None:  # the atoms read (no constructor drops any)
        object.__setattr__(f, "_atoms", frozenset(p.atoms))
    return f
