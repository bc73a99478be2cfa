"""Bad input and faults of the LTL stage (issue 15): odd atom names, Spot failures, long and
deep formulas, the parser against Spot's on generated texts, and size warnings.

Where Spot is installed, it is the oracle (``spot.formula`` for the syntax, language
equivalence for the automata); where it is not, the Spot comparisons skip and the builtin
path is still tested against hand-derived answers.
"""

from __future__ import annotations

import time
import warnings

import pytest

from ltlrl.ltl import (LargeAutomatonWarning, LTLSyntaxError, SpotError,
                       UnsupportedFormulaError, parse, translate)
from ltlrl.ltl.builtin import MAX_CLAUSES
from ltlrl.ltl.formula import FALSE, TRUE, And, F, G, Not, Or, StrongX, U, X, ap
from ltlrl.ltl.parser import MAX_DEPTH
from ltlrl.ltl.translate import WARN_LOG2_ENTRIES, size_estimate

from .fuzz import char_texts, formula_texts
from .helpers import all_labels, dfa_counterexample, spot_equivalent, spot_finite_equivalent

try:
    import spot as _spot
except ImportError:  # pragma: no cover - depends on the machine
    _spot = None


@pytest.fixture(scope="module")
def spot():
    return pytest.importorskip("spot", exc_type=ImportError)


def chain(n: int, op: str) -> str:
    """``a op b op a op ...`` with ``n`` operands."""
    return f" {op} ".join("ab"[i % 2] for i in range(n))


# ---------------------------------------------------------------------- 1. atom names
# Spot's quoted atoms: a backslash takes the next character literally, line breaks are
# dropped. So "a\b" is the atom `ab` (Spot's reading; the Spot backend used to see `ab`
# while the builtin saw `a\b`), "a\\b" the atom `a\b`, "a\"b" the atom `a"b`.
QUOTED = [('"a\\b"', "ab"), ('"a\\\\b"', "a\\b"), ('"a\\"b"', 'a"b'), ('"a\\""', 'a"'),
          ('" "', ""), ('" a "', " a "), ('"a\n b"', "ab"), ('" \\ "', " "), ('"a b"', "a b"),
          ('""', ""), ('"a\nb"', "ab"), ('"a\\\rb"', "a\rb"),
          ('"F1"', "F1"), ('"true"', "true"), ('"x\ty"', "x\ty"), ('"ä"', "ä")]
ODD_NAMES = ["a\\b", 'a"b', "a\\", '"', "", " ", "  ", " a ", "\t", "a b", "a\rb", "/**",
             "a/*\\", "true", "tRuE", "xor",
             "first_match", "F1", "X0", "Wc", "U", "a.b", "ä", "x\ty", "\\\\", "/*", "*/"]


@pytest.mark.parametrize("text,name", QUOTED)
def test_quoted_atoms_are_read_as_spot_reads_them(text, name):
    assert parse(text) == ap(name)
    if _spot is not None:
        assert _spot.formula(text).ap_name() == name


@pytest.mark.parametrize("name", ODD_NAMES)
def test_odd_atom_names_print_and_read_back(name):
    f = And(ap(name), F(ap("b")))
    assert parse(str(f)) == f
    assert parse(str(f)).atoms == {name, "b"}


def test_unclosed_and_broken_quotes_are_syntax_errors_with_positions():
    for text, pos in [('"a\\" & F b', 0), ('F "abc', 2), ('"a\\', 2), ('a & "/*"', 5)]:
        with pytest.raises(LTLSyntaxError) as info:
            parse(text)
        assert info.value.position == pos, text


def test_atom_names_with_a_newline_are_refused():
    # Spot's syntax cannot write them (it drops line breaks inside quotes, and a
    # backslash before a newline is an error)
    with pytest.raises(ValueError, match="without a newline"):
        ap("a\nb")


@pytest.mark.parametrize("name", ODD_NAMES)
@pytest.mark.parametrize("semantics", ["finite", "infinite"])
def test_spot_and_builtin_agree_on_odd_atom_names(spot, name, semantics):
    texts = [f"{ap(name)} & F b", f"F({ap(name)} & X {ap(name)}) | G b",
             f"{ap(name)} U (b & !{ap(name)})"]
    for text in texts:
        f = parse(text)
        a = translate(text, backend="spot", semantics=semantics)
        b = translate(text, backend="builtin", semantics=semantics)
        assert a.atoms == b.atoms == f.atoms  # no phantom atom from a mis-quoted name
        if semantics == "finite":
            assert dfa_counterexample(a, b) is None, text
            assert spot_finite_equivalent(b, f), text  # f printed by us: read right by Spot
        else:
            assert spot_equivalent(b, f), text
            ours = spot.automaton(a.to_hoa())  # our HOA of odd names, read by Spot
            assert spot.are_equivalent(ours, spot.automaton(b.to_hoa())), text


# ---------------------------------------------------------------------- 2. Spot failures
GF17 = "GF" * 17 + "a"


def test_spot_failure_is_a_named_error(spot):
    # Spot: "RuntimeError: Too many acceptance sets used. The limit is 32."
    with pytest.raises(SpotError) as info:
        translate(GF17, semantics="finite", backend="spot")
    err = info.value
    assert isinstance(err, ValueError)
    assert isinstance(err.__cause__, RuntimeError)
    message = str(err)
    assert "G F G F" in message and "finite traces" in message
    assert "acceptance sets" in message and "backend='builtin'" in message


def test_builtin_translates_what_spot_cannot():
    # GF...GF a over finite traces: at every position a holds later, i.e. a holds at the
    # last position
    aut = translate(GF17, semantics="finite", backend="builtin")
    assert aut.n_states == 2
    for trace, accepted in [([{"a"}], True), ([set()], False), ([{"a"}, set()], False),
                            ([set(), set(), {"a"}], True)]:
        assert aut.accepts_finite(trace) == accepted


# ---------------------------------------------------------------------- 3. long and deep
def _check_propositional(aut, f, semantics):
    """A propositional formula is decided by the first letter (hand-derived)."""
    for label in all_labels(f.atoms):
        q = aut.step(aut.initial, label)
        if semantics == "finite":
            assert aut.accepts_finite([label]) == f.evaluate(label)
            assert aut.accepts_finite([label, set()]) == f.evaluate(label)
        else:
            assert (q in aut.accepting_sinks()) == f.evaluate(label)
            assert (q in aut.rejecting_sinks()) == (not f.evaluate(label))


@pytest.mark.parametrize("op", ["<->", "^"])
@pytest.mark.parametrize("semantics", ["finite", "infinite"])
def test_long_equivalence_and_xor_chains_are_linear_in_the_builtin(op, semantics):
    # 16-20 operands took 3.6 s / > 20 s (the normal form's tree doubles per operand),
    # 150 hit RecursionError; now the normal form is a hash-consed DAG
    for n in (20, 150, MAX_DEPTH - 1):
        text = chain(n, op)
        start = time.perf_counter()
        aut = translate(text, backend="builtin", semantics=semantics)
        assert time.perf_counter() - start < 5.0, n
        _check_propositional(aut, parse(text), semantics)
        assert len(aut.to_text()) < 10_000  # residuals print in the input's terms


@pytest.mark.parametrize("semantics", ["finite", "infinite"])
def test_chains_under_temporal_operators(spot, semantics):
    for text in ["G(" + chain(149, "^") + ")", "F(" + chain(60, "<->").replace("b", "X b") + ")",
                 "G(a -> X(" + chain(100, "<->").replace("b", "X b") + "))",
                 "(" + chain(150, "<->") + ") U b"]:
        f = parse(text)
        b = translate(text, backend="builtin", semantics=semantics)
        for q in range(b.n_states):
            str(b.residual(q))  # printable
        if semantics == "finite":
            assert dfa_counterexample(b, translate(text, backend="spot",
                                                   semantics="finite")) is None, text[:40]
        else:
            assert spot_equivalent(b, f), text[:40]


def test_exponential_residuals_stop_with_a_named_error():
    # the minimal DNF of X p0 ^ ... ^ X p13 has 2**13 clauses
    text = "G(" + " ^ ".join(f"X p{i}" for i in range(14)) + ")"
    start = time.perf_counter()
    with pytest.raises(UnsupportedFormulaError, match=f"at most {MAX_CLAUSES} clauses"):
        translate(text, backend="builtin", semantics="finite")
    assert time.perf_counter() - start < 5.0


def test_parsing_is_linear():
    # a 25k-atom conjunction took 8.6 s, 50k 38 s (quadratic)
    text = " & ".join(f"p{i}" for i in range(50_000))
    start = time.perf_counter()
    f = parse(text)
    assert time.perf_counter() - start < 5.0
    assert f.op == "&" and len(f.args) == 50_000 and len(f.atoms) == 50_000
    assert len(parse(" | ".join(["a", "b"] * 20_000)).args) == 40_000


@pytest.mark.parametrize("text", ["!" * 5000 + "a", "(" * 5000 + "a" + ")" * 5000,
                                  chain(10_000, "<->"), chain(10_000, "^"),
                                  chain(MAX_DEPTH + 2, "U"), "F(" * 400 + "a" + ")" * 400,
                                  "X[200] X[200] a", "F[0..200] a"],
                         ids=lambda t: t[:12] + f"...({len(t)})")
def test_deep_nesting_is_a_syntax_error_not_a_recursion_error(text):
    with pytest.raises(LTLSyntaxError, match=f"nested at most {MAX_DEPTH} levels") as info:
        parse(text)
    assert 0 <= info.value.position <= len(text)
    assert len(str(info.value)) < 600  # a window of the text, not all of it


def test_deep_lbt_formulas_are_refused_too():
    # Spot reads this LBT prefix formula (400 nested '&'); ltlrl refuses what is nested
    # deeper than MAX_DEPTH, whichever syntax
    text = "& " * 400 + "a " * 401
    with pytest.raises(LTLSyntaxError):
        parse(text)
    f = parse("& " * 100 + "a " * 101)  # & a & a ... a: one flat conjunction
    assert f.op == "&" and len(f.args) == 101


@pytest.mark.parametrize("backend", [
    "builtin", pytest.param("spot", marks=pytest.mark.requires_spot)])
def test_formulas_at_the_depth_limit_translate(backend):
    for text in ["X" * (MAX_DEPTH - 1) + "a", chain(MAX_DEPTH - 1, "U"),
                 "G(" + chain(MAX_DEPTH - 3, "^") + ")"]:
        for semantics in ("finite", "infinite"):
            aut = translate(text, backend=backend, semantics=semantics)
            aut.to_text()
            aut.to_hoa()


# ---------------------------------------------------------------------- 4. parser vs Spot
N_FUZZ = 4000


def _agree(spot, text: str) -> str:
    """'reject' / 'accept' when our parser and spot.formula agree on ``text``; else a
    description of the disagreement."""
    try:
        ours = parse(text)
    except LTLSyntaxError as err:
        assert 0 <= err.position <= len(text), (text, err.position)
        ours = None
    try:
        theirs = spot.formula(text)
    except SyntaxError:
        theirs = None
    if ours is None and theirs is None:
        return "reject"
    if ours is None or theirs is None:
        return f"{text!r}: ours {ours}, Spot {theirs}"
    from ltlrl.ltl.spot_backend import to_spot_formula

    if to_spot_formula(ours) != theirs or spot.formula(str(ours)) != theirs:
        return f"{text!r}: ours {ours}, Spot {theirs}"
    return "accept"


def test_parser_agrees_with_spot_on_generated_formulas(spot):
    # with the previous parser, 1,640 of these 6,000 texts disagreed (1,474 refused here
    # but read by Spot, 159 read differently, 7 accepted here only); the issue's own
    # generator found 245 of 6,000
    texts = formula_texts(N_FUZZ, seed=15) + char_texts(N_FUZZ // 2, seed=15)
    start = time.perf_counter()
    verdicts = [_agree(spot, t) for t in texts]
    elapsed = time.perf_counter() - start
    disagreements = [v for v in verdicts if v not in ("accept", "reject")]
    assert not disagreements, disagreements[:10]
    # both kinds are exercised
    assert verdicts.count("accept") > len(texts) // 4 and verdicts.count("reject") > len(texts) // 4
    assert elapsed < 10.0


def test_generated_formulas_parse_or_raise_syntax_errors_without_spot():
    for text in formula_texts(N_FUZZ, seed=16) + char_texts(N_FUZZ, seed=16):
        try:
            f = parse(text)
        except LTLSyntaxError as err:
            assert 0 <= err.position <= len(text)
        else:
            assert parse(str(f)) == f


# Spot's lexer and grammar, hand-derived from spot/parsetl/scantl.ll and parsetl.yy (and
# checked against Spot where installed)
a, b, c = ap("a"), ap("b"), ap("c")
SPOT_SYNTAX = [
    ("Wc", ap("Wc")), ("FMB", F(ap("MB"))), ("F1", ap("F1")), ("GF1", G(ap("F1"))),
    ("X0", ap("X0")), ("a Wc", parse("a W c")), ("a Ub", U(a, b)), ("aUb", ap("aUb")),
    ("(a)Ub", U(a, b)), ("Xor", X(ap("or"))), ("xor", ap("xor")), ("S & a", And(ap("S"), a)),
    ("trueUa", ap("trueUa")), ("tRuE", TRUE), ("FALSE", FALSE),
    ("a.b & .", And(ap("a.b"), ap("."))),
    ("X[2] a", X(X(a))), ("X[0] a", a), ("X[!] a", StrongX(a)), ("X [2!]a", StrongX(StrongX(a))),
    ("X[]a", X(G(a))), ("F[]a", F(G(a))), ("F[1..2] a", X(Or(a, X(a)))),
    ("G[1:2] a", X(And(a, X(a)))), ("F[3..1] a", parse("X(a | X(a | X a))")),
    ("F[2..$] a", X(X(F(a)))), ("G[1..] a", X(G(a))), ("F[1 to 2!] a", StrongX(Or(a, StrongX(a)))),
    ("a=0 & b=1", And(Not(a), b)), ("a=0Ub", U(Not(a), b)), ("~a", Not(a)), ("a /\\ b", And(a, b)),
    ("a \\/ b", Or(a, b)), ("a + b * c", Or(a, And(b, c))), ("a --> b", parse("a -> b")),
    ("a <=> b", parse("a <-> b")), ("a V b", parse("a R b")), ("()a", X(a)), ("[]<>a", G(F(a))),
    ("¬a ∧ ○b", And(Not(a), X(b))), ("Ⓧa", StrongX(a)), ("a /* c */ & b", And(a, b)),
    ("/* /* */ */ a", a), ("& a b", And(a, b)), ("U a b", U(a, b)), ("i t f", parse("1 -> 0")),
    ("F xor", F(ap("xor"))), ("F first_match", F(ap("first_match"))),
    ("first_matches", ap("first_matches")), ("G\n!o", G(Not(ap("o")))),
]


@pytest.mark.parametrize("text,expected", SPOT_SYNTAX)
def test_spot_syntax(text, expected):
    assert parse(text) == expected
    if _spot is not None:
        from ltlrl.ltl.spot_backend import to_spot_formula

        assert _spot.formula(text) == to_spot_formula(expected)


SPOT_REJECTS = [
    ("a S b", 2), ("1Ua", 1), ("xor & a", 0), ("a & xor", 4), ("F[2] a", 0), ("X[1..2] a", 0),
    ("X[255] a", 2), ("F[..2] a", 0), ("X [ ! ] a", 4), ("a = 0", 2), ("(a)=0", 3),
    ("a=0=1", 3), ("X[2] first_match", 5), ("/**/a", 0), ("a /* x", 2), ("a\x0b& b", 1), ("X/**/[2]a", 1),
]


@pytest.mark.parametrize("text,position", SPOT_REJECTS)
def test_spot_rejects(text, position):
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    assert info.value.position == position
    if _spot is not None:
        with pytest.raises(SyntaxError):
            _spot.formula(text)


@pytest.mark.parametrize("text", ["{a;b}", "a |-> b", "{a}[]-> b", "a[*]", "first_match(a)",
                                  "a ## b", "{a}!", "a : b", "□→ a"])
def test_sere_and_psl_operators_are_refused_by_name(text):
    # Spot reads some of these (SERE/PSL); ltlrl reads LTL only
    with pytest.raises(LTLSyntaxError, match="SERE/PSL|PSL operator|Expected"):
        parse(text)


# ---------------------------------------------------------------------- 5. large inputs
def _conjunction(q: str, n: int, op: str = "&") -> str:
    return f" {op} ".join(f"{q} p{i}" for i in range(n))


def test_size_estimate_on_hand_derived_cases():
    # independent goals multiply; safety parts of a conjunction and co-safe parts of a
    # disjunction collapse
    assert size_estimate(_conjunction("F", 12)) == (12, 12, 24)
    assert size_estimate(_conjunction("G", 12)) == (1, 12, 13)
    assert size_estimate(_conjunction("F", 12, "|")) == (1, 12, 13)
    assert size_estimate(_conjunction("G", 12, "|"), semantics="finite") == (12, 12, 24)
    assert size_estimate("(F(r1 & F r3) | F(r2 & F r3)) & G !o") == (2, 4, 6)
    assert size_estimate("a & b") == (0, 2, 2)


@pytest.mark.parametrize("backend", [
    "builtin", pytest.param("spot", marks=pytest.mark.requires_spot)])
def test_large_translation_warns_before_it_starts(backend):
    # F p0 & ... & F p11 ran > 60 s (Spot: 3.8 GB) without a word; the warning comes
    # first, so turning it into an error stops before any work
    text = _conjunction("F", 12)
    with warnings.catch_warnings():
        warnings.simplefilter("error", LargeAutomatonWarning)
        start = time.perf_counter()
        with pytest.raises(LargeAutomatonWarning, match=r"2\*\*12 = 4,096 states") as info:
            translate(text, backend=backend, semantics="finite")
        assert time.perf_counter() - start < 2.0
    assert isinstance(info.value, UserWarning)
    assert "F p0 & F p1" in str(info.value) and "12 atoms" in str(info.value)


@pytest.mark.parametrize("backend", [
    "builtin", pytest.param("spot", marks=pytest.mark.requires_spot)])
def test_no_warning_for_small_or_collapsing_formulas(backend):
    with warnings.catch_warnings():
        warnings.simplefilter("error", LargeAutomatonWarning)
        translate("(F(r1 & F r3) | F(r2 & F r3)) & G !o", backend=backend)
        assert size_estimate(_conjunction("F", 10)).entries_log2 < WARN_LOG2_ENTRIES
        # 2 states (+ sink): fast with both backends (the builtin explored 2**12 raw
        # states, 81 s, before its states were made canonical)
        start = time.perf_counter()
        for text in (_conjunction("G", 12), _conjunction("F", 12, "|")):
            aut = translate(text, backend=backend, semantics="finite")
            assert aut.n_states <= 3
        assert time.perf_counter() - start < 10.0
