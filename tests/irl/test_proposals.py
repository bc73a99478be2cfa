"""Split-merge moves of non-parametric BCIRL (``proposal="split-merge"``,
ltlrl.irl.proposals): the scores by hand, the merge test, and the learning claims -- the
driving styles are separated where Algorithm 4's prior proposal is not, and the grid world's
four behaviours are still recovered."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.irl import proposals

from .conftest import action_features, grid, rollout

EXPERTS = np.array([[0.5, 0.5, 0, 0], [0, 0.5, 0.5, 0], [0, 0, 0.5, 0.5], [0.5, 0, 0, 0.5]])


def test_crp_log_prior_is_the_seating_probability():
    # one customer: probability 1
    assert proposals.crp_log_prior([1], 3.0) == pytest.approx(0.0)
    # alpha = 1, tables (2, 1): seat 1 new (1), seat 2 joins (1/2), seat 3 new (1/3)
    assert proposals.crp_log_prior([2, 1], 1.0) == pytest.approx(math.log(1 / 6))
    # alpha = 2, tables (1, 1, 1): 1 * 2/3 * 2/4
    assert proposals.crp_log_prior([1, 0, 1, 1], 2.0) == pytest.approx(math.log(2 / 3 * 2 / 4))


def test_cluster_penalty_is_aicc():
    d = 4
    pen = proposals.cluster_penalty(d, np.array([100, 6, 5, 0]))
    assert pen[0] == pytest.approx(4 * 100 / 95)
    assert pen[1] == pytest.approx(4 * 6 / 1)
    assert pen[2] == pytest.approx(4 * 5)        # N <= d + 1: cannot pay for itself
    assert pen[3] == pytest.approx(4)
    assert proposals.cluster_penalty(d, np.array([10 ** 6]))[0] == pytest.approx(d, rel=1e-5)


def test_partition_score_by_hand():
    L = np.array([[-1.0, -5.0], [-2.0, -0.5], [-3.0, -4.0]])
    labels = np.array([0, 1, 0])
    crp = math.log(2.0) * 2 + math.lgamma(2) + math.lgamma(1) - math.lgamma(5) + math.lgamma(2)
    want = crp + (-1.0 - 0.5 - 3.0) - 2 * 3
    assert proposals.partition_score(L, labels, 3, alpha=2.0) == pytest.approx(want)
    lengths = np.array([10, 10, 10])
    pen = 3 * 20 / 16 + 3 * 10 / 6
    want = crp + (-1.0 - 0.5 - 3.0) - pen
    assert proposals.partition_score(L, labels, 3, alpha=2.0, lengths=lengths) == \
        pytest.approx(want)


def test_dissolve_clusters_removes_a_duplicate_and_keeps_a_real_cluster():
    rng = np.random.default_rng(0)
    n = 30
    labels = np.repeat([0, 1, 2], [12, 15, 3])
    # clusters 0 and 2 explain the same demonstrations equally well (a spurious split);
    # cluster 1 explains its own members 20 nats better than anyone else
    L = np.full((n, 3), -50.0) + rng.normal(0, 0.01, (n, 3))
    L[labels != 1, 0] = L[labels != 1, 2] = -30.0
    L[labels == 1, 1] = -30.0
    beta = np.eye(3)[labels]
    keep, new_beta = proposals.dissolve_clusters(L, beta, 4, alpha=1.0,
                                                 lengths=np.full(n, 20))
    np.testing.assert_array_equal(keep, [True, True, False])
    np.testing.assert_array_equal(new_beta[:, 2], 0.0)
    np.testing.assert_array_equal(new_beta[labels == 2].argmax(axis=1), 0)
    np.testing.assert_array_equal(new_beta[labels != 2], beta[labels != 2])
    # a protected cluster is not dissolved
    keep, _ = proposals.dissolve_clusters(L, beta, 4, alpha=1.0,
                                          protect=np.array([False, False, True]))
    assert keep[2]


def test_proposal_option_is_checked():
    mdp = grid(3, 3, slip=0.1)
    demos = rollout(mdp, np.full((9, 4), 0.25), [4, 4], 5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="proposal"):
        irl.nonparametric_bcirl(mdp, action_features(9), demos, gamma=0.9, proposal="fit",
                                progress=False)
    with pytest.raises(ValueError, match="index"):
        prob = irl.maxent.IRLProblem(mdp, action_features(9), demos, gamma=0.9)
        proposals.fit_to_demonstration(prob, np.zeros(4), 5, n_steps=1)


def _grid_data(seed, size=7, per_expert=10, length=30):
    rng = np.random.default_rng(seed)
    mdp = grid(size, size, slip=0.1)
    S = mdp.n_states
    demos, truth = [], []
    for e in range(4):
        demos += rollout(mdp, np.tile(EXPERTS[e], (S, 1)), np.full(per_expert, S // 2), length,
                         rng)
        truth += [e] * per_expert
    return mdp, demos, np.array(truth)


@pytest.mark.parametrize("seed", [0, 1])
def test_split_merge_still_recovers_the_four_grid_behaviours(seed):
    mdp, demos, truth = _grid_data(200 + seed)
    res = irl.nonparametric_bcirl(mdp, action_features(mdp.n_states), demos, gamma=0.9,
                                  proposal="split-merge", seed=seed, progress=False)
    assert res.n_clusters == 4
    assert irl.adjusted_rand_index(truth, res.labels) > 0.95
    np.testing.assert_allclose(res.responsibilities.sum(axis=1), 1.0, atol=1e-12)
    assert res.history["log_likelihood"][-1] == pytest.approx(res.log_likelihood)


def test_split_merge_is_reproducible():
    mdp, demos, _ = _grid_data(7, size=5, per_expert=4, length=12)
    F = action_features(mdp.n_states)
    a, b = (irl.nonparametric_bcirl(mdp, F, demos, gamma=0.9, proposal="split-merge",
                                    max_iter=8, seed=3, progress=False) for _ in range(2))
    np.testing.assert_array_equal(a.thetas, b.thetas)
    np.testing.assert_array_equal(a.responsibilities, b.responsibilities)


def _styles(kind, seed):
    from ltlrl.envs import driving, highway

    rng = np.random.default_rng(seed)
    if kind == "driving":
        task = driving.driving_task()
        rolls, style = driving.generate_driving_demonstrations(task, n_per_style=25,
                                                               length=30, seed=rng)
        return task, [irl.Trajectory(r.states, r.actions) for r in rolls], style
    task = highway.highway_task()
    _rolls, discs, style = highway.generate_highway_demonstrations(task, n_per_style=25,
                                                                   seed=rng)
    return task, [irl.Trajectory(d.states, d.actions) for d in discs], style


#: a short search: at least 3 sweeps, stop after 2 unchanged ones, one restricted EM per
#: split move (the defaults: 10, 5 and 4); about 3 s instead of 15-30 s
SHORT_SEARCH = {"min_iter": 3, "patience": 2, "split_proposals": 1}


@pytest.mark.parametrize("kind,features,seed,search", [
    pytest.param("driving", "indicators+x", 0, SHORT_SEARCH, id="driving-indicators+x-0-short"),
    pytest.param("driving", "indicators+x", 0, {}, id="driving-indicators+x-0",
                 marks=pytest.mark.slow),
    pytest.param("driving", "indicators", 3, {}, id="driving-indicators-3",
                 marks=pytest.mark.slow),
    pytest.param("highway", "indicators+x", 0, {}, id="highway-indicators+x-0",
                 marks=pytest.mark.slow)])
def test_split_merge_separates_the_driving_styles(kind, features, seed, search):
    # the split-merge moves find the two styles without being told there are two, on the
    # thesis's features (situation x action indicators and the lateral position) too
    # (Algorithm 4 as printed mostly does not: docs/chapter3.md, key "styles"); with the
    # default search (slow) and, in the default test run, a short one
    task, demos, style = _styles(kind, seed)
    phi = task.features if features == "indicators+x" else task.features[:, :, :-1]
    res = irl.nonparametric_bcirl(task.mdp, phi, demos, gamma=0.9, alpha=3.0,
                                  proposal="split-merge", seed=seed, progress=False, **search)
    assert res.n_clusters == 2
    assert irl.adjusted_rand_index(style, res.labels) > 0.9


def _two_behaviours(seed, per_expert):
    """Demonstrations of experts 1 and 3 on a 5 x 5 grid (20 steps from the centre)."""
    rng = np.random.default_rng(seed)
    mdp = grid(5, 5, slip=0.1)
    S = mdp.n_states
    a = rollout(mdp, np.tile(EXPERTS[0], (S, 1)), np.full(per_expert, 12), 20, rng)
    b = rollout(mdp, np.tile(EXPERTS[2], (S, 1)), np.full(per_expert, 12), 20, rng)
    return mdp, action_features(S), a, b


def test_reassign_moves_a_misplaced_demonstration_back():
    # two behaviours, one demonstration of the second put in the first cluster: the refitted
    # single-demonstration move puts it back (and moves nothing else)
    mdp, F, a, b = _two_behaviours(8, 10)
    demos = a + b
    truth = np.repeat([0, 1], 10)
    labels = truth.copy()
    labels[12] = 0
    prob = irl.maxent.IRLProblem(mdp, F, demos, gamma=0.9)
    thetas, policies = [], []
    for c in (0, 1):
        th, pol, *_ = prob.m_step(np.zeros(4), prob.policy(np.zeros(4)),
                                  (labels == c).astype(float), n_steps=20, step_size=0.5,
                                  direction="scaled")
        thetas.append(th)
        policies.append(pol)
    thetas, policies = np.stack(thetas), np.stack(policies)
    L = prob.log_likelihoods(policies)
    th2, pol2, L2, lab2, moves = proposals.reassign_demonstrations(
        prob, thetas, policies, L, labels, alpha=1.0, direction="scaled")
    np.testing.assert_array_equal(lab2, truth)
    assert moves == 1
    assert proposals.partition_score(L2, lab2, 4, alpha=1.0, lengths=prob.demos.lengths) > \
        proposals.partition_score(L, labels, 4, alpha=1.0, lengths=prob.demos.lengths)
    np.testing.assert_allclose(L2, prob.log_likelihoods(pol2), rtol=1e-12)


def test_merge_clusters_merges_one_behaviour_split_in_two_but_not_two_behaviours():
    mdp, F, a, b = _two_behaviours(4, 12)
    fit = [irl.maxent_irl(mdp, F, part, gamma=0.9, seed=0, progress=False, max_iter=200)
           for part in (a[:6], a[6:], b)]
    prob = irl.maxent.IRLProblem(mdp, F, a + b, gamma=0.9)
    thetas = np.stack([f.theta for f in fit])
    policies = np.stack([f.policy for f in fit])
    L = prob.log_likelihoods(policies)
    labels = np.repeat([0, 1, 2], [6, 6, 12])
    m = proposals.merge_clusters(prob, thetas, policies, L, labels, alpha=1.0)
    assert m is not None and {m["removed"], m["into"]} == {0, 1}
    np.testing.assert_array_equal(m["labels"][:12], m["into"])
    np.testing.assert_array_equal(m["labels"][12:], 2)
    assert m["gain"] >= 0
    # two behaviours: no merge is accepted
    two = np.repeat([0, 2], 12)
    assert proposals.merge_clusters(prob, thetas, policies, L, two, alpha=1.0) is None
