"""translate() with both backends and both readings, against Spot as the oracle.

Infinite words: our HOA is imported with ``spot.automaton`` and compared with Spot's own
translation by ``spot.are_equivalent``. Finite traces: each DFA is lifted to a Büchi
automaton over ``atoms + alive`` and compared with ``spot.translate(spot.from_ltlf(f))``
(see tests/ltl/helpers.py), and builtin and Spot DFAs are compared with an exact product
search (:func:`dfa_counterexample`).
"""

from __future__ import annotations

import sys

import pytest

from ltlrl.ltl import (BackendNotAvailableError, UnsupportedFormulaError, parse,
                       translate)

from .helpers import (THESIS_TASK, assert_residuals_are_state_languages, dfa_counterexample,
                      spot_equivalent, spot_finite_equivalent)

N_RANDOM = 100  # per family: co-safe, safety, conjunctions (300 fragment formulas)
N_RANDOM_FINITE = 120


def _random(spot, n, seed, priorities, keep):
    out = []
    seen = set()
    for sf in spot.randltl(["a", "b", "c", "d"], seed=seed, tree_size=(4, 20),
                           ltl_priorities=priorities):
        if sf.is_boolean() or str(sf) in seen or not keep(sf):
            continue
        seen.add(str(sf))
        out.append(sf)
        if len(out) == n:
            return out
    return out  # pragma: no cover


def fragment_formulas(spot):
    """Seeded random formulas of the builtin fragment (infinite words): syntactically
    co-safe, syntactically safe, and conjunctions of one of each."""
    cosafe = _random(spot, N_RANDOM, 11, "G=0,R=0,W=0", lambda f: f.is_syntactic_guarantee())
    safety = _random(spot, N_RANDOM, 12, "F=0,U=0,M=0", lambda f: f.is_syntactic_safety())
    conj = [spot.formula.And([c, s]) for c, s in zip(cosafe, reversed(safety))]
    return cosafe + safety + conj


@pytest.fixture(scope="module")
def spot():
    return pytest.importorskip("spot", exc_type=ImportError)


# ---------------------------------------------------------------------- thesis task
@pytest.mark.parametrize("backend", ["builtin", "spot"])
def test_thesis_task_infinite_equivalent_to_spot(spot, backend):
    aut = translate(THESIS_TASK, backend=backend)
    assert aut.acceptance == "buchi" and aut.n_states == 4
    assert spot_equivalent(aut, spot.formula(THESIS_TASK))


@pytest.mark.parametrize("backend", ["builtin", "spot"])
def test_thesis_task_finite_equivalent_to_spot_ltlf(spot, backend):
    aut = translate(THESIS_TASK, semantics="finite", backend=backend)
    assert aut.acceptance == "finite"
    assert spot_finite_equivalent(aut, spot.formula(THESIS_TASK))


@pytest.mark.parametrize("backend", [
    "builtin", pytest.param("spot", marks=pytest.mark.requires_spot)])
def test_thesis_task_two_readings(backend):
    episode = [set(), {"r2"}, set(), {"r3"}]
    fin = translate(THESIS_TASK, semantics="finite", backend=backend)
    inf = translate(THESIS_TASK, semantics="infinite", backend=backend)
    # Finite reading: the episode satisfies the task as soon as r3 follows r2 ...
    assert fin.accepts_finite(episode)
    assert not fin.accepts_finite(episode[:3])
    assert not fin.accepts_finite(episode + [{"o"}])
    # ... infinite reading: the same prefix is not yet a guarantee (o may still come).
    q = inf.run(episode)[-1]
    assert inf.is_accepting(q) and q not in inf.accepting_sinks()
    assert inf.step(q, {"o"}) in inf.rejecting_sinks()


# ---------------------------------------------------------------------- Spot backend
GENERAL = ["G F a", "F G a", "G(a -> F b)", "F G a | G F b", "G(a -> X(b U c))",
           "(G F a -> G F b) & F G c", "a U (b R F G c)", "X[!] a W G F b", "F(a <-> X G b)",
           "true", "false", "a ^ X a"]


@pytest.mark.parametrize("spec", GENERAL)
def test_spot_backend_deterministic_and_equivalent_on_general_ltl(spot, spec):
    aut = translate(spec, backend="spot")
    sp = spot.automaton(aut.to_hoa())
    assert sp.is_deterministic() and spot.is_complete(sp)
    assert spot.are_equivalent(sp, spot.translate(spec))
    assert aut.atoms == parse(spec).atoms


def test_spot_backend_buchi_when_possible_else_parity(spot):
    assert translate("G F a", backend="spot").acceptance == "buchi"
    assert translate("G(a -> F b)", backend="spot").acceptance == "buchi"
    fg = translate("F G a", backend="spot")
    assert fg.acceptance == "parity"
    # parity min even: the state seen infinitely often while a holds has an even priority
    q = fg.run([{"a"}] * 5)[-1]
    assert fg.priority(q) % 2 == 0
    q = fg.run([set()] * 5)[-1]
    assert fg.priority(q) % 2 == 1


def test_spot_backend_random_general_formulas(spot):
    n = 0
    for sf in spot.randltl(["a", "b", "c"], seed=3, tree_size=(4, 16)):
        aut = translate(str(sf), backend="spot")
        assert spot_equivalent(aut, sf), str(sf)
        n += 1
        if n == 60:
            break


def test_spot_backend_finite_atoms_are_the_formulas_own(spot):
    aut = translate("G(alive -> F b)", semantics="finite", backend="spot")
    assert aut.atoms == {"alive", "b"}
    aut = translate(THESIS_TASK, semantics="finite", backend="spot")
    assert aut.atoms == {"r1", "r2", "r3", "o"}


def test_missing_spot_raises_backend_not_available(monkeypatch):
    import ltlrl.ltl.spot_backend as sb

    monkeypatch.setitem(sys.modules, "spot", None)  # makes `import spot` fail
    monkeypatch.setattr(sb, "_spot", None)
    with pytest.raises(BackendNotAvailableError, match=r'pip install "ltlrl\[spot\]"') as info:
        translate("F a", backend="spot")
    assert isinstance(info.value, ImportError)
    aut = translate("F a", backend="auto")  # falls back to builtin
    assert aut.backend == "builtin"


# ---------------------------------------------------------------------- builtin vs Spot
def test_builtin_equivalent_to_spot_on_random_fragment_and_no_larger(spot):
    formulas = fragment_formulas(spot)
    assert len(formulas) == 3 * N_RANDOM
    not_larger = 0
    for sf in formulas:
        f = parse(str(sf))
        ours = translate(f, backend="builtin")
        assert ours.acceptance == "buchi"
        assert spot_equivalent(ours, sf), str(sf)
        theirs = translate(f, backend="spot")
        not_larger += ours.n_states <= theirs.n_states
    share = not_larger / len(formulas)
    print(f"\nbuiltin states <= Spot's on {not_larger}/{len(formulas)} = {share:.1%} "
          f"of random fragment formulas")
    assert share >= 0.95


def test_builtin_and_spot_agree_with_spot_ltlf_on_random_formulas(spot):
    n = smaller_or_equal = 0
    for sf in spot.randltl(["a", "b", "c"], seed=5, tree_size=(4, 16)):
        f = parse(str(sf))
        ours = translate(f, semantics="finite", backend="builtin")
        theirs = translate(f, semantics="finite", backend="spot")
        assert spot_finite_equivalent(ours, sf), str(sf)
        assert spot_finite_equivalent(theirs, sf), str(sf)
        assert dfa_counterexample(ours, theirs) is None, str(sf)
        smaller_or_equal += ours.n_states <= theirs.n_states
        n += 1
        if n == N_RANDOM_FINITE:
            break
    # the builtin DFA is the minimal DFA, so never larger than Spot's
    assert smaller_or_equal == n


def test_finite_next_is_weak_and_strong_next_is_strong():
    weak = translate("X a", semantics="finite", backend="builtin")
    strong = translate("X[!] a", semantics="finite", backend="builtin")
    assert weak.accepts_finite([set()]) and not strong.accepts_finite([set()])
    assert weak.accepts_finite([set(), {"a"}]) and strong.accepts_finite([set(), {"a"}])
    assert not weak.accepts_finite([set(), set()])
    g = translate("G a", semantics="finite", backend="builtin")
    assert g.accepts_finite([{"a"}] * 3) and not g.accepts_finite([{"a"}, set()])
    f = translate("F a", semantics="finite", backend="builtin")
    assert f.accepts_finite([set(), {"a"}]) and not f.accepts_finite([set(), set()])


def test_builtin_residuals_are_the_languages_of_their_states(spot):
    for spec in [THESIS_TASK, "a U b & G c", "(F a | G b) & X X c", "a W (b & X c)"]:
        assert_residuals_are_state_languages(translate(spec, backend="builtin"), spec)


def test_builtin_refuses_beyond_the_master_theorem_limit_and_names_it():
    # formulas outside the co-safe / safe / recurrence / persistence fragments translate
    # by the Master Theorem (tests/ltl/test_full_ltl.py); beyond its limit of 10 F/U/M
    # under G/R/W (2**n guesses) the builtin backend refuses and says why
    spec = "G(a -> b U (c U (b U (c U (b U (c U (b U (c U (b U (c U (b U G c)))))))))))"
    with pytest.raises(UnsupportedFormulaError) as info:
        translate(spec, backend="builtin")
    msg = str(info.value)
    assert "at most 10" in msg and "G(!a | b U c U" in msg and "backend='spot'" in msg
    # ... but every LTLf formula is fine
    assert translate(spec, semantics="finite", backend="builtin").acceptance == "finite"


def test_builtin_translates_the_formulas_it_refused_before():
    for spec in ["(a U F G b) U c", "a U (b R F G c)", "F a U G b"]:
        assert translate(spec, backend="builtin").acceptance == "parity"
    # (a & !b) -> (... W a) holds at once: G of it is true
    aut = translate("G((a & !b) -> ((b -> (!a U c)) W a))", backend="builtin")
    assert aut.n_states == 1 and aut.accepting_sinks() == {0}


def test_bad_options():
    with pytest.raises(ValueError, match="Expected semantics"):
        translate("a", semantics="lasso")
    with pytest.raises(ValueError, match="Expected backend"):
        translate("a", backend="ltl2ba")


def test_builtin_finite_residuals_are_the_ltlf_languages_of_their_states(spot):
    from ltlrl.ltl import Automaton

    for spec in [THESIS_TASK, "a U X[!] b", "G(a -> X b) & F c", "(a W b) | X X !a"]:
        aut = translate(spec, semantics="finite", backend="builtin")
        for q in range(aut.n_states):
            from_q = Automaton(aut.graph, initial=q, atoms=aut.atoms, acceptance="finite")
            res = aut.residual(q)
            # the residual is what the rest of the (non-empty) trace must satisfy
            assert spot_finite_equivalent(from_q, spot.formula(str(res))), (spec, q, str(res))


def test_spot_finite_with_an_atom_named_alive(spot):
    spec = "G(alive -> F b) & F alive"
    for backend in ["spot", "builtin"]:
        aut = translate(spec, semantics="finite", backend=backend)
        assert aut.atoms == {"alive", "b"}
        assert spot_finite_equivalent(aut, spot.formula(spec))


def test_from_hoa_reads_spots_own_hoa(spot):
    from ltlrl.ltl import Automaton

    for spec, opts in [("G F a & F b", ("deterministic", "complete", "sbacc", "buchi")),
                       ("F G a | G F b", ("deterministic", "complete", "sbacc",
                                          "parity min even", "colored")),
                       ("a U b", ("deterministic", "sbacc", "buchi"))]:  # not complete
        text = spot.translate(spec, *opts).to_str("hoa")
        aut = Automaton.from_hoa(text)
        assert spot.are_equivalent(spot.automaton(aut.to_hoa()), spot.translate(spec))


# ---------------------------------------------------------------------- hypothesis
def _small_formulas():
    from hypothesis import strategies as st

    from ltlrl.ltl.formula import (FALSE, TRUE, And, Equiv, F, G, Implies, M, Not, Or, R,
                                   StrongX, U, W, X, Xor, ap)

    leaves = st.one_of(st.sampled_from(["a", "b", "c"]).map(ap), st.sampled_from([TRUE, FALSE]))

    def extend(children):
        return st.one_of(
            st.tuples(st.sampled_from([Not, X, StrongX, F, G]), children).map(
                lambda t: t[0](t[1])),
            st.tuples(st.sampled_from([U, R, W, M, Xor, Implies, Equiv]), children,
                      children).map(lambda t: t[0](t[1], t[2])),
            st.tuples(children, children).map(lambda t: And(*t)),
            st.tuples(children, children).map(lambda t: Or(*t)),
        )

    return st.recursive(leaves, extend, max_leaves=7)


def test_hypothesis_builtin_matches_spot_on_all_operators(spot):
    from hypothesis import HealthCheck, given, settings

    @settings(max_examples=40, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(_small_formulas())
    def check(f):
        sf = spot.formula(str(f))
        fin = translate(f, semantics="finite", backend="builtin")
        assert spot_finite_equivalent(fin, sf), str(f)
        assert dfa_counterexample(fin, translate(f, semantics="finite", backend="spot")) is None
        try:
            inf = translate(f, backend="builtin")
        except UnsupportedFormulaError:
            return
        assert spot_equivalent(inf, sf), str(f)

    check()


def test_spot_conversion_routes_agree(spot):
    """The successor table read from Spot's implicit-label HOA printing (the fast route)
    equals the one computed from the BDD edge labels (the general route), with the same
    acceptance marks, sink completion and guards, on random formulas of both readings."""
    import numpy as np

    import ltlrl.ltl.spot_backend as sb

    n = 0
    for sf in spot.randltl(["a", "b", "c", "d"], seed=21, tree_size=(4, 18)):
        f = parse(str(sf))
        for semantics in ("infinite", "finite"):
            # one Spot automaton for both routes (Spot's state numbering may depend on
            # what the process translated before)
            aut, acceptance = sb._spot_automaton(f, semantics)
            fast = sb.from_twa(aut, acceptance=acceptance, atoms=f.atoms, formula=f)
            order = tuple(sorted(f.atoms.union(a.ap_name() for a in aut.ap())))
            slow = sb._from_twa_edges(aut, acceptance, order, f)
            assert fast.n_states == slow.n_states and fast.initial == slow.initial, str(sf)
            assert fast.atom_order == slow.atom_order
            assert np.array_equal(fast.valuation_table(), slow.valuation_table()), str(sf)
            assert fast._nodes == slow._nodes, str(sf)
            assert [fast.successors(q) for q in range(fast.n_states)] == \
                [slow.successors(q) for q in range(slow.n_states)], str(sf)
        n += 1
        if n == 60:
            break
