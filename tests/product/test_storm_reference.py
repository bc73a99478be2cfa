"""max_satisfaction against Storm (stormpy) as the oracle, and its policies checked by Storm.

Every model is handed to Storm from the same CSR arrays (``ltlrl.product.storm.to_stormpy``:
one row group per state) and checked with ``Pmax=? [ phi ]``, topological value iteration,
absolute precision 1e-12. Finite semantics (LTLf) is compared with Storm on the equivalent
co-safe formula. The returned product policies are checked by Storm too: the Markov chain
they induce on the product, labelled with the automaton's priorities, must satisfy the
parity condition with probability ``.probability``.

Step-bounded values (``horizon=T``) are checked against Storm's ``Pmax=? [ F<=T "accept" ]``
on the product handed over as it is (``product_to_stormpy``), against Storm's bounded until
``Pmax=? [ phi U<=T psi ]`` on the MDP itself (no product on Storm's side), and the
time-dependent policies by Storm on the chain they induce, unrolled over the ``T`` steps.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = [pytest.mark.requires_storm, pytest.mark.requires_spot]
# the module itself needs stormpy to be collected (ImportError too: a blocked import)
stormpy = pytest.importorskip("stormpy", exc_type=ImportError)
pytest.importorskip("spot", exc_type=ImportError)

from ltlrl.envs import chapter4_world  # noqa: E402
from ltlrl.envs.gridworld import GridWorld  # noqa: E402
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product import (LabelledMDP, compose, evaluate_policy,  # noqa: E402
                           evaluate_time_policy, max_satisfaction)
from ltlrl.product.satisfaction import _priorities, solve_product  # noqa: E402
from ltlrl.product.storm import (product_to_stormpy, storm_formula, storm_pmax,  # noqa: E402
                                 storm_probability, to_stormpy, to_stormpy_dtmc)

from .helpers import random_mdp  # noqa: E402

TOL = 1e-6

COSAFE = ["F(a & F b)", "a U b", "!b U (a & X b)", "F a | F b", "(F a) & X !b"]
SAFETY = ["G !b", "G(a -> X !b)", "!a W b"]
BUCHI = ["G F a", "G(a -> F b)", "G F a & G F b", "G F a | G F b"]
PARITY = ["F G a", "F G a | G F b", "F G !a & G F b", "G F a -> G F b"]

THESIS_LTL = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"
THESIS_COSAFE = ("(!o U (r1 & !o & (!o U (r3 & !o)))) | "
                 "(!o U (r2 & !o & (!o U (r3 & !o))))")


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


# ---------------------------------------------------------------- step-bounded (horizon=T)

BOUNDED_TOL = 1e-9
#: finite semantics is defined for every formula; over infinite words only co-safe ones
BOUNDED_FINITE = ["F(a & F b)", "a U b", "G F a", "F G a", "F a & G !b", "(F a) & X !b"]


def bounded_mdp(rng: np.random.Generator, n_states: int, n_actions: int) -> LabelledMDP:
    """A random MDP with 2-4 successors per choice, ``a`` on half the states and ``b`` on a
    quarter (so bounded values are often strictly between 0 and 1)."""
    P = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            k = int(rng.integers(2, min(4, n_states) + 1))
            P[s, a, rng.choice(n_states, k, replace=False)] = rng.dirichlet(np.ones(k))
    labels = [{x for x, p in (("a", 0.5), ("b", 0.25)) if rng.random() < p}
              for _ in range(n_states)]
    return LabelledMDP.from_dense(P, labels, int(rng.integers(n_states)), atoms={"a", "b"})


@pytest.mark.parametrize("formula,semantics", [(f, "infinite") for f in COSAFE]
                         + [(f, "finite") for f in BOUNDED_FINITE])
def test_bounded_values_match_storm_on_the_product(formula, semantics):
    """All product states, T in (1, 2, 7, 30), on random MDPs until 4 of them had values
    that are strictly between 0 and 1 and still change between T = 2 and T = 30."""
    rng = np.random.default_rng(sum(map(ord, formula)) + len(semantics))
    automaton = translate(formula, semantics=semantics)
    nontrivial = 0
    for _ in range(60):
        mdp = bounded_mdp(rng, int(rng.integers(3, 10)), int(rng.integers(1, 4)))
        product = compose(mdp, automaton)
        model = None
        values = []
        for T in (1, 2, 7, 30):
            sat = solve_product(product, horizon=T)
            if model is None:
                model = product_to_stormpy(product, sat.target)
            ref = storm_pmax(model, f'Pmax=? [ F<={T} "accept" ]', all_states=True)
            np.testing.assert_allclose(sat.values, ref, rtol=0, atol=BOUNDED_TOL,
                                       err_msg=f"{formula} {semantics} T={T}")
            values.append(sat.values)
        v2, v30 = values[1], values[-1]
        nontrivial += bool(np.any((v30 > 1e-6) & (v30 < 1 - 1e-6) & (v30 - v2 > 1e-6)))
        if nontrivial == 4:
            break
    assert nontrivial == 4, f"only {nontrivial} random MDPs with time-dependent values"


#: (LTL, semantics, Storm's PCTL path formula with the step bound as {T})
PCTL = [("F a", "infinite", 'F<={T} "a"'), ("F a", "finite", 'F<={T} "a"'),
        ("!b U a", "infinite", '!"b" U<={T} "a"'), ("!b U a", "finite", '!"b" U<={T} "a"'),
        ("F a & G !b", "finite", '!"b" U<={T} ("a" & !"b")')]


@pytest.mark.parametrize("formula,semantics,pctl", PCTL)
def test_bounded_until_matches_storm_on_the_mdp(formula, semantics, pctl):
    """Storm's bounded until on the MDP itself: checks our step count (the initial state's
    label is step 0) independently of the product construction."""
    rng = np.random.default_rng(sum(map(ord, formula + semantics)))
    for _ in range(8):
        mdp = bounded_mdp(rng, int(rng.integers(2, 9)), int(rng.integers(1, 4)))
        model = to_stormpy(mdp)
        for T in (1, 3, 12):
            sat = max_satisfaction(mdp, formula, semantics=semantics, horizon=T)
            ref = storm_pmax(model, f"Pmax=? [ {pctl.format(T=T)} ]")
            assert sat.probability == pytest.approx(ref, abs=BOUNDED_TOL), (formula, T)


def unrolled_chain(product, time_policy):
    """The Markov chain a time-dependent policy induces, over states ``(t, i)`` for
    ``t = 0..T`` (``t * S_p + i``); layer ``T`` loops on itself."""
    import scipy.sparse as sp

    T, S = time_policy.shape
    A = product.n_actions
    blocks = [[None] * (T + 1) for _ in range(T + 1)]
    for t in range(T):
        blocks[t][t + 1] = product.transitions[np.arange(S) * A + time_policy[t]]
    for t in range(T):
        blocks[t][t] = sp.csr_matrix((S, S))
    blocks[T][T] = sp.identity(S, format="csr")
    return sp.bmat(blocks, format="csr")


@pytest.mark.parametrize("formula,semantics", [("F(a & F b)", "infinite"),
                                               ("!b U (a & X b)", "infinite"),
                                               ("G F a", "finite")])
def test_time_policies_achieve_the_bounded_value_according_to_storm(formula, semantics):
    """Random MDPs until 3 had a value strictly between 0 and 1 from the initial state and
    a time policy that changes over time."""
    rng = np.random.default_rng(sum(map(ord, formula)) + 5)
    automaton = translate(formula, semantics=semantics)
    nontrivial = 0
    for _ in range(60):
        if nontrivial == 3:
            break
        mdp = bounded_mdp(rng, int(rng.integers(3, 9)), int(rng.integers(2, 4)))
        product = compose(mdp, automaton)
        T = int(rng.integers(2, 12))
        sat = solve_product(product, horizon=T)
        nontrivial += bool(1e-6 < sat.probability < 1 - 1e-6
                           and np.any(sat.time_policy != sat.time_policy[0]))
        chain = unrolled_chain(product, sat.time_policy)
        acc = np.tile(np.asarray(sat.target), T + 1)
        dtmc = to_stormpy_dtmc(chain, {"acc": acc}, product.initial)
        assert storm_probability(dtmc, 'P=? [ F "acc" ]') == pytest.approx(
            sat.probability, abs=BOUNDED_TOL)
        assert evaluate_time_policy(product, sat.time_policy)[product.initial] == \
            pytest.approx(sat.probability, abs=1e-13)
        # a stationary policy, by Storm on its (not unrolled) chain
        pi = rng.integers(0, product.n_actions, size=product.n_states)
        dtmc = to_stormpy_dtmc(product.transitions[np.arange(product.n_states)
                                                   * product.n_actions + pi],
                               {"acc": np.asarray(sat.target)}, product.initial)
        ref = storm_probability(dtmc, f'P=? [ F<={T} "acc" ]')
        assert evaluate_policy(product, pi, horizon=T)[product.initial] == pytest.approx(
            ref, abs=BOUNDED_TOL)
    assert nontrivial == 3, f"only {nontrivial} random MDPs with a time-dependent optimum"


def test_frozenlake_bounded_matches_storm():
    """FrozenLake 4x4 (slippery), cut at 200 steps as in examples/04_product_env.py."""
    gym = pytest.importorskip("gymnasium")
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    desc = env.unwrapped.desc.astype(str).ravel()

    def labeller(s):
        atoms = {"g"} if desc[s] == "G" else {"h"} if desc[s] == "H" else set()
        return atoms | ({"k"} if s == 2 else set())

    mdp = LabelledMDP.from_gymnasium(env, labeller, atoms={"g", "h", "k"})
    model = to_stormpy(mdp)
    for T in (20, 200):
        ref = storm_pmax(model, f'Pmax=? [ !"h" U<={T} "g" ]')
        assert max_satisfaction(mdp, "!h U g", horizon=T).probability == pytest.approx(
            ref, abs=BOUNDED_TOL)
        fin = max_satisfaction(mdp, "F g & G !h", semantics="finite", horizon=T)
        assert fin.probability == pytest.approx(ref, abs=BOUNDED_TOL)
        task = max_satisfaction(mdp, "F(k & F g) & G !h", semantics="finite", horizon=T)
        on_product = storm_pmax(product_to_stormpy(task.product, task.target),
                                f'Pmax=? [ F<={T} "accept" ]')
        assert task.probability == pytest.approx(on_product, abs=BOUNDED_TOL)
    unbounded = max_satisfaction(mdp, "F(k & F g) & G !h", semantics="finite").probability
    assert 0.8 < task.probability < unbounded - 0.01  # 200 steps cut the slow optimum


def test_open_field_with_warm_up_and_sweeps_matches_storm():
    """A 30x30 open field with 10% obstacles (~800 maybe states: the warm-up rounds and the
    optimistic sweeps run, not the small-batch path), finite-semantics reach and the thesis
    task, against Storm on the co-safe rewrites."""
    from ltlrl.envs.families import generate_map
    from ltlrl.product.reachability import SMALL_BATCH

    mdp = generate_map("open", 30, seed=1, density=0.1).to_mdp()
    for spec, storm_f in [("F a & G !o", "!o U (a & !o)"),
                          ("(F(a & F c) | F(b & F c)) & G !o",
                           "(!o U (a & !o & (!o U (c & !o)))) | "
                           "(!o U (b & !o & (!o U (c & !o))))")]:
        sat = max_satisfaction(mdp, spec, semantics="finite")
        maybe = (sat.values > 0) & (sat.values < 1)
        assert maybe.sum() > SMALL_BATCH
        assert sat.probability == pytest.approx(storm_pmax(mdp, storm_f), abs=1e-9)
        assert 0.1 < sat.probability < 1.0
