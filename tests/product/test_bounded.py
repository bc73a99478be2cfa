"""Step-bounded maximal satisfaction (``horizon=T``): hand-derived values, the time-dependent
policy, monotonicity and convergence to the unbounded value, argument checks. Storm's
``Pmax=? [ F<=T ... ]`` is the reference in tests/product/test_storm_reference.py."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from ltlrl.ltl import translate
from ltlrl.product import (LabelledMDP, compose, evaluate_policy, evaluate_time_policy,
                           max_satisfaction)
from ltlrl.product.graph import SparseGraph
from ltlrl.product.reachability import (action_dtype, evaluate_bounded_reachability,
                                        max_bounded_reachability)
from ltlrl.product.satisfaction import solve_product


SEMANTICS = ("finite", "infinite")


def corridor(n: int, p: float) -> LabelledMDP:
    """Cells 0..n, start 0, goal ``g`` at n (absorbing). Action 0 moves right with
    probability ``p`` and stays otherwise; action 1 moves left (stays at 0)."""
    P = np.zeros((n + 1, 2, n + 1))
    for s in range(n):
        P[s, 0, s + 1] = p
        P[s, 0, s] = 1 - p
        P[s, 1, max(s - 1, 0)] = 1.0
    P[n, :, n] = 1.0
    return LabelledMDP.from_dense(P, [set()] * n + [{"g"}], 0, atoms={"g"})


def binomial_tail(T: int, k: int, p: float) -> float:
    """P(Binomial(T, p) >= k): at least ``k`` moves right in ``T`` steps."""
    return sum(comb(T, j) * p**j * (1 - p) ** (T - j) for j in range(max(k, 0), T + 1))


def safe_or_risky() -> LabelledMDP:
    """s0: action 0 (safe) reaches the goal with 0.3 and stays with 0.7; action 1 (risky)
    reaches it with 0.6 and falls into a trap with 0.4. With k steps left,
    ``v_k = max(0.3 + 0.7 v_{k-1}, 0.6)``, so ``v_1 = 0.6`` (risky) and, for k >= 2, safe:
    ``v_k = 1 - 0.4 * 0.7**(k-1)``. Unbounded, safe reaches the goal surely."""
    P = np.zeros((3, 2, 3))
    P[0, 0, 1], P[0, 0, 0] = 0.3, 0.7
    P[0, 1, 1], P[0, 1, 2] = 0.6, 0.4
    P[1, :, 1] = P[2, :, 2] = 1.0
    return LabelledMDP.from_dense(P, [set(), {"g"}, set()], 0, atoms={"g"})


def random_mdp(rng: np.random.Generator, n_states: int, n_actions: int) -> LabelledMDP:
    P = rng.dirichlet(np.ones(n_states) * 0.4, size=(n_states, n_actions))
    P[P < 0.05] = 0.0
    P /= P.sum(axis=2, keepdims=True)
    labels = [{x for x in "abc" if rng.random() < 0.3} for _ in range(n_states)]
    return LabelledMDP.from_dense(P, labels, 0, atoms={"a", "b", "c"})


@pytest.mark.parametrize("semantics", SEMANTICS)
def test_corridor_is_a_binomial_tail(semantics):
    n, p = 4, 0.6
    mdp = corridor(n, p)
    for T in range(1, 13):
        sat = max_satisfaction(mdp, "F g", semantics=semantics, horizon=T)
        prod = sat.product
        assert sat.horizon == T and sat.semantics == semantics
        expected = np.array([binomial_tail(T, n - s, p) for s in prod.mdp_state])
        np.testing.assert_allclose(sat.values, expected, rtol=0, atol=1e-14)
        assert sat.probability == pytest.approx(binomial_tail(T, n, p), abs=1e-14)
        # the optimal move is "right" wherever the goal is still reachable in time
        steps_left = T - np.arange(T)[:, None]
        useful = (n - prod.mdp_state[None, :] <= steps_left) & ~sat.target[None, :]
        assert np.all(sat.time_policy[useful] == 0)
    # fewer steps than cells: impossible
    assert max_satisfaction(mdp, "F g", semantics=semantics, horizon=n - 1).probability == 0.0


@pytest.mark.parametrize("semantics", SEMANTICS)
def test_time_policy_turns_risky_at_the_end(semantics):
    mdp = safe_or_risky()
    for T in range(1, 15):
        sat = max_satisfaction(mdp, "F g", semantics=semantics, horizon=T)
        x0 = sat.product.initial
        assert sat.probability == pytest.approx(1 - 0.4 * 0.7 ** (T - 1), abs=1e-14)
        assert sat.time_policy.shape == (T, sat.product.n_states)
        expected = [0] * (T - 1) + [1]   # risky only with one step left
        assert sat.time_policy[:, x0].tolist() == expected
        assert sat.policy[x0] == expected[0] and sat.policy.dtype == np.int64
        np.testing.assert_array_equal(sat.policy, sat.time_policy[0])
        # the time policy achieves the value; the stationary policies do not
        np.testing.assert_allclose(evaluate_time_policy(sat.product, sat.time_policy),
                                   sat.values, rtol=0, atol=1e-15)
        S = sat.product.n_states
        safe = evaluate_policy(sat.product, np.zeros(S, dtype=np.int64), horizon=T)
        risky = evaluate_policy(sat.product, np.ones(S, dtype=np.int64), horizon=T)
        assert safe[x0] == pytest.approx(1 - 0.7**T, abs=1e-14)
        assert risky[x0] == pytest.approx(0.6, abs=1e-14)
        # 50/50: v_k = 0.5 (0.3 + 0.7 v_{k-1}) + 0.5 * 0.6 = 0.45 + 0.35 v_{k-1}
        mix = evaluate_policy(sat.product, np.full((S, 2), 0.5), horizon=T)
        assert mix[x0] == pytest.approx(0.45 / 0.65 * (1 - 0.35**T), abs=1e-14)
    unbounded = max_satisfaction(mdp, "F g", semantics=semantics)
    assert unbounded.probability == pytest.approx(1.0)
    assert unbounded.horizon is None and unbounded.time_policy is None


def test_satisfied_at_step_zero_and_unreachable_states():
    """The initial state's label is step 0: ``F g`` from a goal state has value 1 for every
    horizon; a state with no path to the goal has value 0 (and action 0)."""
    P = np.zeros((3, 1, 3))
    P[0, 0, 0] = P[1, 0, 2] = P[2, 0, 2] = 1.0
    for start, value in [(0, 1.0), (1, 0.0)]:
        mdp = LabelledMDP.from_dense(P, [{"g"}, set(), set()], start, atoms={"g"})
        for semantics in SEMANTICS:
            sat = max_satisfaction(mdp, "F g", semantics=semantics, horizon=1)
            assert sat.probability == value
            assert np.all(sat.time_policy == 0)


@pytest.mark.parametrize("spec,semantics", [("F(a & F b)", "infinite"),
                                            ("!c U (a & X b)", "infinite"),
                                            ("F(a & F b) & G !c", "finite"),
                                            ("G F a", "finite"), ("F a & G !b", "finite")])
def test_monotone_in_the_horizon_and_converges_to_the_unbounded_value(spec, semantics):
    rng = np.random.default_rng(sum(map(ord, spec)))
    automaton = translate(spec, semantics=semantics)
    gaps = []
    for _ in range(4):
        mdp = random_mdp(rng, int(rng.integers(3, 9)), int(rng.integers(1, 4)))
        product = compose(mdp, automaton)
        unbounded = solve_product(product)
        previous = np.zeros(product.n_states)
        for T in range(1, 41):
            sat = solve_product(product, horizon=T)
            assert np.all(sat.values >= previous - 1e-15), T
            assert np.all(sat.values <= unbounded.values + 1e-12), T
            np.testing.assert_array_equal(sat.target, unbounded.target)
            previous = sat.values
        gaps.append(np.max(unbounded.values - solve_product(product, horizon=1).values))
        far = solve_product(product, horizon=2000)
        np.testing.assert_allclose(far.values, unbounded.values, rtol=0, atol=1e-9)
    assert max(gaps) > 0.05  # the bound mattered on at least one of the MDPs


def test_frozenlake_converges_slowly_to_the_unbounded_value():
    """The FrozenLake task of examples/04_product_env.py: its optimum is slow (at 200 steps
    the bounded value is still 0.0136 below the unbounded 14/17 = 0.8235), monotone, and
    equal to the unbounded value to round-off by 3000 steps."""
    gym = pytest.importorskip("gymnasium")
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
    desc = env.unwrapped.desc.astype(str).ravel()

    def labeller(s):
        atoms = {"goal"} if desc[s] == "G" else {"hole"} if desc[s] == "H" else set()
        return atoms | ({"key"} if s == 2 else set())

    mdp = LabelledMDP.from_gymnasium(env, labeller, atoms={"goal", "hole", "key"})
    product = compose(mdp, translate("F(key & F goal) & G !hole", semantics="finite"))
    unbounded = solve_product(product).probability
    values = [solve_product(product, horizon=T).probability for T in (100, 200, 400, 3000)]
    assert np.all(np.diff(values) > 0)
    assert 0.80 < values[1] < unbounded - 0.01
    assert values[-1] == pytest.approx(unbounded, abs=1e-13)


@pytest.mark.parametrize("spec,semantics", [("F(a & F b)", "infinite"),
                                            ("a U b", "infinite"),
                                            ("F(a & F b) & G !c", "finite"),
                                            ("G(a -> X !b)", "finite")])
def test_time_policy_achieves_the_value_and_beats_other_policies(spec, semantics):
    rng = np.random.default_rng(sum(map(ord, spec)) + 1)
    automaton = translate(spec, semantics=semantics)
    for _ in range(5):
        mdp = random_mdp(rng, int(rng.integers(3, 9)), int(rng.integers(2, 4)))
        product = compose(mdp, automaton)
        S, A = product.n_states, product.n_actions
        T = int(rng.integers(1, 25))
        sat = solve_product(product, horizon=T)
        np.testing.assert_allclose(evaluate_time_policy(product, sat.time_policy), sat.values,
                                   rtol=0, atol=1e-13)
        unbounded = solve_product(product)
        slow = evaluate_policy(product, unbounded.policy, horizon=T)
        assert np.all(slow <= sat.values + 1e-13)
        for _ in range(5):
            pi = rng.integers(0, A, size=S)
            assert np.all(evaluate_policy(product, pi, horizon=T) <= sat.values + 1e-13)
            stochastic = rng.dirichlet(np.ones(A), size=S)
            assert np.all(evaluate_policy(product, stochastic, horizon=T) <= sat.values + 1e-13)
            timed = rng.integers(0, A, size=(T, S))
            assert np.all(evaluate_time_policy(product, timed) <= sat.values + 1e-13)


def test_stochastic_policy_is_the_mixture_of_its_actions():
    """A stochastic policy that puts probability 1 on one action equals the deterministic
    policy; at T = 1 the value is linear in the action probabilities."""
    rng = np.random.default_rng(2)
    mdp = random_mdp(rng, 6, 3)
    product = compose(mdp, translate("F(a & F b)"))
    S, A = product.n_states, product.n_actions
    pi = rng.integers(0, A, size=S)
    onehot = np.eye(A)[pi]
    for T in (1, 4, 9):
        np.testing.assert_allclose(evaluate_policy(product, onehot, horizon=T),
                                   evaluate_policy(product, pi, horizon=T), rtol=0, atol=1e-15)
    w = rng.dirichlet(np.ones(A), size=S)
    each = np.stack([evaluate_policy(product, np.full(S, a), horizon=1) for a in range(A)],
                    axis=1)
    np.testing.assert_allclose(evaluate_policy(product, w, horizon=1), (w * each).sum(axis=1),
                               rtol=0, atol=1e-15)


def test_reachability_engine_directly():
    """``max_bounded_reachability`` on the safe-or-risky MDP (no automaton)."""
    mdp = safe_or_risky()
    graph = SparseGraph.from_transitions(mdp.transitions, mdp.n_actions)
    target = np.array([False, True, False])
    res = max_bounded_reachability(graph, target, 3)
    np.testing.assert_allclose(res.values, [0.804, 1.0, 0.0], rtol=0, atol=1e-15)
    assert res.policy.shape == (3, 3) and res.policy.dtype == action_dtype(2) == np.int8
    assert res.policy[:, 0].tolist() == [0, 0, 1] and res.horizon == 3
    assert res.prob0.tolist() == [False, False, True]
    assert evaluate_bounded_reachability(graph, res.policy, target)[0] == pytest.approx(0.804)
    assert action_dtype(128) == np.int8 and action_dtype(129) == np.int16


def test_unbounded_result_is_unchanged():
    mdp = safe_or_risky()
    sat = max_satisfaction(mdp, "F g")
    assert sat.horizon is None and sat.time_policy is None
    assert repr(sat).startswith("Satisfaction(probability=1, semantics='infinite', product=")
    bounded = max_satisfaction(mdp, "F g", horizon=2)
    assert "horizon=2" in repr(bounded)
    for arr in (bounded.values, bounded.policy, bounded.time_policy, bounded.target):
        assert not arr.flags.writeable


@pytest.mark.parametrize("horizon", [0, -3, 2.0, 2.5, True, np.bool_(True), "3", [3]])
def test_bad_horizons_are_refused(horizon):
    mdp = safe_or_risky()
    product = compose(mdp, translate("F g"))
    with pytest.raises(ValueError, match="Expected horizon to be a positive int"):
        max_satisfaction(mdp, "F g", horizon=horizon)
    with pytest.raises(ValueError, match="Expected horizon to be a positive int"):
        solve_product(product, horizon=horizon)
    with pytest.raises(ValueError, match="Expected horizon to be a positive int"):
        evaluate_policy(product, np.zeros(product.n_states, dtype=np.int64), horizon=horizon)


def test_numpy_integer_horizons_are_accepted():
    sat = max_satisfaction(safe_or_risky(), "F g", horizon=np.int64(3))
    assert sat.horizon == 3 and type(sat.horizon) is int
    assert sat.probability == pytest.approx(0.804)


@pytest.mark.parametrize("spec", ["G !g", "F g & G !o", "!o W g",
                                  "G F g",
                                  "F G g"])
def test_infinite_words_tasks_that_are_not_cosafe_are_refused(spec):
    P = np.zeros((2, 1, 2))
    P[0, 0, 1] = P[1, 0, 1] = 1.0
    mdp = LabelledMDP.from_dense(P, [set(), {"g"}], 0, atoms={"g", "o"})
    with pytest.raises(ValueError, match="co-safe task .* or semantics='finite'"):
        max_satisfaction(mdp, spec, horizon=5)
    product = compose(mdp, translate(spec))
    with pytest.raises(ValueError, match="co-safe"):
        evaluate_policy(product, np.zeros(product.n_states, dtype=np.int64), horizon=5)
    with pytest.raises(ValueError, match="co-safe"):
        evaluate_time_policy(product, np.zeros((5, product.n_states), dtype=np.int64))
    # the same task read over the episode has a bounded value
    assert max_satisfaction(mdp, spec, semantics="finite", horizon=5).probability >= 0.0


def test_bad_policies_are_refused():
    product = compose(safe_or_risky(), translate("F g"))
    S, A = product.n_states, product.n_actions
    with pytest.raises(ValueError, match=r"shape \(3,\) .* or \(3, 2\)"):
        evaluate_policy(product, np.zeros(4, dtype=np.int64), horizon=2)
    with pytest.raises(ValueError, match=r"actions in \[0, 2\)"):
        evaluate_policy(product, np.full(S, 2), horizon=2)
    with pytest.raises(ValueError, match="sum to 1"):
        evaluate_policy(product, np.full((S, A), 0.4), horizon=2)
    with pytest.raises(ValueError, match="non-negative"):
        evaluate_policy(product, np.array([[1.5, -0.5]] * S), horizon=2)
    with pytest.raises(ValueError, match="only with a horizon"):
        evaluate_policy(product, np.full((S, A), 0.5))
    with pytest.raises(ValueError, match="integer actions"):
        evaluate_time_policy(product, np.zeros((3, S)))
    with pytest.raises(ValueError, match=r"shape \(T, 3\)"):
        evaluate_time_policy(product, np.zeros((0, S), dtype=np.int64))
    with pytest.raises(ValueError, match=r"actions in \[0, 2\)"):
        evaluate_time_policy(product, np.array([[0, 0, 0], [0, -1, 0]]))
