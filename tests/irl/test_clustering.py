"""Behaviour-clustering IRL: EM monotonicity (Algorithm 3), recovery of the number of
behaviours and of the assignment by the CRP version (Algorithm 4), and clustering on a product
MDP of behaviours that satisfy a task in different ways."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.learners import soft_value_iteration

from .conftest import action_features, grid, rollout

# state-independent experts over (right, up, left, down), thesis Sec. 3.7
EXPERTS = np.array([[0.5, 0.5, 0, 0], [0, 0.5, 0.5, 0], [0, 0, 0.5, 0.5], [0.5, 0, 0, 0.5]])


def expert_data(seed, size, n_experts, per_expert, length):
    rng = np.random.default_rng(seed)
    mdp = grid(size, size, slip=0.1)
    S = mdp.n_states
    demos, truth = [], []
    for e in range(n_experts):
        pol = np.tile(EXPERTS[e], (S, 1))
        demos += rollout(mdp, pol, np.full(per_expert, S // 2), length, rng)
        truth += [e] * per_expert
    return mdp, demos, np.array(truth)


def check_result(res, mdp, demos, d, gamma):
    n = len(demos)
    K = res.n_clusters
    assert res.responsibilities.shape == (n, K)
    np.testing.assert_allclose(res.responsibilities.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(res.labels, res.responsibilities.argmax(axis=1))
    assert res.thetas.shape == (K, d) and res.policies.shape == (K, mdp.n_states, 4)
    assert res.weights.shape == (K,) and res.weights.sum() == pytest.approx(1.0)
    # policies belong to thetas (Eq. 3.4)
    F = action_features(mdp.n_states)
    for j in range(K):
        np.testing.assert_allclose(
            res.policies[j], soft_value_iteration(mdp, F @ res.thetas[j], gamma=gamma).policy,
            atol=1e-4)
    # the log-likelihood is the mixture likelihood of the returned parameters
    L = irl.trajectory_log_likelihood(mdp, res.policies, demos)
    joint = L + np.log(res.weights)[None, :]
    m = joint.max(axis=1, keepdims=True)
    ll = float((m[:, 0] + np.log(np.exp(joint - m).sum(axis=1))).sum())
    assert res.log_likelihood == pytest.approx(ll, rel=1e-9)
    assert res.history["log_likelihood"][-1] == pytest.approx(res.log_likelihood)
    assert len(res.history["n_clusters"]) == len(res.history["log_likelihood"])



@pytest.mark.parametrize("seed,m_step", [(0, "scaled"), (3, "scaled"), (1, "maxent"),
                                         (2, "likelihood")])
def test_em_log_likelihood_never_decreases(seed, m_step):
    mdp, demos, truth = expert_data(seed, 6, 3, 8, 20)
    res = irl.bcirl(mdp, action_features(mdp.n_states), demos, gamma=0.9, n_clusters=3,
                    max_iter=12, m_step=m_step, tol=0.0, seed=seed, progress=False)
    ll = np.array(res.history["log_likelihood"])
    assert ll.size >= 4
    assert np.all(np.diff(ll) >= -1e-9 * np.abs(ll[:-1]))
    assert ll[-1] > ll[0] + 1.0                         # and it does improve
    check_result(res, mdp, demos, 4, 0.9)
    assert set(res.history["n_clusters"]) == {3}


def test_bcirl_is_reproducible():
    mdp, demos, _ = expert_data(0, 5, 2, 4, 10)
    F = action_features(mdp.n_states)
    a = irl.bcirl(mdp, F, demos, gamma=0.9, n_clusters=2, max_iter=5, seed=11, progress=False)
    b = irl.bcirl(mdp, F, demos, gamma=0.9, n_clusters=2, max_iter=5, seed=11, progress=False)
    np.testing.assert_array_equal(a.thetas, b.thetas)
    np.testing.assert_array_equal(a.responsibilities, b.responsibilities)
    with pytest.raises(ValueError, match="n_clusters"):
        irl.bcirl(mdp, F, demos, gamma=0.9, n_clusters=0, progress=False)
    with pytest.raises(ValueError, match="m_step"):
        irl.bcirl(mdp, F, demos, gamma=0.9, n_clusters=2, m_step="newton", progress=False)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nonparametric_bcirl_recovers_the_behaviours(seed):
    mdp, demos, truth = expert_data(100 + seed, 7, 4, 10, 30)
    res = irl.nonparametric_bcirl(mdp, action_features(mdp.n_states), demos, gamma=0.9,
                                  alpha=3.0, seed=seed, progress=False)
    assert res.n_clusters == 4
    assert irl.adjusted_rand_index(truth, res.labels) > 0.95
    check_result(res, mdp, demos, 4, 0.9)
    # each cluster's policy is the expert's, up to the finite data (thesis: spread 0.05)
    for j in range(4):
        members = truth[res.labels == j]
        e = np.bincount(members).argmax()
        assert np.max(np.abs(res.policies[j].mean(axis=0) - EXPERTS[e])) < 0.1
    assert res.history["n_clusters"][0] == 1          # it starts from a single cluster


def test_adjusted_rand_index():
    assert irl.adjusted_rand_index([0, 0, 1, 1], [5, 5, 3, 3]) == 1.0
    assert irl.adjusted_rand_index([0, 0, 1, 1], [0, 1, 0, 1]) == pytest.approx(-0.5)
    # value from Hubert & Arabie's formula computed by hand for this contingency table
    a = [0, 0, 0, 1, 1, 1]
    b = [0, 0, 1, 1, 2, 2]
    # n_ij = [[2,1,0],[0,1,2]]: index 1+1 = 2; rows C2: 3+3 = 6; columns C2: 1+1+1 = 3;
    # expected 6*3/C(6,2) = 1.2; maximum (6+3)/2 = 4.5
    assert irl.adjusted_rand_index(a, b) == pytest.approx((2 - 1.2) / (4.5 - 1.2))
    with pytest.raises(ValueError):
        irl.adjusted_rand_index([0, 1], [0])


def _task_data(seed, per_expert=15):
    """Two experts satisfy (F(r1 & F r3) | F(r2 & F r3)) (finite-trace reading) on a 5 x 5 grid:
    one goes up to r1 (top left) and then right to r3 (top right), the other right to r2
    (bottom right) and then up to r3."""
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    rng = np.random.default_rng(seed)
    mdp = grid(5, 5, slip=0.1, labels={"r1": [20], "r2": [4], "r3": [24]})
    aut = translate("F(r1 & F r3) | F(r2 & F r3)", semantics="finite")
    prod = compose(mdp, aut)
    q_init = prod.automaton_state[prod.initial]
    first = prod.automaton_state == q_init
    #                  right  up  left down
    a1, a2 = np.array([0.0, 0.8, 0.2, 0.0]), np.array([0.8, 0.2, 0.0, 0.0])
    b1, b2 = np.array([0.8, 0.0, 0.0, 0.2]), np.array([0.2, 0.8, 0.0, 0.0])
    pol_a = np.where(first[:, None], a1, a2)
    pol_b = np.where(first[:, None], b1, b2)
    demos_p, truth = [], []
    for e, pol in enumerate([pol_a, pol_b]):
        demos_p += rollout(prod, pol, np.full(per_expert, prod.initial), 40, rng,
                           stop=prod.accepting)
        truth += [e] * per_expert
    # back to MDP trajectories, as a user would record them, then lift
    demos = [irl.Trajectory(prod.mdp_state[d.states], d.actions) for d in demos_p]
    return mdp, aut, prod, demos, np.array(truth)


@pytest.mark.parametrize("seed", [0, 1])
def test_clustering_on_the_product_separates_ways_of_satisfying_the_task(seed):
    mdp, aut, prod, demos, truth = _task_data(seed)
    lifted = irl.lift(demos, prod)
    assert all(prod.accepting[d.states[-1]] for d in lifted)      # every demo satisfies it
    Q, A = aut.n_states, prod.n_actions
    # features: indicators of (automaton state, action)
    phi = np.zeros((prod.n_states, A, Q * A))
    for p in range(prod.n_states):
        for a in range(A):
            phi[p, a, prod.automaton_state[p] * A + a] = 1.0
    res = irl.nonparametric_bcirl(prod, phi, lifted, gamma=0.9, terminal=prod.accepting,
                                  seed=seed, progress=False)
    assert res.n_clusters == 2
    assert irl.adjusted_rand_index(truth, res.labels) > 0.9
    # each cluster goes via its own region: r1 (state 20) or r2 (state 4)
    for j in range(2):
        members = [demos[i] for i in np.flatnonzero(res.labels == j)]
        via_r1 = np.mean([20 in d.states.tolist() for d in members])
        assert via_r1 > 0.9 or via_r1 < 0.1


def test_warm_starts_do_not_change_the_clustering():
    mdp, demos, truth = expert_data(5, 5, 3, 6, 15)
    F = action_features(mdp.n_states)
    for fn, kw in ((irl.bcirl, {"n_clusters": 3, "max_iter": 6, "tol": 0.0}),
                   (irl.nonparametric_bcirl, {"max_iter": 6, "min_iter": 6,
                                              "final_m_steps": 3})):
        w = fn(mdp, F, demos, gamma=0.9, seed=2, progress=False, warm_start=True, **kw)
        c = fn(mdp, F, demos, gamma=0.9, seed=2, progress=False, warm_start=False, **kw)
        assert w.n_clusters == c.n_clusters
        np.testing.assert_array_equal(w.labels, c.labels)
        np.testing.assert_allclose(w.thetas, c.thetas, rtol=0, atol=1e-5)
        np.testing.assert_allclose(w.history["log_likelihood"], c.history["log_likelihood"],
                                   rtol=1e-7)
