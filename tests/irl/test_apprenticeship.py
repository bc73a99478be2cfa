"""Apprenticeship learning (Abbeel and Ng; Eqs. 2.57-2.63): the mixture's feature expectation
is within epsilon of the expert's."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.irl.apprenticeship import closest_point_in_hull
from ltlrl.learners import value_iteration

from .conftest import grid, rollout


def _setup(seed, expert_kind):
    rng = np.random.default_rng(seed)
    mdp = grid(4, 4)                                       # deterministic moves
    S, A = mdp.n_states, mdp.n_actions
    # features: 4 random state features in [0, 1]
    phi = rng.random((S, 4))
    if expert_kind == "optimal":
        w_true = rng.normal(size=4)
        det = value_iteration(mdp, phi @ w_true, gamma=0.9).policy
        expert = np.eye(A)[det]
    else:                                                  # a stochastic expert
        expert = rng.dirichlet(np.ones(A), size=S)
    starts = np.arange(S)
    return mdp, phi, expert, starts, rng


@pytest.mark.parametrize("method", ["projection", "max_margin"])
@pytest.mark.parametrize("seed", [0, 1])
def test_mixture_matches_expert_feature_expectations(method, seed):
    mdp, phi, expert, starts, rng = _setup(seed, "optimal" if seed == 0 else "stochastic")
    g = 0.9
    # the expert's exact feature expectation from these starts: its infinite-horizon visitation
    start_demos = [irl.Trajectory([s], []) for s in starts]
    mu_exact = irl.feature_expectation(mdp, phi, irl.visitation_from_policy(mdp, expert,
                                                                            start_demos, gamma=g))
    # long demonstrations (gamma^T < 1e-9); for the stochastic expert use many of them
    reps = 1 if seed == 0 else 40
    demos = rollout(mdp, expert, np.repeat(starts, reps), 200, rng)
    mu_e = irl.feature_expectation(mdp, phi, irl.visitation_from_demonstrations(mdp, demos, gamma=g))
    if seed == 0:
        np.testing.assert_allclose(mu_e, mu_exact, atol=1e-7)
    eps = 1e-2
    res = irl.apprenticeship(mdp, phi, demos, gamma=g, method=method, epsilon=eps, seed=seed,
                             progress=False)
    assert res.converged
    np.testing.assert_allclose(res.expert_feature_expectation, mu_e, rtol=1e-10)
    lam = res.mixture
    assert np.all(lam >= 0) and lam.sum() == pytest.approx(1.0)
    assert len(lam) == len(res.policies) == len(res.weights)
    # recompute the mixture's feature expectation from the returned policies (Eq. 2.11)
    mus = np.array([irl.feature_expectation(mdp, phi, irl.visitation_from_policy(
        mdp, p, demos, gamma=g)) for p in res.policies])
    np.testing.assert_allclose(lam @ mus, res.feature_expectation, atol=1e-8)
    assert np.linalg.norm(lam @ mus - mu_e) <= eps
    # the policies are deterministic optimal policies of their weights
    for w, p in zip(res.weights, res.policies):
        assert np.all(p.max(axis=1) == 1.0)
        q = value_iteration(mdp, phi @ (w / np.linalg.norm(w)), gamma=g).q
        chosen = q[np.arange(mdp.n_states), p.argmax(axis=1)]
        np.testing.assert_allclose(chosen, q.max(axis=1), atol=1e-8)
    dist = res.history["distance"]
    assert dist[-1] <= eps < dist[0]


def test_closest_point_in_hull():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    lam = closest_point_in_hull(pts, np.array([2.0, 2.0]))
    np.testing.assert_allclose(lam @ pts, [1.0, 1.0], atol=1e-6)
    lam = closest_point_in_hull(pts, np.array([0.5, 0.5]))  # inside: the point itself
    np.testing.assert_allclose(lam @ pts, [0.5, 0.5], atol=1e-6)
    assert lam.sum() == pytest.approx(1.0) and np.all(lam >= 0)


def test_apprenticeship_validates_method():
    mdp, phi, expert, starts, rng = _setup(0, "optimal")
    demos = rollout(mdp, expert, starts[:2], 5, rng)
    with pytest.raises(ValueError, match="method"):
        irl.apprenticeship(mdp, phi, demos, gamma=0.9, method="svm", progress=False)


def test_warm_started_value_iteration_gives_the_same_apprenticeship_result():
    mdp, phi, expert, starts, rng = _setup(1, "stochastic")
    demos = rollout(mdp, expert, starts, 25, rng)
    w = irl.apprenticeship(mdp, phi, demos, gamma=0.9, seed=0, progress=False, warm_start=True)
    c = irl.apprenticeship(mdp, phi, demos, gamma=0.9, seed=0, progress=False, warm_start=False)
    np.testing.assert_array_equal(w.policies, c.policies)
    np.testing.assert_allclose(w.mixture, c.mixture, atol=1e-6)
    assert w.distance == pytest.approx(c.distance, rel=1e-6, abs=1e-9)
