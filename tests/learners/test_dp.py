"""Dynamic programming: hand-derived values, VI = PI = LP, soft VI -> hard VI."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

from ltlrl.learners import (ConvergenceError, max_reachability_probability, policy_evaluation,
                            policy_iteration, reachability_probability, soft_value_iteration,
                            value_iteration)
from tests.learners.conftest import chain_mdp, random_mdp, raw_mdp


def _two_state():
    # state 0: action 0 -> state 1 (reward 0), action 1 -> stay (reward 0)
    # state 1: action 0 -> terminal 2 with reward 1, action 1 -> back to 0 (reward 0)
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[0, 1, 0] = P[1, 0, 2] = P[1, 1, 0] = 1.0
    P[2, :, 2] = 1.0
    r = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    return raw_mdp(P), r


def test_value_iteration_hand_derived():
    mdp, r = _two_state()
    res = value_iteration(mdp, r, gamma=0.9, terminal=[2])
    np.testing.assert_allclose(res.v, [0.9, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(res.q[:2], [[0.9, 0.81], [1.0, 0.81]], atol=1e-9)
    assert res.policy[:2].tolist() == [0, 0]


def test_soft_value_iteration_single_state_closed_form():
    # one state, two self-loop actions: V = tau * log(sum_a exp(r_a / tau)) / (1 - gamma)
    mdp = raw_mdp(np.ones((1, 2, 1)))
    r = np.array([[1.0, 2.0]])
    for tau in (1.0, 0.5, 3.0):
        res = soft_value_iteration(mdp, r, gamma=0.8, temperature=tau)
        expected = tau * np.log(np.exp(1 / tau) + np.exp(2 / tau)) / 0.2
        np.testing.assert_allclose(res.v, [expected], rtol=1e-9)
        pol = np.exp(r[0] / tau) / np.exp(r[0] / tau).sum()
        np.testing.assert_allclose(res.policy[0], pol, rtol=1e-9)


def test_soft_value_iteration_eq_3_1_two_state():
    # one backup of Eq. 3.1 by hand, at the fixed point
    mdp, r = _two_state()
    res = soft_value_iteration(mdp, r, gamma=0.9, terminal=[2])
    v = res.v
    assert v[2] == 0.0
    np.testing.assert_allclose(v[1], np.log(np.exp(1.0) + np.exp(0.9 * v[0])), rtol=1e-9)
    np.testing.assert_allclose(v[0], np.log(np.exp(0.9 * v[1]) + np.exp(0.9 * v[0])), rtol=1e-9)
    np.testing.assert_allclose(res.policy.sum(axis=1), 1.0)
    np.testing.assert_allclose(res.q[1], [1.0, 0.9 * v[0]], rtol=1e-9)


def test_soft_value_iteration_large_rewards_do_not_overflow():
    mdp, r = _two_state()
    res = soft_value_iteration(mdp, 1000.0 * r, gamma=0.9, terminal=[2])
    assert np.all(np.isfinite(res.v)) and np.all(np.isfinite(res.policy))
    np.testing.assert_allclose(res.policy.sum(axis=1), 1.0)


def test_soft_value_iteration_forbidden_action():
    mdp, r = _two_state()
    r = r.copy()
    r[1, 1] = -np.inf
    res = soft_value_iteration(mdp, r, gamma=0.9, terminal=[2])
    assert res.policy[1, 1] == 0.0
    np.testing.assert_allclose(res.v[1], 1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_soft_vi_tends_to_hard_vi(seed):
    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng, 12, 3)
    r = rng.normal(size=(12, 3))
    hard = value_iteration(mdp, r, gamma=0.9)
    gaps = []
    for tau in (1.0, 0.1, 0.01, 0.001):
        soft = soft_value_iteration(mdp, r, gamma=0.9, temperature=tau)
        gap = np.max(np.abs(soft.v - hard.v))
        # soft values exceed hard ones by at most tau * log(A) / (1 - gamma)
        assert np.all(soft.v >= hard.v - 1e-8)
        assert gap <= tau * np.log(3) / 0.1 + 1e-8
        gaps.append(gap)
    assert gaps[-1] < 1e-2
    assert all(b < a for a, b in zip(gaps, gaps[1:]))
    # the low-temperature policy concentrates on the greedy action
    soft = soft_value_iteration(mdp, r, gamma=0.9, temperature=1e-3)
    assert np.mean(soft.policy[np.arange(12), hard.policy]) > 0.99


def _lp_values(mdp, r, gamma, terminal=None):
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.transitions.toarray().reshape(S, A, S)
    term = np.zeros(S, dtype=bool) if terminal is None else terminal
    A_ub, b_ub = [], []
    for s in range(S):
        if term[s]:
            continue
        for a in range(A):
            row = gamma * P[s, a].copy()
            row[s] -= 1.0
            row[term] = 0.0
            A_ub.append(row)  # -(v_s - gamma P v) <= -r
            b_ub.append(-r[s, a])
    bounds = [(0, 0) if term[s] else (None, None) for s in range(S)]
    res = linprog(np.ones(S), A_ub=np.array(A_ub), b_ub=np.array(b_ub), bounds=bounds,
                  method="highs")
    assert res.status == 0
    return res.x


def _random_problem(seed):
    """A random MDP (5-29 states, 2-4 actions), rewards N(0, 1), about 20% terminal states."""
    rng = np.random.default_rng(seed)
    S, A = int(rng.integers(5, 30)), int(rng.integers(2, 5))
    mdp = random_mdp(rng, S, A)
    return rng, mdp, rng.normal(size=(S, A)), rng.random(S) < 0.2


@pytest.mark.parametrize("seed", range(5))
def test_vi_equals_pi_equals_lp(seed):
    _, mdp, r, term = _random_problem(100 + seed)
    vi = value_iteration(mdp, r, gamma=0.95, terminal=term, tol=1e-12)
    pi = policy_iteration(mdp, r, gamma=0.95, terminal=term)
    lp = _lp_values(mdp, r, 0.95, term)
    np.testing.assert_allclose(vi.v, pi.v, atol=1e-8)
    np.testing.assert_allclose(pi.v, lp, atol=1e-6)
    ev = policy_evaluation(mdp, pi.policy, r, gamma=0.95, terminal=term)
    np.testing.assert_allclose(ev.v, pi.v, atol=1e-10)
    # the policy of value iteration is optimal too
    ev_vi = policy_evaluation(mdp, vi.policy, r, gamma=0.95, terminal=term)
    np.testing.assert_allclose(ev_vi.v, pi.v, atol=1e-6)


def test_policy_evaluation_matches_iterative_eq_2_21():
    rng = np.random.default_rng(7)
    mdp = random_mdp(rng, 20, 3)
    r = rng.normal(size=(20, 3))
    pi = rng.dirichlet(np.ones(3), size=20)
    exact = policy_evaluation(mdp, pi, r, gamma=0.9)
    v = np.zeros(20)
    P = mdp.transitions
    for _ in range(2000):
        v = (pi * (r + 0.9 * (P @ v).reshape(20, 3))).sum(axis=1)
    np.testing.assert_allclose(exact.v, v, atol=1e-9)
    np.testing.assert_allclose((pi * exact.q).sum(axis=1), exact.v, atol=1e-9)


def test_policy_evaluation_chain_hand_derived():
    # deterministic chain 0 -> 1 -> 2 (terminal), reward 1 per step, gamma = 1: V = [2, 1, 0]
    mdp = chain_mdp(3, slip=0.0)
    ev = policy_evaluation(mdp, np.array([1, 1, 1]), np.ones(3), gamma=1.0, terminal=[2])
    np.testing.assert_allclose(ev.v, [2.0, 1.0, 0.0])
    # with slip 0.5 every step advances with prob 1/2: expected steps 2 per cell
    mdp = chain_mdp(3, slip=0.5)
    ev = policy_evaluation(mdp, np.array([1, 1, 1]), np.ones(3), gamma=1.0, terminal=[2])
    np.testing.assert_allclose(ev.v, [4.0, 2.0, 0.0])


def test_policy_evaluation_improper_policy_gamma_one_is_an_error():
    mdp = chain_mdp(3, slip=0.0)
    with pytest.raises(ValueError, match="state 0 that never does"):
        policy_evaluation(mdp, np.array([0, 0, 0]), np.ones(3), gamma=1.0, terminal=[2])


def test_reachability_probability_hand_derived():
    # 0 -a-> {1: 0.3, 2: 0.7}; 1 is the target, 2 the avoid set; 3 loops forever
    P = np.zeros((4, 2, 4))
    P[0, 0, 1], P[0, 0, 2] = 0.3, 0.7
    P[0, 1, 3] = 1.0
    P[1, :, 1] = P[2, :, 2] = P[3, :, 3] = 1.0
    mdp = raw_mdp(P)
    tgt = np.array([False, True, False, False])
    avd = np.array([False, False, True, False])
    x = reachability_probability(mdp, np.array([0, 0, 0, 0]), tgt, avoid=avd)
    np.testing.assert_allclose(x, [0.3, 1.0, 0.0, 0.0])
    x = reachability_probability(mdp, np.full((4, 2), 0.5), tgt, avoid=avd)
    np.testing.assert_allclose(x, [0.15, 1.0, 0.0, 0.0])
    pmax, pol = max_reachability_probability(mdp, tgt, avoid=avd)
    np.testing.assert_allclose(pmax, [0.3, 1.0, 0.0, 0.0], atol=1e-12)
    assert pol[0] == 0


def test_max_reachability_policy_avoids_optimal_looking_self_loops():
    # chain with a "stay" action: staying has the same value as moving, but never reaches
    P = np.zeros((4, 2, 4))
    for s in range(4):
        P[s, 0, s] = 1.0
        P[s, 1, min(s + 1, 3)] = 1.0
    mdp = raw_mdp(P)
    tgt = np.array([False, False, False, True])
    pmax, pol = max_reachability_probability(mdp, tgt)
    np.testing.assert_allclose(pmax, 1.0)
    x = reachability_probability(mdp, pol, tgt)
    np.testing.assert_allclose(x, 1.0)


def test_bad_input_errors_name_the_problem():
    mdp, r = _two_state()
    with pytest.raises(ValueError, match=r"Expected reward of shape \(3, 2\) or \(3,\)"):
        soft_value_iteration(mdp, np.zeros((2, 2)), gamma=0.9)
    with pytest.raises(ValueError, match="gamma"):
        value_iteration(mdp, r, gamma=1.5)
    with pytest.raises(ValueError, match="temperature"):
        soft_value_iteration(mdp, r, gamma=0.9, temperature=0.0)
    bad = raw_mdp(np.full((2, 2, 2), 0.4))
    with pytest.raises(ValueError, match=r"row \(s=0, a=0\) to sum to 1, got sum 0.8"):
        value_iteration(bad, np.zeros(2), gamma=0.9)
    with pytest.raises(ValueError, match="attribute 'n_states'"):
        value_iteration(object(), np.zeros(2), gamma=0.9)


def test_soft_vi_nonconvergence_is_reported():
    mdp = raw_mdp(np.ones((1, 2, 1)))
    with pytest.raises(ConvergenceError, match="max_iter=5"):
        soft_value_iteration(mdp, np.zeros(1), gamma=0.99, max_iter=5, method="sweeps")


def test_works_on_labelled_mdp():
    product = importlib.import_module("ltlrl.product")
    LabelledMDP = getattr(product, "LabelledMDP", None)
    if LabelledMDP is None:
        pytest.skip("ltlrl.product.LabelledMDP not available yet")
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[0, 1, 0] = P[1, 0, 2] = P[1, 1, 0] = 1.0
    P[2, :, 2] = 1.0
    mdp = LabelledMDP.from_dense(P, [set(), set(), {"goal"}], 0)
    r = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    res = soft_value_iteration(mdp, r, gamma=0.9, terminal=[2], temperature=1e-4)
    np.testing.assert_allclose(res.v, [0.9, 1.0, 0.0], atol=1e-3)
    assert sp.issparse(mdp.transitions)


def _exact_soft_values(mdp, r, gamma, tau, term):
    """Soft values by exact policy evaluation (sparse LU) of the soft-optimal policy:
    ``V = r_pi + tau H(pi) + gamma P_pi V`` (reward ``r - tau log pi``), independent of the
    stopping rule under test."""
    pi = soft_value_iteration(mdp, r, gamma=gamma, temperature=tau, terminal=term,
                              tol=1e-13).policy
    return policy_evaluation(mdp, pi, r - tau * np.log(pi), gamma=gamma, terminal=term).v


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
def test_stopping_rule_bounds_the_error_by_tol(gamma):
    """Stopping at gamma/(1-gamma) * |V_n+1 - V_n| < tol guarantees |V - V*| < tol (a rule
    |V_n+1 - V_n| < tol would leave errors up to gamma/(1-gamma) * tol: 99 tol at 0.99)."""
    rng = np.random.default_rng(7)
    S, A = 12, 3
    mdp = random_mdp(rng, S, A)
    r = rng.normal(size=(S, A))
    term = np.zeros(S, dtype=bool)
    term[0] = True
    exact_hard = policy_iteration(mdp, r, gamma=gamma, terminal=term).v
    exact_soft = _exact_soft_values(mdp, r, gamma, 0.5, term)
    for tol in (1e-2, 1e-4, 1e-6):
        for v0 in (None, rng.normal(0.0, 50.0, S)):
            hard = value_iteration(mdp, r, gamma=gamma, terminal=term, tol=tol, v0=v0)
            soft = soft_value_iteration(mdp, r, gamma=gamma, temperature=0.5, terminal=term,
                                        tol=tol, v0=v0)
            assert np.max(np.abs(hard.v - exact_hard)) < tol
            assert np.max(np.abs(soft.v - exact_soft)) < tol


@pytest.mark.parametrize("seed", range(3))
def test_warm_start_equals_cold_start(seed):
    rng, mdp, r, term = _random_problem(200 + seed)
    S, A = r.shape
    tol = 1e-9
    for tau in (1.0, 0.3):
        cold = soft_value_iteration(mdp, r, gamma=0.9, temperature=tau, terminal=term, tol=tol)
        # from far away, from nearby values (another reward), from the solution itself
        near = soft_value_iteration(mdp, r + 0.05 * rng.normal(size=(S, A)), gamma=0.9,
                                    temperature=tau, terminal=term, tol=tol).v
        for v0 in (rng.normal(0.0, 100.0, S), near):
            warm = soft_value_iteration(mdp, r, gamma=0.9, temperature=tau, terminal=term,
                                        tol=tol, v0=v0)
            np.testing.assert_allclose(warm.v, cold.v, rtol=0, atol=2 * tol)
            np.testing.assert_allclose(warm.policy, cold.policy, rtol=0, atol=1e-7)
        assert (soft_value_iteration(mdp, r, gamma=0.9, temperature=tau, terminal=term, tol=tol,
                                     v0=near).iterations < cold.iterations)
        again = soft_value_iteration(mdp, r, gamma=0.9, temperature=tau, terminal=term, tol=tol,
                                     v0=cold.v)
        assert again.iterations <= 2
    hard_cold = value_iteration(mdp, r, gamma=0.9, terminal=term, tol=tol)
    hard_warm = value_iteration(mdp, r, gamma=0.9, terminal=term, tol=tol,
                                v0=rng.normal(0.0, 100.0, S))
    np.testing.assert_allclose(hard_warm.v, hard_cold.v, rtol=0, atol=2 * tol)


def test_warm_start_validation():
    mdp, r = _two_state()
    # a terminal state's initial value is ignored (V = 0 there)
    res = soft_value_iteration(mdp, r, gamma=0.9, terminal=[2], v0=[0.0, 0.0, 1e6])
    ref = soft_value_iteration(mdp, r, gamma=0.9, terminal=[2])
    np.testing.assert_allclose(res.v, ref.v, atol=2e-10)
    with pytest.raises(ValueError, match=r"v0 of shape \(3,\) .*got shape \(2,\)"):
        soft_value_iteration(mdp, r, gamma=0.9, v0=np.zeros(2))
    with pytest.raises(ValueError, match="finite initial values v0, got nan at state 1"):
        value_iteration(mdp, r, gamma=0.9, v0=[0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="v0 as a float array"):
        soft_value_iteration(mdp, r, gamma=0.9, v0="abc")


# ---------------------------------------------------------------- soft policy iteration (Newton)


@pytest.mark.parametrize("gamma", [0.9, 0.99, 0.999])
def test_soft_newton_equals_the_sweeps_to_2_tol(gamma):
    """Soft policy iteration (Newton, one sparse solve per step) and the sweeps stop by the
    same rule, so both are within tol of V* -- with terminal states, a forbidden action and
    two temperatures -- and the result is a fixed point of the soft Bellman operator."""
    rng, mdp, r, term = _random_problem(31)
    S, A = r.shape
    r = r.copy()
    r[1, 0] = -np.inf
    tol = 1e-9
    for tau in (1.0, 0.3):
        newton = soft_value_iteration(mdp, r, gamma=gamma, temperature=tau, terminal=term,
                                      tol=tol, method="newton")
        sweeps = soft_value_iteration(mdp, r, gamma=gamma, temperature=tau, terminal=term,
                                      tol=tol, method="sweeps")
        # at 0.999 the sweeps stop at the rounding level of values ~1000, 8 eps |V| / (1 - g)
        # ~ 2e-9 from V*: 1e-8 there
        atol = 2 * tol if gamma < 0.999 else 1e-8
        np.testing.assert_allclose(newton.v, sweeps.v, rtol=0, atol=atol)
        np.testing.assert_allclose(newton.policy, sweeps.policy, rtol=0, atol=1e-7)
        assert newton.policy[1, 0] == 0.0
        # the result is (nearly) a fixed point: sweeps started from it stay within atol
        again = soft_value_iteration(mdp, r, gamma=gamma, temperature=tau, terminal=term,
                                     tol=tol, method="sweeps", v0=newton.v)
        assert np.max(np.abs(again.v - newton.v)) < atol


def test_soft_newton_cost_does_not_grow_like_one_over_one_minus_gamma():
    """Sweeps need ~log(tol)/log(gamma) iterations (thousands at 0.999); Newton a handful
    of solves at every discount, and fewer still from a warm start."""
    rng, mdp, r, term = _random_problem(5)
    counts = []
    for gamma in (0.9, 0.99, 0.999):
        res = soft_value_iteration(mdp, r, gamma=gamma, terminal=term, method="newton")
        counts.append(res.iterations)
    assert max(counts) <= 20, counts
    sweeps = soft_value_iteration(mdp, r, gamma=0.999, terminal=term, method="sweeps",
                                  max_iter=1_000_000)
    assert sweeps.iterations > 50 * counts[-1]
    S, A = r.shape
    near = soft_value_iteration(mdp, r + 0.01 * rng.normal(size=(S, A)), gamma=0.999,
                                terminal=term).v
    warm = soft_value_iteration(mdp, r, gamma=0.999, terminal=term, v0=near)
    assert warm.iterations < counts[-1]


def test_soft_newton_arguments_and_nonconvergence():
    rng, mdp, r, term = _random_problem(6)
    with pytest.raises(ValueError, match="method 'auto', 'sweeps' or 'newton', got 'lu'"):
        soft_value_iteration(mdp, r, gamma=0.9, method="lu")
    with pytest.raises(ValueError, match="gamma < 1 for method='newton'"):
        soft_value_iteration(mdp, r, gamma=1.0, terminal=term, method="newton")
    with pytest.raises(ConvergenceError, match="max_iter=1 solves"):
        soft_value_iteration(mdp, r, gamma=0.99, terminal=term, method="newton", max_iter=1)
