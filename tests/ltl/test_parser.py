"""Parsing, printing and syntactic classes of LTL formulas, with Spot as the reference."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ltlrl.ltl import Formula, LTLSyntaxError, parse
from ltlrl.ltl.formula import (FALSE, TRUE, And, Equiv, F, G, Implies, M, Not, Or, R,
                               StrongX, U, W, X, Xor, ap)

# ---------------------------------------------------------------------- strategies
ATOM_NAMES = ["a", "b", "c", "p0", "r_1", "xor", "true", "True", "FALSE", "Big", "a b", "x-y", "_u", "aUb",
              "alive"]


def formulas(max_leaves: int = 12):
    leaves = st.one_of(st.sampled_from(ATOM_NAMES).map(ap), st.sampled_from([TRUE, FALSE]))

    def extend(children):
        unary = st.sampled_from([Not, X, StrongX, F, G])
        binary = st.sampled_from([U, R, W, M, Xor, Implies, Equiv])
        return st.one_of(
            st.tuples(unary, children).map(lambda t: t[0](t[1])),
            st.tuples(binary, children, children).map(lambda t: t[0](t[1], t[2])),
            st.lists(children, min_size=2, max_size=3).map(lambda xs: And(*xs)),
            st.lists(children, min_size=2, max_size=3).map(lambda xs: Or(*xs)),
        )

    return st.recursive(leaves, extend, max_leaves=max_leaves)


# ---------------------------------------------------------------------- round trips
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas())
def test_print_parse_round_trip(f):
    assert parse(str(f)) == f
    assert hash(parse(str(f))) == hash(f)


@pytest.mark.requires_spot
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas())
def test_spot_reads_our_printing_as_the_same_formula(f):
    import spot
    from ltlrl.ltl.spot_backend import to_spot_formula

    # Spot's constructors normalise (sort, flatten, trivial rewritings) identically for
    # text and for constructor calls, so equal formulas mean the same parse tree.
    assert spot.formula(str(f)) == to_spot_formula(f)


@pytest.mark.requires_spot
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas())
def test_we_read_spots_printing(f):
    import spot
    from ltlrl.ltl.spot_backend import from_spot_formula, to_spot_formula

    sf = to_spot_formula(f)
    printed = str(sf)  # Spot's own printing: GFa, xor, 1/0, X[!], quoted names
    try:
        spot.formula(printed)
    except SyntaxError:
        # Spot prints the atoms `xor` and `first_match` bare and cannot read them back
        # (`a U xor`); we read Spot's syntax as Spot does, so we refuse them too.
        with pytest.raises(LTLSyntaxError):
            parse(printed)
        return
    g = parse(printed)
    reread = spot.formula(printed)
    assert to_spot_formula(g) == reread  # read as Spot reads it
    if reread == sf:  # Spot's printing of the atom `xor` after X is `Xxor`, one atom
        assert g == from_spot_formula(sf)


# Precedence and associativity, checked against Spot's parser.
PRECEDENCE_CASES = [
    "a -> b <-> c", "a <-> b -> c", "a -> b -> c", "a | b & c", "a & b | c ^ d",
    "a ^ b ^ c", "a xor b & c", "a U b U c", "a U b R c", "a M b W c", "F a U b",
    "!a U b", "X a U b", "G a -> F b", "!a & b", "a || b && c", "GFa", "FGa | GFb",
    "X[!]a", "X[!] X a", "a & F b U c | d", "true | 0", "1 -> a", '"a b" & c',
    "a R b & c", "(a -> b) -> c", "!(a U b)", "G(a -> X b) & F c", "TRUE | False",
    "Big & Xor", "Foo U aUb",
    "(F(r1 & F r3) | F(r2 & F r3)) & G !o",
]


@pytest.mark.requires_spot
@pytest.mark.parametrize("text", PRECEDENCE_CASES)
def test_precedence_matches_spot(text):
    import spot
    from ltlrl.ltl.spot_backend import to_spot_formula

    assert to_spot_formula(parse(text)) == spot.formula(text)
    assert parse(str(parse(text))) == parse(text)


def test_structure_of_simple_formulas():
    assert parse("a -> b <-> c") == Implies(ap("a"), Equiv(ap("b"), ap("c")))
    assert parse("a ^ b ^ c") == Xor(Xor(ap("a"), ap("b")), ap("c"))
    assert parse("a U b U c") == U(ap("a"), U(ap("b"), ap("c")))
    assert parse("F a U b") == U(F(ap("a")), ap("b"))
    assert parse("a & (b & c)") == parse("(a & b) & c") == And(ap("a"), ap("b"), ap("c"))
    assert parse("GFa") == G(F(ap("a")))
    assert parse("1") == TRUE and parse("false") == FALSE
    assert parse('"A b"') == ap("A b")
    assert str(ap("xor")) == '"xor"' and str(ap("true")) == '"true"'


# ---------------------------------------------------------------------- errors
MALFORMED = [
    ("F (a", 4), ("a &", 3), ("G", 1), ("(a))", 3), ("a $ b", 2), ("", 0), ("   ", 0),
    ("a b", 2), ("()", 2), ("( )", 2), ("a U", 3), ("!", 1), ("a & & b", 4), ("(a", 2), (")", 0),
    ('"abc', 0), ("a U U b", 4), ("2 & a", 0), ("X[2..3] a", 0), ("a -> ", 5),
    ("a ->> b", 4), ("a <- b", 2), ("a & |b", 4), ("F)", 1), ("a=b", 1), ("é", 0),
    ("((a) & (b)", 10), ("a U b)", 5),
]


@pytest.mark.parametrize("text,position", MALFORMED)
def test_malformed_input_reports_position(text, position):
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.position == position
    message = str(err).splitlines()
    # the text, then a caret under the position
    assert message[-2] == "  " + text
    assert message[-1] == "  " + " " * position + "^"
    assert "Expected" in message[0] and f"position {position}" in message[0]


def test_deep_nesting_is_a_syntax_error_not_a_recursion_error():
    with pytest.raises(LTLSyntaxError):
        parse("(" * 5000 + "a" + ")" * 5000)
    with pytest.raises(LTLSyntaxError):
        parse("!" * 5000 + "a")
    assert parse("(" * 100 + "a" + ")" * 100) == ap("a")


@settings(max_examples=250, deadline=None)
@given(st.text(alphabet='abFGXURWM!&|^-<>()[]"01 x$tre', max_size=25))
def test_arbitrary_text_parses_or_raises_syntax_error(text):
    try:
        f = parse(text)
    except LTLSyntaxError as err:
        assert 0 <= err.position <= len(text)
    else:
        assert isinstance(f, Formula)
        assert parse(str(f)) == f


def test_non_string_input_is_a_type_error():
    with pytest.raises(TypeError, match="Expected an LTL formula as str"):
        parse(42)


# ---------------------------------------------------------------------- Formula
def test_formula_is_immutable_hashable_and_structural():
    f = parse("F(a & X b)")
    with pytest.raises(AttributeError):
        f.op = "G"
    assert f == parse("F (a&X b)") and f != parse("F(a & X c)")
    assert len({f, parse("F(a & X b)"), parse("G a")}) == 2
    assert f.atoms == frozenset({"a", "b"})
    assert parse("true").atoms == frozenset()


def test_evaluate_propositional():
    f = parse("(a -> b) & !(c <-> a) ^ d")
    for label in [set(), {"a"}, {"a", "b"}, {"c", "d"}, {"a", "b", "c", "d"}]:
        a, b, c, d = (x in label for x in "abcd")
        assert f.evaluate(label) == (((not a) or b) and ((not (c == a)) != d))
    assert parse("a").evaluate(["a", "zzz"]) is True
    with pytest.raises(ValueError, match="Expected a propositional formula"):
        parse("F a").evaluate({"a"})


@pytest.mark.requires_spot
def test_syntactic_classes_match_spot_on_random_formulas():
    import spot
    gen = spot.randltl(["a", "b", "c"], seed=7, tree_size=(3, 18))
    checked = 0
    for sf in gen:
        f = parse(str(sf))
        assert f.is_cosafe() == sf.is_syntactic_guarantee(), str(sf)
        assert f.is_safety() == sf.is_syntactic_safety(), str(sf)
        checked += 1
        if checked == 600:
            break


def test_syntactic_classes_examples():
    assert parse("F(a & F b)").is_cosafe() and not parse("F(a & F b)").is_safety()
    assert parse("G !o").is_safety() and not parse("G !o").is_cosafe()
    assert parse("!G a").is_cosafe() and parse("!F a").is_safety()
    assert parse("a -> F b").is_cosafe() and not parse("F a -> b").is_cosafe()
    thesis = parse("(F(r1 & F r3) | F(r2 & F r3)) & G !o")
    assert not thesis.is_cosafe() and not thesis.is_safety()
