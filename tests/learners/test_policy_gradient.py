"""REINFORCE estimators (Eqs. 2.40-2.50): unbiased against the exact gradient, and each
baseline reduces the variance as the thesis argues."""

from __future__ import annotations

import numpy as np

from ltlrl.learners import policy_evaluation, softmax
from ltlrl.learners._task import make_task
from ltlrl.learners.policy_gradient import _gradient
from ltlrl.learners.sampling import _run, start_states
from tests.learners.conftest import raw_mdp


def _tree():
    # 0 -> {1, 2} (stochastic), 1 and 2 -> terminal 3; every episode has exactly 2 steps
    P = np.zeros((4, 2, 4))
    P[0, 0, 1], P[0, 0, 2] = 0.7, 0.3
    P[0, 1, 1], P[0, 1, 2] = 0.4, 0.6
    P[1, :, 3] = P[2, :, 3] = P[3, :, 3] = 1.0
    r = 5.0 + np.array([[0.5, 0.0], [1.0, -0.5], [0.0, 2.0], [0.0, 0.0]])
    term = np.array([False, False, False, True])
    return raw_mdp(P), r, term


def _exact_gradient(mdp, r, term, theta, eps=1e-6):
    grad = np.zeros_like(theta)
    for idx in np.ndindex(*theta.shape):
        d = np.zeros_like(theta)
        d[idx] = eps
        up = policy_evaluation(mdp, softmax(theta + d), r, gamma=1.0, terminal=term).v[0]
        dn = policy_evaluation(mdp, softmax(theta - d), r, gamma=1.0, terminal=term).v[0]
        grad[idx] = (up - dn) / (2 * eps)
    return grad


def test_reinforce_estimators_are_unbiased_and_baselines_reduce_variance():
    mdp, r, term = _tree()
    theta = np.random.default_rng(0).normal(size=(4, 2))
    pi = softmax(theta)
    exact = _exact_gradient(mdp, r, term, theta)
    v_pi = policy_evaluation(mdp, pi, r, gamma=1.0, terminal=term).v
    task = make_task(mdp, r, terminal=term)
    rng = np.random.default_rng(1)
    B, m = 400, 10
    cdf = np.cumsum(pi, axis=1)
    est = {b: [] for b in ("none", "mean", "reward_to_go", "state")}
    for _ in range(B):
        ro = _run(task.sampler, cdf, start_states(task.model, None, m, rng), 5, term, rng)
        act = ro.active
        r_steps = task.step_rewards(ro.states[:, :-1][act], ro.actions[act],
                                    ro.states[:, 1:][act])
        for b in est:  # same rollouts for every baseline (paired comparison)
            g, _ = _gradient(pi, ro, r_steps, 1.0, b, v_pi)
            est[b].append(g[:3].ravel() / m)
    variances = {}
    for b, samples in est.items():
        x = np.array(samples)
        mean, se = x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(B)
        # unbiased: within 4.5 standard errors in every component
        assert np.all(np.abs(mean - exact[:3].ravel()) < 4.5 * se + 1e-9), (b, mean, exact)
        variances[b] = x.var(axis=0, ddof=1).sum()
        if b in ("mean", "state"):
            # the check has power: a zero (or sign-flipped) gradient would fail it
            assert np.any(np.abs(exact[:3].ravel()) > 9 * se), b
    # Eq. 2.42/2.43: a constant baseline cuts the variance of the large constant reward;
    # Eq. 2.48: rewards-to-go drop past rewards; a state baseline V(s_t) reduces it further
    assert variances["mean"] < 0.2 * variances["none"], variances
    assert variances["reward_to_go"] < 0.8 * variances["none"], variances
    assert variances["state"] < 0.2 * variances["reward_to_go"], variances
