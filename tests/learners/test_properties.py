"""Laws that hold for every MDP (hypothesis): Bellman equations of the DP results, soft-VI
fixed point and bounds, reachability equations, sampler support."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlrl.learners import (TransitionSampler, max_reachability_probability, policy_evaluation,
                            policy_iteration, reachability_probability, soft_value_iteration,
                            value_iteration)
from tests.learners.conftest import random_mdp


@st.composite
def mdps(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    S = draw(st.integers(1, 12))
    A = draw(st.integers(1, 4))
    k = draw(st.integers(1, min(S, 4)))
    mdp = random_mdp(rng, S, A, k=k)
    r = rng.normal(size=(S, A)) * draw(st.sampled_from([0.1, 1.0, 10.0]))
    term = rng.random(S) < draw(st.sampled_from([0.0, 0.3]))
    gamma = draw(st.sampled_from([0.5, 0.9, 0.97]))
    return mdp, r, term, gamma, rng


@settings(max_examples=25, deadline=None)
@given(mdps())
def test_dp_results_satisfy_their_bellman_equations(case):
    mdp, r, term, gamma, rng = case
    S, A = r.shape
    P = mdp.transitions
    vi = value_iteration(mdp, r, gamma=gamma, terminal=term, tol=1e-12)
    pi_res = policy_iteration(mdp, r, gamma=gamma, terminal=term)
    np.testing.assert_allclose(vi.v, pi_res.v, atol=1e-8 * (1 + np.abs(r).max()) / (1 - gamma))
    backup = r + gamma * (P @ pi_res.v).reshape(S, A)
    backup[term] = 0.0
    np.testing.assert_allclose(pi_res.v, backup.max(axis=1), atol=1e-8 * (1 + np.abs(r).max()))
    policy = rng.dirichlet(np.ones(A), size=S)
    ev = policy_evaluation(mdp, policy, r, gamma=gamma, terminal=term)
    expect = (policy * (r + gamma * (P @ ev.v).reshape(S, A))).sum(axis=1)
    expect[term] = 0.0
    np.testing.assert_allclose(ev.v, expect, atol=1e-9 * (1 + np.abs(r).max()) / (1 - gamma))
    # no policy beats the optimum
    assert np.all(ev.v <= pi_res.v + 1e-8 * (1 + np.abs(r).max()) / (1 - gamma))


@settings(max_examples=25, deadline=None)
@given(mdps(), st.sampled_from([0.05, 0.5, 2.0]))
def test_soft_value_iteration_fixed_point_and_bounds(case, tau):
    mdp, r, term, gamma, _ = case
    S, A = r.shape
    res = soft_value_iteration(mdp, r, gamma=gamma, temperature=tau, terminal=term, tol=1e-11)
    q = r + gamma * (mdp.transitions @ res.v).reshape(S, A)
    q[term] = 0.0
    np.testing.assert_allclose(res.q, q, atol=1e-8)
    m = q.max(axis=1)
    lse = m + tau * np.log(np.exp((q - m[:, None]) / tau).sum(axis=1))
    lse[term] = 0.0
    np.testing.assert_allclose(res.v, lse, atol=1e-8 * (1 + np.abs(res.v).max()))
    np.testing.assert_allclose(res.policy.sum(axis=1), 1.0, atol=1e-12)
    hard = value_iteration(mdp, r, gamma=gamma, terminal=term, tol=1e-12).v
    slack = tau * np.log(A) / (1 - gamma)
    assert np.all(res.v >= hard - 1e-7) and np.all(res.v <= hard + slack + 1e-7)


@settings(max_examples=25, deadline=None)
@given(mdps())
def test_reachability_solves_its_equations(case):
    mdp, _, _, _, rng = case
    S, A = mdp.n_states, mdp.n_actions
    target = rng.random(S) < 0.25
    avoid = (rng.random(S) < 0.2) & ~target
    policy = rng.dirichlet(np.ones(A), size=S)
    x = reachability_probability(mdp, policy, target, avoid=avoid)
    assert np.all((x >= -1e-12) & (x <= 1 + 1e-12))
    step = (policy * (mdp.transitions @ x).reshape(S, A)).sum(axis=1)
    free = ~target & ~avoid
    np.testing.assert_allclose(x[free], step[free], atol=1e-9)
    assert np.all(x[target] == 1.0) and np.all(x[avoid] == 0.0)
    xmax, pol = max_reachability_probability(mdp, target, avoid=avoid)
    assert np.all(x <= xmax + 1e-9)
    np.testing.assert_allclose(reachability_probability(mdp, pol, target, avoid=avoid), xmax,
                               atol=1e-8)


@settings(max_examples=20, deadline=None)
@given(mdps())
def test_sampler_stays_in_the_support(case):
    mdp, _, _, _, rng = case
    P = mdp.transitions.tocsr()
    s = TransitionSampler(mdp)
    rows = rng.integers(0, P.shape[0], size=500)
    nxt = s.next_from_rows(rows, rng.random(500))
    for row, n in zip(rows, nxt):
        assert P[row, n] > 0
