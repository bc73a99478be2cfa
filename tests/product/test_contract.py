"""The public MDP contract (ltlrl.product.contract) and the shared graph helpers.

Reach-avoid values are checked against hand-derived numbers and an independent long value
iteration on the original (not absorbing) matrix.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

from ltlrl.learners import (MaxReachability, max_reachability_probability, policy_evaluation,
                            reachability_probability, value_iteration)
from ltlrl.learners import _common as learners_common
from ltlrl.product import LabelledMDP, MDPLike, Model, ProductLike, check_mdp, compose
from ltlrl.product import contract
from ltlrl.product.graph import hop_distances, make_absorbing, transition_graph
from ltlrl.shaping import critic_init
from ltlrl.shaping import critic as shaping_critic


def _ns(P: np.ndarray, initial=0) -> SimpleNamespace:
    S, A, _ = P.shape
    return SimpleNamespace(n_states=S, n_actions=A, initial=initial,
                           transitions=sp.csr_matrix(P.reshape(S * A, S)))


def _detour() -> SimpleNamespace:
    """0 -a0-> {1: .5, 2: .5}, 0 -a1-> 3; 2 -a0-> 1 (2 is a violating state that is not
    absorbing), 3 -> {1: .2, 3: .8}; 1 absorbing."""
    P = np.zeros((4, 2, 4))
    P[0, 0, 1] = P[0, 0, 2] = 0.5
    P[0, 1, 3] = 1.0
    P[1, :, 1] = 1.0
    P[2, :, 1] = 1.0
    P[3, :, 1], P[3, :, 3] = 0.2, 0.8
    return _ns(P)


def test_every_mdp_kind_satisfies_the_protocol():
    mdp = LabelledMDP.from_dense(np.array([[[1.0, 0.0]], [[0.0, 1.0]]]),
                                 labels=[{"a"}, set()], initial=0)
    ns = _ns(np.array([[[0.0, 1.0]], [[0.0, 1.0]]]))
    model = check_mdp(ns)
    for x in (mdp, ns, model):
        assert isinstance(x, MDPLike)
    assert model.transitions is model.P and check_mdp(model) is model
    assert not isinstance(SimpleNamespace(n_states=2, n_actions=1), MDPLike)
    from ltlrl.ltl import translate

    product = compose(mdp, translate("F a", semantics="finite", backend="builtin"))
    assert isinstance(product, ProductLike) and not isinstance(ns, ProductLike)


def test_the_private_modules_re_export_the_contract():
    from ltlrl.irl import _common as irl_common

    for name in ("Model", "check_mdp", "reward_array", "terminal_mask", "policy_matrix",
                 "check_count", "as_generator", "check_positive"):
        assert getattr(learners_common, name) is getattr(contract, name)
    assert irl_common.Model is contract.Model and irl_common.check_mdp is contract.check_mdp
    assert shaping_critic.transition_graph is transition_graph


@pytest.mark.parametrize("gamma", [1.5, 0.0, "0.5", True, None])
def test_one_gamma_check_for_shaping_and_irl(gamma):
    from ltlrl.irl._common import check_gamma as irl_gamma

    for check in (shaping_critic._check_gamma, irl_gamma):
        with pytest.raises(ValueError, match=r"Expected gamma in \(0, 1\]"):
            check(gamma)
    assert shaping_critic._check_gamma(1) == 1.0 and irl_gamma(0.5) == 0.5


def test_make_absorbing_keeps_other_rows_and_loops_the_chosen_states():
    mdp = _detour()
    avoid = np.array([False, False, True, False])
    T = make_absorbing(mdp.transitions, 2, avoid)
    dense = T.toarray().reshape(4, 2, 4)
    np.testing.assert_array_equal(dense[2], [[0, 0, 1, 0], [0, 0, 1, 0]])
    np.testing.assert_array_equal(np.delete(dense, 2, axis=0),
                                  np.delete(mdp.transitions.toarray().reshape(4, 2, 4), 2, axis=0))
    assert T.has_canonical_format and not np.any(T.data == 0)
    assert make_absorbing(mdp.transitions, 2, np.zeros(4, bool)).nnz == mdp.transitions.nnz


def test_reach_avoid_through_the_engine_hand_derived():
    mdp = _detour()
    tgt = np.array([False, True, False, False])
    avoid = np.array([False, False, True, False])
    # through the violating state: a0 reaches 1 only with 0.5; a1 waits in 3 and gets there
    res = max_reachability_probability(mdp, tgt, avoid=avoid)
    assert isinstance(res, MaxReachability) and isinstance(res, tuple)
    values, policy = res
    np.testing.assert_allclose(values, [1.0, 1.0, 0.0, 1.0], atol=1e-12)
    assert res.values is values and policy[0] == 1
    np.testing.assert_allclose(reachability_probability(mdp, np.array([0, 0, 0, 0]), tgt,
                                                        avoid=avoid), [0.5, 1.0, 0.0, 1.0])
    half = np.full((4, 2), 0.5)
    np.testing.assert_allclose(reachability_probability(mdp, half, tgt, avoid=avoid),
                               [0.75, 1.0, 0.0, 1.0], atol=1e-12)
    # without the avoid set, the violating state leads to the target
    np.testing.assert_allclose(max_reachability_probability(mdp, tgt).values, 1.0)


def test_reach_avoid_matches_value_iteration_on_random_mdps():
    rng = np.random.default_rng(7)
    for _ in range(5):
        S, A = 12, 3
        P = rng.random((S, A, S)) * (rng.random((S, A, S)) < 0.25)
        P[np.arange(S), :, np.arange(S)] += 0.05
        P /= P.sum(axis=2, keepdims=True)
        mdp = _ns(P)
        tgt = rng.random(S) < 0.2
        avoid = (rng.random(S) < 0.2) & ~tgt
        x = tgt.astype(float)
        T = mdp.transitions
        for _ in range(20_000):   # reference: VI on the original matrix, avoid held at 0
            x = np.where(tgt, 1.0, np.where(avoid, 0.0, (T @ x).reshape(S, A).max(axis=1)))
        values, policy = max_reachability_probability(mdp, tgt, avoid=avoid)
        np.testing.assert_allclose(values, x, atol=1e-9)
        np.testing.assert_allclose(reachability_probability(mdp, policy, tgt, avoid=avoid),
                                   values, atol=1e-9)


def test_hop_distances_avoid_blocked_states():
    # a line 0 - 1 - 2 - 3 plus a longer way round 0 -> 4 -> 5 -> 6 -> 3
    edges = [(0, 1), (1, 2), (2, 3), (0, 4), (4, 5), (5, 6), (6, 3)]
    g = sp.csr_matrix((np.ones(len(edges)), tuple(zip(*edges))), shape=(7, 7))
    tgt = np.zeros(7, bool)
    tgt[3] = True
    np.testing.assert_array_equal(hop_distances(g, tgt), [3, 2, 1, 0, 3, 2, 1])
    blocked = np.zeros(7, bool)
    blocked[1] = True       # never entered; a path may start there
    np.testing.assert_array_equal(hop_distances(g, tgt, blocked), [4, 2, 1, 0, 3, 2, 1])
    blocked[6] = True
    np.testing.assert_array_equal(hop_distances(g, tgt, blocked), [np.inf, 2, 1, 0, np.inf,
                                                                   np.inf, 1])
    assert np.all(np.isinf(hop_distances(g, np.zeros(7, bool))))


def test_value_aliases_across_stages():
    mdp = _detour()
    r = np.zeros((4, 2))
    r[0, 1] = 1.0
    res = value_iteration(mdp, r, gamma=0.9)
    assert res.values is res.v and res.v[0] == pytest.approx(1.0)
    pv = policy_evaluation(mdp, np.zeros(4, dtype=int), r, gamma=0.9)
    assert pv.values is pv.v and pv.v[0] == 0.0


def test_result_holders_compare_by_identity():
    mdp = _detour()
    a = value_iteration(mdp, np.zeros(4), gamma=0.5)
    assert a == a and a != value_iteration(mdp, np.zeros(4), gamma=0.5)
    m = check_mdp(mdp)
    assert isinstance(m, Model) and m != check_mdp(mdp)
    with pytest.raises(ValueError, match="Expected gamma in"):
        critic_init(SimpleNamespace(), gamma=2.0)
