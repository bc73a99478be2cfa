"""The builtin backend on full LTL over infinite words: recurrence (``G`` of a co-safe
formula) and persistence (``F`` of a safe one) parts, parity automata.

Oracles: Spot (language equivalence through HOA, Spot's pattern families) and Storm /
the Spot backend (``max_satisfaction`` on random MDPs).
"""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.ltl import UnsupportedFormulaError, translate
from ltlrl.product import LabelledMDP, compose, evaluate_policy, max_satisfaction
from ltlrl.product.satisfaction import solve_product

from ..product.helpers import random_mdp
from .helpers import assert_residuals_are_state_languages, spot_equivalent

BUCHI = ["G F a", "G(a -> F b)", "G F a & G F b", "G F a | G F b", "G F a & G F b & G !o",
         "G(a -> X F b) & G F b", "G(a -> F(b & F a))", "G(a -> (b U a)) & F b"]
PARITY = ["F G a", "F G a | G F b", "F G !a & G F b", "G F a -> G F b", "F G a & G F b",
          "(G F a -> G F b) & F G !b", "F G(a | X b)", "F(G a) & G(b -> F a)",
          "X F G a | (a U b)", "G F a <-> G F b"]
#: in the fragment only after lifting recurrence / persistence to the Boolean structure
LIFTED = ["F(a & G F b)", "G(a | F G b)", "G F(F a | G b)", "F G(G a | F !b)", "X G F(a & X b)",
          "F(a <-> X G b)", "G(a -> F G b)", "(G a) U b", "(F a) R b", "(G(a | F b)) U c"]
#: G(p | G psi) with p propositional and psi co-safe, and its dual F(p & F phi), phi safe
TRIGGERED = ["G(a -> G(b -> F c))", "G(a -> G(b -> (c & X F a)))", "F(a & F G b)",
             "X G(a -> G F b)", "G(a | b | G(c -> F a)) & F G b", "X X G(a | G F b)",
             "F(!a & F(b W c))"]
#: G(psi | G s), s propositional, psi co-safe (Dwyer's "after q until r" shapes), and its
#: dual F(phi & F p)
EXCUSED = ["G((a & !b & F b) -> (!c U b))", "G(F a | G b)", "G(a -> (F b | G c))",
           "F(a & !b & G(c | X a) & F b)", "G((a & F b) -> (!c U (b | (!c & a & X(!c U b)))))"]
#: p R psi (psi co-safe) and its dual p U phi (phi safe), p propositional
RELEASED = ["a U (b & G c)", "!a U G !(b & c)", "a R F b", "a R (b | F c)",
            "F a -> (!a U (a & (!b W (b W G !b))))", "X(a U G b) & G F c"]

#: formulas outside the fragments above, translated by the Master Theorem (Esparza,
#: Kretinsky, Sickert 2020): Boolean structure over "eventually af[X]_nu" monitors and
#: G F / F G components
MASTER = ["F a U G b", "(a U F G b) U c", "a U (b R F G c)", "(a & X b) R X(c R a)",
          "G(a -> X(!b W (b & F c)))", "G(a -> (b U (G c | G o)))",
          "G(a -> (!b U (b U (c R !b))))", "!a | ((b & X(!c U o)) R !c)"]

#: Spot's pattern families (spot.gen), all translated by the builtin backend;
#: LTL_LILY_PATTERNS 21, a co-safe | safe formula over 8 atoms that takes ~30 s, is left
#: out
FAMILIES = ["LTL_DAC_PATTERNS", "LTL_EH_PATTERNS", "LTL_HKRSS_PATTERNS", "LTL_P_PATTERNS",
            "LTL_SB_PATTERNS", "LTL_SEJK_PATTERNS", "LTL_LILY_PATTERNS"]

@pytest.fixture(scope="module")
def spot():
    return pytest.importorskip("spot", exc_type=ImportError)


@pytest.mark.parametrize("spec", BUCHI + PARITY + LIFTED + TRIGGERED + EXCUSED
                                  + RELEASED + MASTER)
def test_recurrence_and_persistence_equivalent_to_spot(spot, spec):
    aut = translate(spec, backend="builtin")
    # (G a) U b lifts to b | (G a & F b): co-safe and safe parts only, a weak Büchi automaton
    assert aut.acceptance == ("buchi" if spec in ("(G a) U b", "(F a) R b", "(a & X b) R X(c R a)")
                              else "parity")
    assert aut.backend == "builtin"
    assert spot_equivalent(aut, spot.formula(spec)), spec
    sp = spot.automaton(aut.to_hoa())
    assert sp.is_deterministic() and spot.is_complete(sp)


def test_residuals_are_the_languages_of_their_states(spot):
    for spec in ["G(a -> F b) & F c", "F G a | G F b", "G F a & G !b"]:
        assert_residuals_are_state_languages(translate(spec, backend="builtin"), spec)


def test_gf_by_hand():
    """G F a: priorities are even exactly on the states entered by reading a."""
    aut = translate("G F a", backend="builtin")
    q = aut.run([{"a"}, set(), {"a"}])[-1]
    assert aut.priority(q) % 2 == 0
    q = aut.run([{"a"}, set(), set()])[-1]
    assert aut.priority(q) % 2 == 1
    # F G a: the reverse
    fg = translate("F G a", backend="builtin")
    assert fg.priority(fg.run([{"a"}] * 4)[-1]) % 2 == 0
    assert fg.priority(fg.run([{"a"}] * 3 + [set()])[-1]) % 2 == 1


@pytest.mark.parametrize("family", FAMILIES)
def test_spot_patterns_equivalent(spot, family):
    import spot.gen as sg

    for i, sf in enumerate(sg.ltl_patterns(getattr(sg, family)), start=1):
        if family == "LTL_LILY_PATTERNS" and i == 21:
            continue
        aut = translate(str(sf), backend="builtin")
        assert spot_equivalent(aut, sf), (family, i, str(sf))


@pytest.mark.parametrize("spec", BUCHI + PARITY + LIFTED + TRIGGERED + EXCUSED
                                  + RELEASED + MASTER)
def test_max_satisfaction_builtin_equals_spot_backend(spot, spec):
    rng = np.random.default_rng(sum(map(ord, spec)))
    ours = translate(spec, backend="builtin")
    theirs = translate(spec, backend="spot")
    for _ in range(10):
        mdp = random_mdp(rng, int(rng.integers(2, 9)), int(rng.integers(1, 4)), atoms="abco")
        a = solve_product(compose(mdp, ours))
        b = solve_product(compose(mdp, theirs))
        assert a.probability == pytest.approx(b.probability, abs=1e-9), (spec, mdp)
        # the policy achieves the value (exact evaluation on the product)
        assert evaluate_policy(a.product, a.policy)[a.product.initial] == \
            pytest.approx(a.probability, abs=1e-9)


@pytest.mark.requires_storm
@pytest.mark.parametrize("spec", ["G F a", "G(a -> F b)", "F G a", "F G a | G F b",
                                  "G F a -> G F b", "G F a & G F b & G !o"])
def test_max_satisfaction_builtin_matches_storm(spec):
    from ltlrl.product.storm import storm_pmax

    rng = np.random.default_rng(sum(map(ord, spec)) + 3)
    for _ in range(8):
        mdp = random_mdp(rng, int(rng.integers(2, 8)), int(rng.integers(1, 4)), atoms="abco")
        sat = max_satisfaction(mdp, spec, backend="builtin")
        assert sat.probability == pytest.approx(storm_pmax(mdp, spec), abs=1e-6), (spec, mdp)


def test_patrolling_task_by_hand():
    """G F a & G F b & G !o on a 3-state MDP: s0 {} -> (act 0) s1 {a} or (act 1) s2 {b};
    s1, s2 -> s0. Patrolling forever is sure (probability 1); with s2 also labelled o it
    is impossible (b is only seen at an obstacle)."""
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[0, 1, 2] = 1.0
    P[1, :, 0] = P[2, :, 0] = 1.0
    mdp = LabelledMDP.from_dense(P, [set(), {"a"}, {"b"}], 0, atoms={"a", "b", "o"})
    spec = "G F a & G F b & G !o"
    assert max_satisfaction(mdp, spec, backend="builtin").probability == pytest.approx(1.0)
    bad = LabelledMDP.from_dense(P, [set(), {"a"}, {"b", "o"}], 0, atoms={"a", "b", "o"})
    assert max_satisfaction(bad, spec, backend="builtin").probability == pytest.approx(0.0)
    # 'G F a' alone on the obstacle MDP: still sure
    assert max_satisfaction(bad, "G F a", backend="builtin").probability == \
        pytest.approx(1.0)


#: more than MAX_MASTER (10) F/U/M under G/R/W and G/R/W under F/U/M in one part
TOO_MANY = "G(a -> b U (c U (b U (c U (b U (c U (b U (c U (b U (c U (b U G c)))))))))))"


def test_refused_beyond_the_master_theorem_limit():
    with pytest.raises(UnsupportedFormulaError, match="at most 10 F/U/M") as info:
        translate(TOO_MANY, backend="builtin")
    assert "backend='spot'" in str(info.value)
    assert translate(TOO_MANY, semantics="finite", backend="builtin").acceptance == "finite"


def test_random_formulas_equivalent(spot):
    """Seeded random LTL (spot.randltl, 3 atoms, all operators): the builtin backend
    translates every one, language-equivalent to Spot."""
    done = 0
    for i, sf in enumerate(spot.randltl(["a", "b", "c"], seed=5, tree_size=(5, 22))):
        if i == 400:
            break
        aut = translate(str(sf), backend="builtin")
        assert spot_equivalent(aut, sf), str(sf)
        done += 1
    assert done == 400


def test_master_theorem_and_zielonka_tree_sizes(spot):
    """States of formerly refused patterns and of the Zielonka-tree conversion (Lily 17
    had 730 states with the latest-appearance record), against Spot's."""
    import spot.gen as sg

    dac = list(sg.ltl_patterns(sg.LTL_DAC_PATTERNS))
    lily = list(sg.ltl_patterns(sg.LTL_LILY_PATTERNS))
    assert translate(str(dac[14]), backend="builtin").n_states == 7  # Dwyer 15, as Spot
    assert translate(str(dac[43]), backend="builtin").n_states <= 35  # Dwyer 44 (Spot: 27)
    assert translate(str(lily[16]), backend="builtin").n_states <= 19  # Lily 17 (Spot: 38)


def test_spot_can_be_blocked_for_a_whole_session():
    """LTLRL_BLOCK_SPOT=1 (tests/conftest.py) makes `import spot` and `import spot.gen`
    fail; translate(backend='auto') then uses the builtin backend on full LTL."""
    import os
    import subprocess
    import sys

    code = ("import tests.conftest\n"
            "for m in ('spot', 'spot.gen'):\n"
            "    try:\n"
            "        __import__(m)\n"
            "    except ImportError:\n"
            "        pass\n"
            "    else:\n"
            "        raise SystemExit(m + ' imported')\n"
            "from ltlrl.ltl import translate\n"
            "aut = translate('F a U G b')\n"
            "print(aut.backend, aut.acceptance)\n")
    env = dict(os.environ, LTLRL_BLOCK_SPOT="1")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["builtin", "parity"]
