"""Parser for LTL formulas in Spot's syntax, read exactly as ``spot.formula`` reads them.

Spot (2.13) reads a text with its infix grammar and, when that fails, once more as an LBT
prefix formula (``& a b``); the first reading without error is the formula. This module
does the same, with Spot's lexer rules (``spot/parsetl/scantl.ll``) and precedences
(``parsetl.yy``), lowest binding first::

    ->  -->  =>  →  ⟶  ⇒  ⟹      <->  <-->  <=>  ↔  ⇔        right associative
    |  ||  +  \\/  ∨  ∪                                      left
    ^  xor  ⊕                                                left
    &  &&  /\\  ∧  ∩  *                                       left
    U   R  V   W   M                                         right associative
    prefix: !  ~  ¬   X  ()  ○  ◯   X[!]  Ⓧ   F  <>  ◇  ⋄  ♢   G  []  □  ◻  ⬜
            X[n]  X[n!]  F[n..m]  G[n..m]  (also ``:``, ``,``, ``to``; ``$``/``inf`` or
            nothing for no upper bound; ``!]`` for the strong next)
    atoms:  a  p_1  Big  a.b  F1 (after an operator)   "any text"   a=0 (Wring's !a)
    constants: 1  0  true  false (any case)   comments: /* ... */

How Spot splits letters into atoms and operators depends on what came before: where an
operand is expected, ``[a-zA-EH-WYZ_.][a-zA-Z0-9_.]*`` and ``[FGX][0-9][a-zA-Z0-9_.]*``
are atoms (``Wc``, ``F1``, ``aUb``), and ``F``/``G``/``X`` followed by anything else are
operators (``FMB`` is ``F(MB)``); after an atom or ``)`` an operator is expected and ``Ub``
is ``U b``. Inside quotes, a backslash takes the next character literally and line breaks
are dropped, as Spot does.

Spot's SERE and PSL operators (``{...}``, ``;``, ``[*]``, ``|->``, ``first_match``, ``##``,
...) are not LTL: they raise :class:`LTLSyntaxError` naming them. Every malformed input
raises :class:`LTLSyntaxError` with the 0-based position of the offending character.

Parsing is iterative and linear in the length of the text; formulas nested deeper than
:data:`MAX_DEPTH` are refused with an :class:`LTLSyntaxError` (the operations on formulas
are recursive).
"""

from __future__ import annotations

import re
from typing import NamedTuple

from .errors import LTLSyntaxError
from .formula import FALSE, TRUE, And, Equiv, Formula, Implies, Not, Or, Xor

__all__ = ["parse", "MAX_DEPTH"]

#: deeper nesting is refused (keeps every operation on formulas far from Python's
#: recursion limit)
MAX_DEPTH = 300
#: Spot's largest repetition count in ``X[n]``, ``F[n..m]``, ``G[n..m]``
MAX_REPEAT = 254


class _Token(NamedTuple):
    kind: str  # "atom", "true", "false", "(", ")", "post", "end", a prefix or binary op
    text: str
    pos: int
    value: object = None  # atom name; post: bool; X[n]/F[..]/G[..]: (lo, hi, strong)


# ---------------------------------------------------------------------- lexer
_WS = " \t\n\r"  # Spot's whitespace: nothing else (no \f, \v, no-break space)
_ATOM_INITIAL = re.compile(r"[a-zA-EH-WYZ_.][a-zA-Z0-9_.]*|[FGX][0-9][a-zA-Z0-9_.]*")
_ATOM_AFTER = re.compile(r"[a-zA-EH-LN-QSTYZ_.](?:[a-zA-EH-WYZ0-9_.][a-zA-Z0-9_.]*)?")
_CONST = re.compile(r"[tT][rR][uU][eE]|[fF][aA][lL][sS][eE]")
_BRACKET = re.compile(r"([XFG])[ \t\n\r]*\[(\])?")
_WORD_KEYWORDS = {"xor": "^", "first_match": "psl"}
_LETTER_OPS = {"X": "X", "F": "F", "G": "G", "U": "U", "R": "R", "V": "R", "W": "W",
               "M": "M"}
_ARROWS = ("->", "-->", "→", "⟶")
_DARROWS = ("=>", "⇒", "⟹")
# Fixed symbol tokens, longest first within each first character. "psl" marks Spot's
# SERE/PSL operators, refused by name.
_SYMBOLS: dict[str, list[tuple[str, str]]] = {}


def _add(kind: str, *spellings: str) -> None:
    for s in spellings:
        _SYMBOLS.setdefault(s[0], []).append((s, kind))


_BOXES = ("[]", "□", "⬜", "◻")
_DIAMONDS = ("<>", "◇", "⋄", "♢")
_add("psl", *(b + a for b in _BOXES + ("|",) + _DIAMONDS for a in _ARROWS + _DARROWS),
     "↦", "⤇", "[*", "[+]", "[:*", "[:+]", "[=", *("[" + a for a in _ARROWS), "##", "{", "}",
     ";", ":")
_add("!", "!", "~", "¬")
_add("|", "||", "|", "+", "\\/", "∨", "∪")
_add("&", "&&", "&", "/\\", "∧", "∩", "*")
_add("^", "^", "⊕")
_add("->", *_ARROWS, *_DARROWS)
_add("<->", "<->", "<-->", "↔", "<=>", "⇔")
_add("F", *_DIAMONDS)
_add("G", *_BOXES)
_add("X", "()", "○", "◯")
_add("X[!]", "Ⓧ")
_add("post0", "=0", "\u0305", "\u0304")
_add("post1", "=1")
_add("(", "(")
_add(")", ")")
for _first in _SYMBOLS:
    _SYMBOLS[_first].sort(key=lambda t: -len(t[0]))
#: first characters of symbol tokens that start no word (not a letter, digit, '_', '.',
#: '"' or '/')
_PLAIN = frozenset(c for c in _SYMBOLS if not (c.isascii() and (c.isalnum() or c in "_./")))
#: first characters of the words an atom competes with (constants, keywords, operators)
_KEYWORD_STARTS = frozenset("tTfFxXGURVWM")

_PREFIX = frozenset({"!", "X", "X[!]", "F", "G", "Xn", "Fn", "Gn"})
_BINARY = {  # token kind -> (precedence, right associative)
    "->": (1, True), "<->": (1, True), "|": (2, False), "^": (3, False), "&": (4, False),
    "U": (5, True), "R": (5, True), "W": (5, True), "M": (5, True),
}


def _describe(tok: _Token) -> str:
    if tok.kind == "end":
        return "the end of the formula"
    return repr(tok.text)


def _read_string(text: str, i: int) -> tuple[str, int]:
    """The quoted atom starting with '"' at ``i``: (name, index after the closing quote).

    Spot's lexer rules inside quotes: a backslash takes the next character literally (not
    a newline). Elsewhere, at the start of each run, three of its rules compete, longest
    match first and, on a tie, in this order: a comment opener ('/' and '*'s: Spot then
    misreads the rest, so it is refused here), whitespace ``[ \t\n\r]+`` (dropped: so
    line breaks, and runs of blanks before a quote or backslash, vanish), and name
    characters ``[^\\"\n\r]+`` (kept).
    """
    n = len(text)
    out: list[str] = []
    j = i + 1
    while True:
        if j >= n:
            raise LTLSyntaxError("Expected a closing '\"' for the quoted atom, got the end "
                                 "of the formula", text, i)
        c = text[j]
        if c == '"':
            return "".join(out), j + 1
        if c == "\\":
            if j + 1 >= n or text[j + 1] == "\n":
                raise LTLSyntaxError("Expected a character after '\\' in the quoted atom, "
                                     f"got {_what(text, j + 1)}", text, j)
            out.append(text[j + 1])
            j += 2
            continue
        k = j
        while k < n and text[k] not in '"\\\n\r':
            k += 1
        w = j
        while w < n and text[w] in _WS:
            w += 1
        if text.startswith("/*", j):
            star = j + 1
            while star < n and text[star] == "*":
                star += 1
            if star - j >= k - j and star - j >= w - j:
                raise LTLSyntaxError("Expected a quoted name whose characters do not start "
                                     "with '/*' (Spot reads a comment there), got '/*'",
                                     text, j)
        if w > j and w - j >= k - j:
            j = w  # whitespace, dropped
        else:
            out.append(text[j:k])
            j = k


def _what(text: str, i: int) -> str:
    return "the end of the formula" if i >= len(text) else repr(text[i])


def _skip_comment(text: str, i: int) -> int:
    """Index after the (nested) comment opened by '/*' at ``i``, with Spot's lexer rules
    (the opening is '/' and a run of '*', so '/**/' does not close)."""
    n = len(text)
    j = i + 1
    while j < n and text[j] == "*":
        j += 1
    level = 1
    while level:
        if j >= n:
            raise LTLSyntaxError("Expected '*/' to close the comment, got the end of the "
                                 "formula", text, i)
        c = text[j]
        if c == "/":
            if j + 1 < n and text[j + 1] == "*":
                j += 2
                while j < n and text[j] == "*":
                    j += 1
                level += 1
            else:
                j += 1
                while j < n and text[j] not in "*\n\r":
                    j += 1
        elif c == "*":
            while j < n and text[j] == "*":
                j += 1
            if j < n and text[j] == "/":
                j += 1
                level -= 1
            else:
                while j < n and text[j] not in "*/\n\r":
                    j += 1
        else:
            j += 1
            while j < n and text[j] not in "*/\n\r":
                j += 1
    return j


def _read_bracket(text: str, op: str, start: int, j: int) -> tuple[_Token, int]:
    """The token of ``X[...]``, ``F[...]`` or ``G[...]`` whose '[' ends before ``j``."""
    n = len(text)
    items: list[tuple[str, object, int]] = []  # ("num", n) ("sep") ("inf") ("]", strong)
    while True:
        while j < n and text[j] in _WS:
            j += 1
        if j >= n:
            raise LTLSyntaxError(f"Expected ']' to close '{op}[', got the end of the formula",
                                 text, start)
        c = text[j]
        if c == "]":
            items.append(("]", False, j))
            j += 1
            break
        if text.startswith("!]", j):
            items.append(("]", True, j))
            j += 2
            break
        if c.isdigit() and c.isascii():
            k = j
            while k < n and text[k].isdigit() and text[k].isascii():
                k += 1
            items.append(("num", int(text[j:k]), j))
            j = k
        elif c in ",:":
            items.append(("sep", None, j))
            j += 1
        elif text.startswith("..", j) or text.startswith("to", j):
            items.append(("sep", None, j))
            j += 2
        elif c == "$":
            items.append(("inf", None, j))
            j += 1
        elif text.startswith("inf", j):
            items.append(("inf", None, j))
            j += 3
        elif text.startswith("/*", j):
            j = _skip_comment(text, j)
        else:
            raise LTLSyntaxError(f"Expected a number, '..', ':', ',', 'to', '$', ']' or '!]' "
                                 f"inside '{op}[...]', got {c!r}", text, j)
    shape = tuple(k for k, _, _ in items)
    strong = bool(items[-1][1])
    for k, v, p in items:
        if k == "num" and v > MAX_REPEAT:
            raise LTLSyntaxError(f"Expected a repetition count of at most {MAX_REPEAT} (Spot's "
                                 f"limit), got {v}", text, p)
    source = text[start:j]
    if op == "X":
        if shape == ("]",) and strong:
            return _Token("X[!]", source, start), j
        if shape == ("num", "]"):
            return _Token("Xn", source, start, (items[0][1], items[0][1], strong)), j
        raise LTLSyntaxError(f"Expected 'X[n]', 'X[n!]' or 'X[!]', got {source!r}", text, start)
    if shape in (("num", "sep", "num", "]"),):
        lo, hi = items[0][1], items[2][1]
    elif shape in (("num", "sep", "]"), ("num", "sep", "inf", "]")):
        lo, hi = items[0][1], None
    else:
        raise LTLSyntaxError(f"Expected '{op}[n..m]' or '{op}[n..]' (two bounds, as Spot), "
                             f"got {source!r}", text, start)
    return _Token(op + "n", source, start, (lo, hi, strong)), j


def _symbol_token(text: str, i: int, spelling: str, kind: str) -> _Token:
    """The token of the operator symbol ``spelling`` at ``text[i]`` (kind from
    ``_SYMBOLS``); SERE/PSL operators are refused there."""
    if kind == "psl":
        raise LTLSyntaxError(f"Expected an LTL formula, got the SERE/PSL operator "
                             f"{spelling!r} (ltlrl reads LTL only)", text, i)
    if kind in ("post0", "post1"):
        return _Token("post", spelling, i, kind == "post1")
    return _Token(kind, spelling, i)


def _tokenize_infix(text: str) -> list[_Token]:
    toks: list[_Token] = []
    append = toks.append
    i, n = 0, len(text)
    after = False  # Spot's lexer state: after an atom or ')' (not_prop) or not (INITIAL)
    atom_initial, atom_after = _ATOM_INITIAL.match, _ATOM_AFTER.match
    while i < n:
        c = text[i]
        if c in _WS:
            i += 1
            continue
        if c == '"':
            name, j = _read_string(text, i)
            append(_Token("atom", text[i:j], i, name))
            i, after = j, True
            continue
        if c == "/" and text.startswith("/*", i):
            i = _skip_comment(text, i)
            continue
        if c in _PLAIN:  # a symbol that starts no word (the common case first)
            for spelling, kind in _SYMBOLS[c]:
                if text.startswith(spelling, i):
                    break
            else:
                raise LTLSyntaxError(f"Expected an atom, an operator or a parenthesis, got "
                                     f"{c!r}", text, i)
            tok = _symbol_token(text, i, spelling, kind)
            append(tok)
            if tok.kind != "post":
                after = kind == ")"
            i += len(spelling)
            continue
        # Words: the longest of an atom, a constant, a keyword or an operator letter wins;
        # on a tie the keyword or operator does (Spot's rule order).
        m = (atom_after if after else atom_initial)(text, i)
        atom_len = m.end() - i if m else 0
        if atom_len and (atom_len > 11 or c not in _KEYWORD_STARTS):  # 11: first_match
            # no keyword, constant or operator is as long: an atom
            name = m.group()
            append(_Token("atom", name, i, name))
            i, after = i + atom_len, True
            continue
        best_len, best = 0, None
        mc = _CONST.match(text, i) if c in "tTfF" else None
        if mc:
            best_len, best = 4 if mc.group()[0] in "tT" else 5, "const"
        if c in _LETTER_OPS:
            if c in "XFG":
                mb = _BRACKET.match(text, i)
                if mb and mb.group(2):  # X[] is X followed by [] (G)
                    if best_len < 1:
                        best_len, best = 1, "letter"
                elif mb and (mb.end() - i) > best_len:
                    best_len, best = mb.end() - i, "bracket"
            if best_len < 1:
                best_len, best = 1, "letter"
        for word, kind in _WORD_KEYWORDS.items():
            if len(word) > best_len and text.startswith(word, i):
                best_len, best = len(word), kind
        if atom_len > best_len:
            name = m.group()
            append(_Token("atom", name, i, name))
            i, after = i + atom_len, True
            continue
        if best is not None:
            word = text[i:i + best_len]
            if best == "const":
                append(_Token("true" if word[0] in "tT" else "false", word, i))
                i, after = i + best_len, False
            elif best == "letter":
                append(_Token(_LETTER_OPS[c], c, i))
                i, after = i + 1, False
            elif best == "bracket":
                tok, i = _read_bracket(text, c, i, i + best_len)
                append(tok)
                after = False
            elif best == "^":
                append(_Token("^", word, i))
                i, after = i + best_len, False
            else:
                raise LTLSyntaxError(f"Expected an LTL formula, got the PSL operator {word!r} "
                                     f"(ltlrl reads LTL only)", text, i)
            continue
        if c in "10":
            append(_Token("true" if c == "1" else "false", c, i))
            i, after = i + 1, False
            continue
        for spelling, kind in _SYMBOLS.get(c, ()):
            if text.startswith(spelling, i):
                break
        else:
            if c.isalnum() or c == "_":
                raise LTLSyntaxError(f"Expected an atom ([a-zA-Z_.][a-zA-Z0-9_.]* or a "
                                     f"quoted name), an operator or a parenthesis, got {c!r}",
                                     text, i)
            raise LTLSyntaxError(f"Expected an atom, an operator or a parenthesis, got {c!r}",
                                 text, i)
        tok = _symbol_token(text, i, spelling, kind)
        append(tok)
        if tok.kind != "post":
            after = kind == ")"
        i += len(spelling)
    append(_Token("end", "", n))
    return toks


# ---------------------------------------------------------------------- infix parser
class _Chain:
    """A pending n-ary '&' or '|' (built once, so a long chain is linear)."""

    __slots__ = ("op", "args", "depth")

    def __init__(self, op: str, args: list[Formula], depth: int) -> None:
        self.op, self.args, self.depth = op, args, depth


def _done(item: Formula | _Chain) -> Formula:
    if isinstance(item, _Chain):
        return Formula._make(item.op, tuple(item.args))
    return item


def _unary(tok: _Token, sub: Formula) -> tuple[Formula, int]:
    """Apply the prefix operator ``tok``; returns (formula, depth added)."""
    kind = tok.kind
    if kind == "!":
        return Not(sub), 1
    if kind in ("X", "X[!]", "F", "G"):
        return Formula._make(kind, (sub,)), 1
    lo, hi, strong = tok.value
    nxt = "X[!]" if strong else "X"
    if kind == "Xn":
        out = sub
        for _ in range(lo):
            out = Formula._make(nxt, (out,))
        return out, lo
    # F[lo..hi] / G[lo..hi]: Spot's nested_unop_range
    if hi is not None and hi < lo:
        lo, hi = hi, lo
    join = Or if kind == "Fn" else And
    out = sub
    added = 0
    if hi is None:
        out = Formula._make(kind[0], (out,))
        added = 1
    else:
        for _ in range(lo, hi):
            out = join(sub, Formula._make(nxt, (out,)))
            added += 2
    for _ in range(lo):
        out = Formula._make(nxt, (out,))
    return out, added + lo


def _parse_infix(text: str) -> Formula:
    toks = _tokenize_infix(text)
    if toks[0].kind == "end":
        raise LTLSyntaxError("Expected a formula, got an empty text", text, 0)
    operands: list[tuple[Formula | _Chain, int]] = []  # (item, depth)
    ops: list[_Token] = []  # prefix operators, binary operators and '('

    def error(reason: str, tok: _Token) -> LTLSyntaxError:
        return LTLSyntaxError(reason, text, tok.pos)

    def too_deep(tok: _Token) -> LTLSyntaxError:
        return error(f"Expected a formula nested at most {MAX_DEPTH} levels deep, got a "
                     f"deeper one", tok)

    def reduce_prefix() -> None:
        tok = ops.pop()
        item, depth = operands.pop()
        f, added = _unary(tok, _done(item))
        depth += added
        if depth > MAX_DEPTH:
            raise too_deep(tok)
        operands.append((f, depth))

    def reduce_binary() -> None:
        tok = ops.pop()
        right, dr = operands.pop()
        left, dl = operands.pop()
        kind = tok.kind
        if kind in ("&", "|"):
            rf = _done(right)  # never a chain of the same operator (left associative)
            rargs = rf.args if rf.op == kind else (rf,)
            if isinstance(left, _Chain) and left.op == kind:
                left.args.extend(rargs)
                left.depth = max(left.depth, dr + 1)
                operands.append((left, left.depth))
                return
            lf = _done(left)
            args = list(lf.args) if lf.op == kind else [lf]
            args.extend(rargs)
            depth = max(dl, dr) + 1
            operands.append((_Chain(kind, args, depth), depth))
            return
        depth = max(dl, dr) + 1
        if depth > MAX_DEPTH:
            raise too_deep(tok)
        a, b = _done(left), _done(right)
        if kind == "^":
            f = Xor(a, b)
        elif kind == "->":
            f = Implies(a, b)
        elif kind == "<->":
            f = Equiv(a, b)
        else:
            f = Formula._make(kind, (a, b))  # U R W M
        operands.append((f, depth))

    i = 0
    expect_operand = True
    while True:
        tok = toks[i]
        kind = tok.kind
        if expect_operand:
            if kind in _PREFIX:
                ops.append(tok)
                if len(ops) > 2 * MAX_DEPTH + 2:
                    raise too_deep(tok)
                i += 1
                continue
            if kind == "(":
                ops.append(tok)
                if len(ops) > 2 * MAX_DEPTH + 2:
                    raise too_deep(tok)
                i += 1
                continue
            if kind == "atom":
                f = Formula._make("ap", (), tok.value)
                i += 1
                if toks[i].kind == "post":
                    if not toks[i].value:
                        f = Not(f)
                    i += 1
                operands.append((f, 1))
            elif kind == "true":
                operands.append((TRUE, 1))
                i += 1
            elif kind == "false":
                operands.append((FALSE, 1))
                i += 1
            else:
                prev = toks[i - 1] if i else None
                if kind == "end" and prev is not None:
                    raise error(f"Expected a formula after {prev.text!r}, got the end of the "
                                f"formula", tok)
                raise error(f"Expected a formula (an atom, a constant, a prefix operator or "
                            f"'('), got {_describe(tok)}", tok)
            expect_operand = False
            continue
        # after an operand: reduce the prefix operators that bind to it
        while ops and ops[-1].kind in _PREFIX:
            reduce_prefix()
        info = _BINARY.get(kind)
        if info is not None:
            prec, right_assoc = info
            while ops and ops[-1].kind in _BINARY:
                top = _BINARY[ops[-1].kind][0]
                if top > prec or (top == prec and not right_assoc):
                    reduce_binary()
                else:
                    break
            ops.append(tok)
            i += 1
            expect_operand = True
            continue
        if kind == ")":
            while ops and ops[-1].kind != "(":
                reduce_binary()
            if not ops:
                raise error("Expected the end of the formula, got an unmatched ')'", tok)
            ops.pop()
            # a parenthesised chain is complete: later '&' starts a new level
            item, depth = operands.pop()
            operands.append((_done(item), depth))
            i += 1
            continue
        if kind == "end":
            while ops and ops[-1].kind != "(":
                reduce_binary()
            if ops:
                raise error(f"Expected ')' to close the '(' at position {ops[-1].pos}, got "
                            f"the end of the formula", tok)
            (item, depth), = operands
            if depth > MAX_DEPTH:
                raise too_deep(toks[0])
            return _done(item)
        if kind == "post":
            raise error(f"Expected an operator or the end of the formula, got {tok.text!r} "
                        f"(Wring's '=0'/'=1' follow an atom only)", tok)
        raise error(f"Expected an operator or the end of the formula, got {_describe(tok)}",
                    tok)


# ---------------------------------------------------------------------- LBT (prefix) syntax
_LBT_ATOM = re.compile(r"[a-zA-Z._][a-zA-Z0-9._]*")
_LBT_OPS = {"!": 1, "&": 2, "|": 2, "^": 2, "i": 2, "e": 2, "X": 1, "F": 1, "G": 1,
            "U": 2, "V": 2, "R": 2, "W": 2, "M": 2}


def _parse_lbt(text: str) -> Formula | None:
    """Spot's fallback reading: an LBT prefix formula (``& a b``, ``U p0 p1``, ``t``,
    ``f``); ``None`` when the text is not one."""
    i, n = 0, len(text)
    stack: list[list] = []  # [op, arity, args, depth]
    result: tuple[Formula, int] | None = None
    while True:
        while i < n and text[i] in _WS:
            i += 1
        if text.startswith("/*", i):
            try:
                i = _skip_comment(text, i)
            except LTLSyntaxError:
                return None
            continue
        if i >= n:
            return result[0] if result is not None and not stack else None
        if result is not None and not stack:
            return None  # trailing text
        c = text[i]
        leaf: Formula | None = None
        if c == '"':
            try:
                name, i = _read_string(text, i)
            except LTLSyntaxError:
                return None
            leaf = Formula._make("ap", (), name)
        else:
            m = _LBT_ATOM.match(text, i)
            if m and m.end() - i > 1:
                leaf = Formula._make("ap", (), m.group())
                i = m.end()
            elif c == "t":
                leaf, i = TRUE, i + 1
            elif c == "f":
                leaf, i = FALSE, i + 1
            elif c in _LBT_OPS:
                stack.append([c, _LBT_OPS[c], [], 0])
                if len(stack) > MAX_DEPTH:
                    return None
                i += 1
                continue
            elif m:
                leaf = Formula._make("ap", (), c)
                i += 1
            else:
                return None
        item = (leaf, 1)
        while stack:
            frame = stack[-1]
            frame[2].append(item[0])
            frame[3] = max(frame[3], item[1] + 1)
            if len(frame[2]) < frame[1]:
                break
            stack.pop()
            op, _, args, depth = frame
            if op == "!":
                f = Not(args[0])
            elif op in "XFG":
                f = Formula._make(op, (args[0],))
            elif op == "&":
                f = And(*args)
            elif op == "|":
                f = Or(*args)
            elif op == "^":
                f = Xor(*args)
            elif op == "i":
                f = Implies(*args)
            elif op == "e":
                f = Equiv(*args)
            else:
                f = Formula._make("R" if op == "V" else op, tuple(args))
            item = (f, depth)
        else:
            result = item


# ---------------------------------------------------------------------- entry point
def parse(text: str) -> Formula:
    """Parse an LTL formula written in Spot's syntax, as ``spot.formula`` reads it (see the
    module docstring; tested against Spot on generated texts).

    Raises :class:`LTLSyntaxError` (a ``ValueError``) with ``.position`` for malformed
    text, ``TypeError`` when ``text`` is not a string.
    """
    if isinstance(text, Formula):
        return text
    if not isinstance(text, str):
        raise TypeError(f"Expected an LTL formula as str, got {type(text).__name__}")
    try:
        return _parse_infix(text)
    except LTLSyntaxError:
        f = _parse_lbt(text)
        if f is None:
            raise
        return f
