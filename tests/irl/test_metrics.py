"""Clustering-IRL metrics: NMI, expected value difference, optimal policies, mixture
log-likelihood -- against values worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from ltlrl import irl
from ltlrl.product import LabelledMDP


def test_nmi_by_hand_and_conventions():
    assert irl.normalized_mutual_information([0, 0, 1, 1], [5, 5, 3, 3]) == 1.0
    assert irl.normalized_mutual_information([0, 0, 1, 1], [0, 1, 0, 1]) == pytest.approx(0.0)
    # a = [0,0,1,1], b = [0,0,0,1]: p(a,b) = {(0,0): 1/2, (1,0): 1/4, (1,1): 1/4}
    # I = 1/2 ln((1/2)/(1/2*3/4)) + 1/4 ln((1/4)/(1/2*3/4)) + 1/4 ln((1/4)/(1/2*1/4))
    mi = 0.5 * np.log(4 / 3) + 0.25 * np.log(2 / 3) + 0.25 * np.log(2)
    ha = np.log(2)
    hb = -(0.75 * np.log(0.75) + 0.25 * np.log(0.25))
    assert irl.normalized_mutual_information([0, 0, 1, 1], [0, 0, 0, 1]) == \
        pytest.approx(mi / (0.5 * (ha + hb)))
    # one cluster on both sides is a perfect match, on one side only none
    assert irl.normalized_mutual_information([1, 1, 1], [0, 0, 0]) == 1.0
    assert irl.normalized_mutual_information([0, 1, 1], [0, 0, 0]) == 0.0
    with pytest.raises(ValueError, match="same length"):
        irl.normalized_mutual_information([0, 1], [0])


def _two_state_mdp():
    """State 0: action 0 moves to state 1 (terminal), action 1 stays in 0."""
    P = sp.csr_matrix(np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]))
    return LabelledMDP.from_sparse(P, [set(), set()], 0)


def test_expected_value_difference_by_hand():
    mdp = _two_state_mdp()
    terminal = np.array([False, True])
    # expert 0 is paid 1 for leaving, expert 1 is paid 1 per step for staying
    R = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 0.0]]])
    gamma = 0.9
    leave, stay = np.array([0, 0]), np.array([1, 1])
    uniform = np.full((2, 2), 0.5)
    policies = np.stack([np.eye(2)[leave], np.eye(2)[stay], uniform])
    experts = np.array([0, 0, 0, 1, 1])
    clusters = np.array([0, 1, 2, 0, 1])
    evd = irl.expected_value_difference(mdp, R, experts, policies, clusters, np.zeros(5, int),
                                        gamma=gamma, terminal=terminal)
    # V*_0 = 1; staying earns 0; the uniform policy: V = 0.5 + 0.5 gamma V
    # V*_1 = 1 / (1 - gamma) = 10; leaving earns 0
    v_uniform = 0.5 / (1 - 0.5 * gamma)
    np.testing.assert_allclose(evd, [0.0, 1.0, 1.0 - v_uniform, 10.0, 0.0], atol=1e-6)
    # deterministic policies as action indices give the same numbers, and so do given V*
    again = irl.expected_value_difference(mdp, R, experts[:2], np.stack([leave, stay]),
                                          clusters[:2], [0, 0], gamma=gamma,
                                          terminal=terminal,
                                          optimal_values=[[1.0, 0.0], [10.0, 0.0]])
    np.testing.assert_allclose(again, [0.0, 1.0], atol=1e-6)
    with pytest.raises(ValueError, match="demonstration 1: expected assignment"):
        irl.expected_value_difference(mdp, R, [0, 0], policies, [0, 3], [0, 0], gamma=gamma)
    with pytest.raises(ValueError, match="same length"):
        irl.expected_value_difference(mdp, R, [0, 0], policies, [0], [0, 0], gamma=gamma)
    with pytest.raises(ValueError, match="true rewards of shape"):
        irl.expected_value_difference(mdp, R[0], [0], policies, [0], [0], gamma=gamma)


def test_optimal_policies_and_mixture_log_likelihood():
    mdp = _two_state_mdp()
    R = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 1.0], [0.0, 0.0]]])
    pols = irl.optimal_policies(mdp, R, gamma=0.9, terminal=[False, True])
    np.testing.assert_array_equal(pols[:, 0], [0, 1])
    # one demonstration: stay, stay, leave; two policies mixed 1:3
    p1 = np.array([[0.25, 0.75], [0.5, 0.5]])
    p2 = np.array([[0.5, 0.5], [0.5, 0.5]])
    demo = irl.Trajectory([0, 0, 0, 1], [1, 1, 0])
    ll = irl.mixture_log_likelihood(mdp, np.stack([p1, p2]), [0.25, 0.75], [demo])
    expected = np.log(0.25 * 0.75 * 0.75 * 0.25 + 0.75 * 0.5 ** 3)
    assert ll[0] == pytest.approx(expected)
    with pytest.raises(ValueError, match="weights summing to 1"):
        irl.mixture_log_likelihood(mdp, np.stack([p1, p2]), [0.5, 0.6], [demo])
