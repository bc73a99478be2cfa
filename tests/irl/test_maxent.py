"""MaxEnt IRL (Eqs. 3.4-3.11) recovers the expert's feature expectations and behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.learners import soft_value_iteration

from .conftest import grid, rollout


def _problem(seed, n_demos=150, length=20, d=5):
    rng = np.random.default_rng(seed)
    mdp = grid(5, 5, slip=0.2)
    S, A = mdp.n_states, mdp.n_actions
    phi = rng.normal(size=(S, A, d))
    theta_true = rng.normal(size=d)
    expert = soft_value_iteration(mdp, phi @ theta_true, gamma=0.9).policy
    demos = rollout(mdp, expert, rng.integers(0, S, n_demos), length, rng)
    return mdp, phi, theta_true, expert, demos


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_maxent_matches_expert_feature_expectations(seed):
    mdp, phi, theta_true, expert, demos = _problem(seed)
    g = 0.9
    res = irl.maxent_irl(mdp, phi, demos, gamma=g, tol=1e-4, max_iter=2000, seed=seed,
                         learning_rate=0.2, progress=False)
    assert res.converged
    # recompute both feature expectations independently of the optimiser's bookkeeping
    mu_d = irl.feature_expectation(mdp, phi, irl.visitation_from_demonstrations(mdp, demos, gamma=g))
    mu_pi = irl.feature_expectation(mdp, phi, irl.visitation_from_policy(
        mdp, res.policy, demos, gamma=g, horizon="demonstrations"))
    assert np.max(np.abs(mu_d - mu_pi)) < 1e-4
    np.testing.assert_allclose(res.expert_feature_expectation, mu_d, rtol=1e-10)
    # the policy is the soft-VI policy of the returned theta (Eq. 3.4)
    np.testing.assert_allclose(res.policy, soft_value_iteration(mdp, phi @ res.theta, gamma=g).policy,
                               atol=1e-6)
    # the behaviour is recovered: much closer to the expert than the uniform policy is
    tv = 0.5 * np.abs(res.policy - expert).sum(axis=1).mean()
    tv_uniform = 0.5 * np.abs(0.25 - expert).sum(axis=1).mean()
    assert tv < 0.25 * tv_uniform
    # it explains the demonstrations nearly as well as the true reward does (relative to the
    # uniform policy; the discounted feature matching of Eq. 3.11 is not exactly the MLE)
    ll_true = irl.trajectory_log_likelihood(mdp, expert, demos).sum()
    ll_unif = irl.trajectory_log_likelihood(mdp, np.full(expert.shape, 0.25), demos).sum()
    assert (res.log_likelihood - ll_unif) > 0.95 * (ll_true - ll_unif)
    # and the reward direction is recovered
    cos = res.theta @ theta_true / np.linalg.norm(res.theta) / np.linalg.norm(theta_true)
    assert cos > 0.95
    hist = res.history["log_likelihood"]
    assert hist[-1] > hist[0]


def test_maxent_plain_gradient_ascent_and_state_features():
    mdp, phi, theta_true, expert, demos = _problem(5, d=3)
    res = irl.maxent_irl(mdp, phi, demos, gamma=0.9, optimizer="gradient", tol=1e-3,
                         max_iter=3000, seed=0, progress=False)
    assert res.converged
    assert np.max(np.abs(res.feature_expectation - res.expert_feature_expectation)) < 1e-3
    # state features (S, d) broadcast over actions, dense and sparse give the same result
    import scipy.sparse as sp

    S = mdp.n_states
    onehot = np.eye(S)[:, :6]
    r1 = irl.maxent_irl(mdp, onehot, demos, gamma=0.9, max_iter=30, seed=1, progress=False)
    r2 = irl.maxent_irl(mdp, sp.csr_matrix(onehot), demos, gamma=0.9, max_iter=30, seed=1,
                        progress=False)
    np.testing.assert_allclose(r1.theta, r2.theta, rtol=1e-9)
    np.testing.assert_allclose(r1.policy, r2.policy, rtol=1e-9)


def test_maxent_is_reproducible_and_validates():
    mdp, phi, _, _, demos = _problem(0, n_demos=20)
    a = irl.maxent_irl(mdp, phi, demos, gamma=0.9, max_iter=20, seed=3, progress=False)
    b = irl.maxent_irl(mdp, phi, demos, gamma=0.9, max_iter=20, seed=np.random.default_rng(3),
                       progress=False)
    np.testing.assert_array_equal(a.theta, b.theta)
    with pytest.raises(ValueError, match="optimizer"):
        irl.maxent_irl(mdp, phi, demos, gamma=0.9, optimizer="sgd", progress=False)
    with pytest.raises(ValueError, match=r"theta0 of shape \(5,\)"):
        irl.maxent_irl(mdp, phi, demos, gamma=0.9, theta0=[1.0], progress=False)
    with pytest.raises(ValueError, match="gamma"):
        irl.maxent_irl(mdp, phi, demos, gamma=1.5, progress=False)


def test_gradients_against_finite_differences():
    """Eq. 3.11 is the gradient of the MCE dual theta^T phi_D - E_s0 V_theta(s0) (infinite
    horizon); the exact likelihood gradient used by m_step="likelihood" matches finite
    differences of sum_i w_i log P(tau^i | theta)."""
    from ltlrl.irl.maxent import IRLProblem

    mdp, phi, theta_true, expert, demos = _problem(7, n_demos=12, length=6, d=3)
    rng = np.random.default_rng(0)
    w = rng.random(len(demos))
    theta = rng.normal(size=3)
    for temperature in (1.0, 0.5):
        prob = IRLProblem(mdp, phi, demos, gamma=0.8, temperature=temperature, horizon=None,
                          vi_tol=1e-13)
        starts = np.array([d.states[0] for d in demos])

        def dual(t):
            v = soft_value_iteration(mdp, phi @ t, gamma=0.8, temperature=temperature,
                                     tol=1e-13).v
            return t @ prob.expert_features(w) - (w @ v[starts]) / len(demos)

        def loglik(t):
            return prob.weighted_log_likelihood(prob.policy(t), w)

        pol = prob.policy(theta)
        g_maxent = prob.expert_features(w) - prob.policy_features(pol, w)
        g_exact = prob.likelihood_gradient(pol, w)
        h = 1e-5
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            fd_dual = (dual(theta + e) - dual(theta - e)) / (2 * h)
            fd_ll = (loglik(theta + e) - loglik(theta - e)) / (2 * h)
            if temperature == 1.0:
                assert g_maxent[k] == pytest.approx(fd_dual, rel=1e-5, abs=1e-7)
            assert g_exact[k] == pytest.approx(fd_ll, rel=1e-5, abs=1e-6)


def test_warm_started_soft_vi_gives_the_cold_started_result():
    """Warm starts (each soft VI from the nearest solved theta's values) change only the
    number of sweeps: theta, policy and history agree with cold starts to the tolerances."""
    from ltlrl.irl import maxent

    mdp, phi, _, _, demos = _problem(3, n_demos=40)
    runs = {}
    sweeps = {}
    orig = maxent.IRLProblem.solve

    for warm in (True, False):
        count = []

        def counting(self, theta, _orig=orig, _count=count):
            res = _orig(self, theta)
            _count.append(res.iterations)
            return res

        maxent.IRLProblem.solve = counting
        try:
            runs[warm] = irl.maxent_irl(mdp, phi, demos, gamma=0.9, max_iter=60, seed=4,
                                        learning_rate=0.2, warm_start=warm, progress=False)
        finally:
            maxent.IRLProblem.solve = orig
        sweeps[warm] = sum(count)
    w, c = runs[True], runs[False]
    np.testing.assert_allclose(w.theta, c.theta, rtol=0, atol=1e-6)
    np.testing.assert_allclose(w.policy, c.policy, rtol=0, atol=1e-6)
    np.testing.assert_allclose(w.history["log_likelihood"], c.history["log_likelihood"],
                               rtol=1e-8)
    assert sweeps[True] < 0.9 * sweeps[False]


def test_scaled_direction_by_hand_and_it_beats_the_plain_gradient():
    # the diagonally preconditioned M-step direction, recomputed from Algorithms 1-2 with
    # squared features; then its claim: with sparse features of very different frequencies
    # it climbs the weighted log-likelihood far faster than the plain MaxEnt gradient
    rng = np.random.default_rng(3)
    mdp = grid(5, 5, slip=0.2)
    S, A = mdp.n_states, mdp.n_actions
    rare = np.eye(S * A).reshape(S, A, S * A)[:, :, ::3]         # 34 sparse indicators,
    common = np.tile(np.eye(A), (S, 1, 1))                         # 4 common ones (actions)
    phi = np.concatenate([rare, common, rng.uniform(size=(S, A, 1))], axis=2)   # a dense one
    expert = soft_value_iteration(mdp, phi @ rng.normal(0, 2, phi.shape[2]), gamma=0.9).policy
    demos = rollout(mdp, expert, rng.integers(0, S, 30), 15, rng)
    prob = irl.maxent.IRLProblem(mdp, phi, demos, gamma=0.9)
    w = rng.uniform(0.2, 1.0, len(demos))
    theta = rng.normal(0, 0.5, phi.shape[2])
    pol = prob.policy(theta)
    Dd = irl.visitation_from_demonstrations(mdp, demos, gamma=0.9, responsibilities=w)
    Dp = irl.visitation_from_policy(mdp, pol, demos, gamma=0.9, responsibilities=w,
                                    horizon="demonstrations")
    m2 = 0.5 * (irl.feature_expectation(mdp, phi ** 2, Dd) + irl.feature_expectation(mdp, phi ** 2, Dp))
    want = (irl.feature_expectation(mdp, phi, Dd) - irl.feature_expectation(mdp, phi, Dp)) / \
        (m2 + 1e-3 * m2.mean())
    np.testing.assert_allclose(prob.scaled_direction(pol, w), want, rtol=1e-9, atol=1e-12)
    # the claim, on the chapter-3 driving task (42 situation x action indicators whose
    # counts differ by orders of magnitude, and the lateral position)
    from ltlrl.envs import driving

    task = driving.driving_task()
    rolls, _style = driving.generate_driving_demonstrations(task, n_per_style=10, length=30,
                                                            seed=0)
    demos = [irl.Trajectory(r.states, r.actions) for r in rolls]
    prob = irl.maxent.IRLProblem(task.mdp, task.features, demos, gamma=0.9)
    ones = np.ones(len(demos))
    zero = np.zeros(prob.dim)
    start = prob.weighted_log_likelihood(prob.policy(zero), ones)
    ends = {}
    for direction in ("scaled", "maxent"):
        _t, _p, obj, _s, acc = prob.m_step(zero, prob.policy(zero), ones, n_steps=15,
                                           step_size=0.5, direction=direction)
        assert obj >= start and acc >= 1
        ends[direction] = obj
    # the reference solves its soft VIs to the M-steps' tolerance (1e-6, not maxent_irl's
    # default 1e-8): the same log-likelihood to 1e-9 relative, in 3/4 of the time
    best = irl.maxent_irl(task.mdp, task.features, demos, gamma=0.9, max_iter=500, seed=0,
                          progress=False, vi_tol=prob.vi_tol).log_likelihood
    # 15 scaled steps close more than 90% of the gap to a 500-step Adam run (measured: 94%);
    # 15 plain steps close less than 80% (measured: 77%)
    gap = best - start
    assert ends["scaled"] - start > 0.9 * gap
    assert ends["maxent"] - start < 0.8 * gap


def test_scaled_direction_with_sparse_and_state_features_matches_dense():
    import scipy.sparse as sp

    rng = np.random.default_rng(0)
    mdp = grid(4, 4, slip=0.1)
    S, A = mdp.n_states, mdp.n_actions
    demos = rollout(mdp, np.full((S, A), 0.25), rng.integers(0, S, 10), 8, rng)
    Fs = rng.uniform(size=(S, 3)) * (rng.uniform(size=(S, 3)) > 0.5)
    Fsa = rng.uniform(size=(S, A, 5)) * (rng.uniform(size=(S, A, 5)) > 0.6)
    w = rng.uniform(size=10)
    pol = rng.dirichlet(np.ones(A), size=S)
    for dense, sparse in ((Fs, sp.csr_matrix(Fs)), (Fsa, sp.csr_matrix(Fsa.reshape(S * A, 5)))):
        a = irl.maxent.IRLProblem(mdp, dense, demos, gamma=0.9).scaled_direction(pol, w)
        b = irl.maxent.IRLProblem(mdp, sparse, demos, gamma=0.9).scaled_direction(pol, w)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    # state features broadcast over actions equal the same features given per action
    a = irl.maxent.IRLProblem(mdp, Fs, demos, gamma=0.9).scaled_direction(pol, w)
    b = irl.maxent.IRLProblem(mdp, np.repeat(Fs[:, None], A, axis=1), demos,
                              gamma=0.9).scaled_direction(pol, w)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
