"""max_satisfaction against Storm (stormpy) as the oracle, and its policies checked by Storm.

Every model is handed to Storm from the same CSR arrays (``ltlrl.product.storm.to_stormpy``:
one row group per state) and checked with ``Pmax=? [ phi ]``, topological value iteration,
absolute precision 1e-12. Finite semantics (LTLf) is compared with Storm on the equivalent
co-safe formula. The returned product policies are checked by Storm too: the Markov chain
they induce on the product, labelled with the automaton's priorities, must satisfy the
parity condition with probability ``.probability``.
"""

from __future__ import annotations

import numpy as np
import pytest

stormpy = pytest.importorskip("stormpy")
pytest.importorskip("spot")

from ltlrl.envs import chapter4_world  # noqa: E402
from ltlrl.envs.gridworld import GridWorld  # noqa: E402
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product import LabelledMDP, compose, max_satisfaction  # noqa: E402
from ltlrl.product.satisfaction import _priorities, solve_product  # noqa: E402
from ltlrl.product.storm import (storm_formula, storm_pmax, storm_probability,  # noqa: E402
                                 to_stormpy, to_stormpy_dtmc)

TOL = 1e-6

COSAFE = ["F(a & F b)", "a U b", "!b U (a & X b)", "F a | F b", "(F a) & X !b"]
SAFETY = ["G !b", "G(a -> X !b)", "!a W b"]
BUCHI = ["G F a", "G(a -> F b)", "G F a & G F b", "G F a | G F b"]
PARITY = ["F G a", "F G a | G F b", "F G !a & G F b", "G F a -> G F b"]

THESIS_LTL = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"
THESIS_COSAFE = ("(!o U (r1 & !o & (!o U (r3 & !o)))) | "
                 "(!o U (r2 & !o & (!o U (r3 & !o))))")


def random_mdp(rng: np.random.Generator, n_states: int, n_actions: int,
               atoms: str = "ab", p_label: float = 0.35) -> LabelledMDP:
    """A random MDP: every (s, a) has 1-3 successors with Dirichlet probabilities."""
    P = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            k = int(rng.integers(1, min(3, n_states) + 1))
            succ = rng.choice(n_states, k, replace=False)
            P[s, a, succ] = rng.dirichlet(np.ones(k))
    labels = [{x for x in atoms if rng.random() < p_label} for _ in range(n_states)]
    return LabelledMDP.from_dense(P, labels, int(rng.integers(n_states)), atoms=set(atoms))


def storm_policy_value(sat) -> float:
    """Storm's probability that the chain induced by ``sat.policy`` on the product satisfies
    the automaton's acceptance (parity min even; Büchi as priorities 0/1)."""
    prod = sat.product
    S, A = prod.n_states, prod.n_actions
    chain = prod.transitions[np.arange(S) * A + np.asarray(sat.policy)]
    if sat.semantics == "finite":
        labels = {"acc": np.asarray(prod.accepting)}
        dtmc = to_stormpy_dtmc(chain, labels, prod.initial)
        return storm_probability(dtmc, 'P=? [ F "acc" ]')
    prio = _priorities(prod.automaton)[prod.automaton_state]
    labels = {}
    terms = []
    for p in np.unique(prio):
        labels[f"eq{p}"] = prio == p
        labels[f"ge{p}"] = prio >= p
        if p % 2 == 0:
            terms.append(f'((G (F "eq{p}")) & (F (G "ge{p}")))')
    if not terms:
        return 0.0
    dtmc = to_stormpy_dtmc(chain, labels, prod.initial)
    return storm_probability(dtmc, f"P=? [ {' | '.join(terms)} ]")


def test_storm_formula_is_fully_parenthesised():
    assert storm_formula("F a & b") == '((F "a") & "b")'
    assert storm_formula("G(a -> F b)") == '(G ((!"a") | (F "b")))'
    assert storm_formula("a U b U c") == '("a" U ("b" U "c"))'


def test_storm_parses_loosely():
    """Why the printer parenthesises: Storm reads ``F "a" & "b"`` as ``F ("a" & "b")``."""
    P = np.zeros((2, 1, 2))
    P[0, 0, 1] = P[1, 0, 1] = 1.0
    mdp = LabelledMDP.from_dense(P, [{"b"}, {"a"}], 0)
    model = to_stormpy(mdp)
    assert storm_pmax(model, 'Pmax=? [ F "a" & "b" ]') == pytest.approx(0.0)
    assert storm_pmax(model, "F a & b") == pytest.approx(1.0)
    assert max_satisfaction(mdp, "F a & b").probability == pytest.approx(1.0)


@pytest.mark.parametrize("formula", COSAFE + SAFETY + BUCHI + PARITY)
def test_random_mdps_match_storm(formula):
    rng = np.random.default_rng(sum(map(ord, formula)))
    automaton = translate(formula)
    for _ in range(12):
        mdp = random_mdp(rng, int(rng.integers(2, 9)), int(rng.integers(1, 4)))
        sat = solve_product(compose(mdp, automaton))
        ref = storm_pmax(mdp, formula)
        assert sat.probability == pytest.approx(ref, abs=TOL), (formula, mdp)
        assert 0.0 <= sat.values.min() and sat.values.max() <= 1.0


@pytest.mark.parametrize("formula", ["F(a & F b)", "G F a", "G(a -> F b)", "F G a",
                                     "F G a | G F b", "G !b"])
def test_policies_achieve_the_value_according_to_storm(formula):
    rng = np.random.default_rng(sum(map(ord, formula)) + 7)
    automaton = translate(formula)
    for _ in range(6):
        mdp = random_mdp(rng, int(rng.integers(3, 9)), int(rng.integers(2, 4)))
        sat = solve_product(compose(mdp, automaton))
        assert storm_policy_value(sat) == pytest.approx(sat.probability, abs=TOL)


@pytest.mark.parametrize("formula", ["F(a & F b)", "G F a", "F G a"])
def test_values_from_every_start_state_match_storm(formula):
    """``values`` at ``(s, step(q0, L(s)))`` is Storm's Pmax from ``s``."""
    rng = np.random.default_rng(11)
    automaton = translate(formula)
    mdp = random_mdp(rng, 7, 2)
    model = to_stormpy(mdp)
    ref = storm_pmax(model, formula, all_states=True)
    for s in range(mdp.n_states):
        start = LabelledMDP.from_sparse(mdp.transitions, mdp.labels, s, atoms=mdp.atoms)
        sat = solve_product(compose(start, automaton))
        assert sat.probability == pytest.approx(ref[s], abs=TOL)


def test_finite_semantics_matches_storm_on_the_cosafe_rewrite_random():
    rng = np.random.default_rng(3)
    spec = "(F(a & F b)) & G !c"
    cosafe = "(!c U (a & !c & (!c U (b & !c))))"
    for _ in range(12):
        mdp = random_mdp(rng, int(rng.integers(2, 9)), int(rng.integers(1, 4)), atoms="abc",
                         p_label=0.3)
        sat = max_satisfaction(mdp, spec, semantics="finite")
        assert sat.semantics == "finite"
        assert sat.probability == pytest.approx(storm_pmax(mdp, cosafe), abs=TOL)
        assert storm_policy_value(sat) == pytest.approx(sat.probability, abs=TOL)


def test_chapter4_world_thesis_task():
    """The thesis task (Eq. 4.30) on the chapter-4 world: over the episode (finite
    semantics) it equals Storm's value of the co-safe rewrite; over infinite words it has
    probability 0 (a slip into an obstacle happens eventually), as Storm says too."""
    mdp = chapter4_world().to_mdp()
    fin = max_satisfaction(mdp, THESIS_LTL, semantics="finite")
    ref = storm_pmax(mdp, THESIS_COSAFE)
    assert fin.probability == pytest.approx(ref, abs=TOL)
    assert 0.5 < fin.probability < 1.0
    assert storm_policy_value(fin) == pytest.approx(fin.probability, abs=TOL)
    inf = max_satisfaction(mdp, THESIS_LTL, semantics="infinite")
    assert inf.probability == pytest.approx(storm_pmax(mdp, THESIS_LTL), abs=TOL)
    assert inf.probability == pytest.approx(0.0, abs=1e-12)
    cos = max_satisfaction(mdp, THESIS_COSAFE)
    assert cos.probability == pytest.approx(ref, abs=TOL)


@pytest.mark.parametrize("formula", ["G F r1 & G F r3", "G(r1 -> F r3)", "F G !o",
                                     "G F r3 & G !o", "F G (r1 | r2)"])
def test_grid_worlds_infinite_semantics_match_storm(formula):
    rng = np.random.default_rng(5)
    for width, height in [(6, 5), (9, 7)]:
        cells = rng.permutation(width * height)
        labels = {}
        for i, atom in enumerate(["r1", "r1", "r2", "r3", "r3", "o", "o", "o", "o"]):
            c = int(cells[i])
            labels[(c % width, c // width)] = {atom}
        grid = GridWorld(width, height, labels=labels, start=(0, 0), slip=0.2)
        mdp = grid.to_mdp()
        sat = max_satisfaction(mdp, formula)
        assert sat.probability == pytest.approx(storm_pmax(mdp, formula), abs=TOL)
        assert storm_policy_value(sat) == pytest.approx(sat.probability, abs=TOL)


def test_the_storm_policy_check_rejects_a_bad_policy():
    """The policy check has teeth: inside the end component {s0, s1} the action that stays
    on s0's self-loop never visits ``a``; Storm gives that policy 0, ours 1."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, 0, 0] = P[1, 1, 0] = 1.0
    mdp = LabelledMDP.from_dense(P, [set(), {"a"}], 0)
    sat = max_satisfaction(mdp, "G F a")
    assert sat.probability == pytest.approx(storm_pmax(mdp, "G F a")) == pytest.approx(1.0)
    assert storm_policy_value(sat) == pytest.approx(1.0)

    class Lazy:
        product, semantics = sat.product, sat.semantics
        policy = np.zeros(sat.product.n_states, dtype=np.int64)

    assert storm_policy_value(Lazy) == pytest.approx(0.0)


def test_frozenlake_matches_storm():
    """A gymnasium model (FrozenLake 4x4, slippery) through LabelledMDP.from_gymnasium."""
    gym = pytest.importorskip("gymnasium")
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    desc = env.unwrapped.desc.astype(str).ravel()

    def labeller(s):
        return {"g"} if desc[s] == "G" else {"h"} if desc[s] == "H" else set()

    mdp = LabelledMDP.from_gymnasium(env, labeller, atoms={"g", "h"})
    sat = max_satisfaction(mdp, "!h U g")
    ref = storm_pmax(mdp, "!h U g")
    assert sat.probability == pytest.approx(ref, abs=TOL)
    assert 0.5 < sat.probability < 1.0
    fin = max_satisfaction(mdp, "F g & G !h", semantics="finite")
    assert fin.probability == pytest.approx(ref, abs=TOL)
    assert storm_policy_value(fin) == pytest.approx(fin.probability, abs=TOL)
