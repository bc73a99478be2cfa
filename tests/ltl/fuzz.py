"""Seeded generators of LTL formula *texts* in Spot's syntax, for fuzzing the parser against
``spot.formula`` (tests/ltl/test_faults.py).

Two kinds of text, alternating:

- token soups: 1-9 random tokens (every operator spelling of Spot's LTL syntax, ``X[n]``,
  ``F[n..m]``, Wring's ``=0``, atom names that look like operators or constants, quoted
  names with escapes, comments), joined by random spacing, often none, so that tokens glue
  (``a`` ``U`` ``b`` -> ``aUb``, one atom in Spot);
- random formula trees printed with random operator spellings, random parentheses and
  random spacing: mostly well-formed, so that accepted formulas and precedences are
  compared too.

Texts on which Spot 2.13's parser misbehaves are drawn again (:func:`spot_may_fail`):
``X``, ``F`` or ``G`` followed by ``[]`` (Spot's ``X[]a`` = ``X G a``) can take minutes when
malformed (``F G[]`` took 124 s), and a quoted name whose characters start with ``/*``
(``"/*\n*/"``) makes Spot open a comment inside the quotes and abort the process with
``std::bad_alloc``. tests/ltl/test_faults.py checks those forms by hand.

Spot's SERE/PSL syntax (``{...}``, ``;``, ``[*]``, ``|->``, ...) is left out on purpose:
ltlrl reads LTL only and rejects it by name (see docs/ltl.md).
"""

from __future__ import annotations

import random
import re

__all__ = ["formula_texts", "char_texts", "spot_may_fail", "TOKENS", "ATOMS"]

#: operators of Spot's LTL syntax, in every spelling Spot's lexer knows
OPERATORS = [
    "!", "~", "¬", "&", "&&", "/\\", "∧", "∩", "*", "|", "||", "\\/", "+", "∨", "∪", "^", "xor",
    "⊕", "->", "-->", "=>", "→", "⟶", "⇒", "⟹", "<->", "<-->", "<=>", "↔", "⇔", "X", "F", "G",
    "U", "R", "V", "W", "M", "X[!]", "X [!]", "X[ !]", "Ⓧ", "()", "○", "◯", "[]", "□", "◻", "⬜",
    "<>", "◇", "⋄", "♢", "X[]", "F[]", "G[]", "X[2]", "X[0]", "X[1!]", "X[2", "F[1..2]",
    "F[0:1]", "G[1,2]", "F[2..$]", "G[1..]", "F[1 to 3!]", "G[2..1]", "F[2]", "G[..2]",
    "X[255]", "(", "(", ")", ")", "=0", "=1", "̅", "/* c */", "[", "]", "-", "<", "=", ",",
]
#: atom names, many of them looking like operators, constants or keywords
ATOMS = [
    "a", "b", "c", "p0", "p_1", "Wc", "FMB", "F1", "X0", "G1", "F1a", "Ua", "aUb", "aFb", "Xor",
    "xor", "xorb", "True", "tRUE", "true", "FALSE", "Falsey", "false", "first_match", "S", "T",
    "t", "f", "e", "i", ".", "a.b", "_", "M1", "Big", "Fa", "GFa", "XXb", "inf", "to", "V",
    "R2", "trueUa", '"a b"', '"U"', '"a\\"b"', '"a\\\\b"', '"a\\b"', '""', '"a', '"F1"',
    '"ä"', '"x\ty"', '"1"', '" "', '" a "', '"\t"', '"a \n b"', '"\\ "', '" \\ x"', '"a\\\rb"',
]
CONSTANTS = ["1", "0", "true", "false", "TRUE", "False", "tRuE"]
TOKENS = OPERATORS + ATOMS + CONSTANTS
SPACES = ["", "", "", " ", " ", " ", "  ", "\t", "\n"]

_UNARY = ["!", "~", "X", "F", "G", "X[!]", "()", "[]", "<>", "X[2]", "F[1..2]", "G[0:1]",
          "F[2..$]", "Ⓧ", "¬"]
_BINARY = ["&", "&&", "/\\", "*", "|", "||", "\\/", "+", "^", "xor", "->", "=>", "-->",
           "<->", "<=>", "<-->", "U", "R", "V", "W", "M", "∧", "∨", "→", "↔"]
_LEAVES = ["a", "b", "c", "p0", "Wc", "F1", "X0", "Ua", "Big", "S", "t", "f", "e", ".",
           "a.b", '"a b"', '"a\\"b"', '"a\\\\b"', "1", "0", "true", "FALSE", "xorb", "i"]


def _soup(rng: random.Random) -> str:
    n = rng.randint(1, 9)
    parts = []
    for _ in range(n):
        parts.append(rng.choice(TOKENS))
        parts.append(rng.choice(SPACES))
    if rng.random() < 0.5:
        parts.pop()
    return "".join(parts)


def _tree(rng: random.Random, depth: int) -> list[str]:
    """Tokens of a random formula tree, with random parentheses."""
    r = rng.random()
    if depth == 0 or r < 0.25:
        toks = [rng.choice(_LEAVES)]
        if rng.random() < 0.05:
            toks.append(rng.choice(["=0", "=1"]))
    elif r < 0.5:
        toks = [rng.choice(_UNARY)] + _tree(rng, depth - 1)
    else:
        toks = _tree(rng, depth - 1) + [rng.choice(_BINARY)] + _tree(rng, depth - 1)
    if rng.random() < 0.3:
        toks = ["("] + toks + [")"]
    return toks


def _printed_tree(rng: random.Random) -> str:
    toks = _tree(rng, rng.randint(1, 4))
    glue = rng.random()
    out = []
    for t in toks:
        out.append(t)
        # mostly single spaces; sometimes everything glued, sometimes random spacing
        out.append("" if glue < 0.2 else rng.choice(SPACES) if glue < 0.6 else " ")
    return "".join(out).strip(" ") if rng.random() < 0.9 else "".join(out)


def formula_texts(n: int, seed: int) -> list[str]:
    """``n`` formula texts (half token soups, half printed random trees), reproducible
    from ``seed``."""
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        text = _soup(rng) if len(out) % 2 == 0 else _printed_tree(rng)
        if not spot_may_fail(text):
            out.append(text)
    return out


#: the shape on which Spot's parser may take minutes (see the module docstring)
_SPOT_SLOW = re.compile(r"[XFG][ \t\n\r]*\[\]")


def spot_may_fail(text: str) -> bool:
    """Whether ``spot.formula(text)`` may hang or abort (see the module docstring; a
    quote and a comment opener anywhere in the text count)."""
    return bool(_SPOT_SLOW.search(text)) or ('"' in text and "/*" in text)


#: characters and short pieces for character-level texts
CHARS = (list('abFGXURWMVS!&|^-<>()[]"01 xortuefi$.=*+~/\\\t\n,:;2')
         + ["tru", "fal", "X[", "]", "!]", "..", "/*", "*/", '\\"', "inf", "to", "F[1..",
            "G[0:", "¬", "→", "◇"])


def char_texts(n: int, seed: int) -> list[str]:
    """``n`` texts of 1-14 random characters and short pieces of Spot's syntax (no texts
    on which Spot may fail), reproducible from ``seed``."""
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        text = "".join(rng.choice(CHARS) for _ in range(rng.randint(1, 14)))
        if not spot_may_fail(text):
            out.append(text)
    return out
