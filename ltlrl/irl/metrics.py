"""Metrics of the clustering-IRL literature besides the adjusted Rand index.

- :func:`normalized_mutual_information`: agreement of two labellings, ``I(a; b)`` divided by
  the mean of the entropies (Strehl and Ghosh 2002; the arithmetic mean, as scikit-learn's
  default), numpy only.
- :func:`expected_value_difference` (EVD; Choi and Kim, NIPS 2012, "Nonparametric Bayesian
  inverse reinforcement learning for multiple reward functions", DPM-BIRL): for a
  demonstration of expert ``e`` assigned to cluster ``c``, the value of ``e``'s true reward
  under ``e``'s own optimal policy minus its value under the policy learned for ``c``,
  ``EVD_i = V*_{r_e}(s_0^i) - V^{pi_c}_{r_e}(s_0^i)``. Zero when the cluster's policy is as
  good as the expert's for the expert's own reward; it needs the true rewards, so it is a
  metric of synthetic studies.
- :func:`optimal_policies`: the greedy optimal policies of learned rewards (the policies
  Choi and Kim evaluate).
- :func:`mixture_log_likelihood`: ``log sum_j Psi_j P(tau | pi_j)`` per demonstration, for
  the log-likelihood of held-out demonstrations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.special import logsumexp

from ltlrl.irl._common import check_gamma, check_mdp, pack_demos
from ltlrl.irl.visitation import log_likelihoods
from ltlrl.product.contract import MDPLike

__all__ = ["normalized_mutual_information", "optimal_policies", "expected_value_difference",
           "mixture_log_likelihood"]


def _labels_pair(labels_true: Any, labels_pred: Any) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(labels_true).ravel()
    b = np.asarray(labels_pred).ravel()
    if a.shape != b.shape:
        raise ValueError(f"Expected two labellings of the same length, got {a.size} and "
                         f"{b.size}")
    return a, b


def normalized_mutual_information(labels_true: Any, labels_pred: Any) -> float:
    """``NMI = I(a; b) / ((H(a) + H(b)) / 2)`` from the contingency table (natural logs).

    1 for equal partitions (up to renaming), 0 for independent ones. When both labellings put
    everything in one cluster the result is 1; when only one of them does, ``I = 0`` and the
    result is 0 (scikit-learn's conventions).
    """
    a, b = _labels_pair(labels_true, labels_pred)
    n = a.size
    if n == 0:
        raise ValueError("Expected non-empty labellings, got none")
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    ka, kb = int(ai.max()) + 1, int(bi.max()) + 1
    if ka == 1 and kb == 1:
        return 1.0
    if ka == 1 or kb == 1:
        return 0.0
    table = np.zeros((ka, kb))
    np.add.at(table, (ai, bi), 1.0)
    p = table / n
    pa, pb = p.sum(axis=1), p.sum(axis=0)
    nz = p > 0
    mi = float((p[nz] * np.log(p[nz] / np.outer(pa, pb)[nz])).sum())
    ha = float(-(pa * np.log(pa)).sum())
    hb = float(-(pb * np.log(pb)).sum())
    return max(0.0, min(1.0, mi / (0.5 * (ha + hb))))


def _stack(arrays: Any, model: Any, name: str) -> np.ndarray:
    """``arrays`` as a float ``(K, S, A)`` stack (one ``(S, A)`` array: ``K = 1``); ValueError
    naming ``name`` for any other shape."""
    X = np.asarray(arrays, dtype=np.float64)
    if X.ndim == 2:
        X = X[None]
    if X.ndim != 3 or X.shape[1:] != (model.n_states, model.n_actions):
        raise ValueError(f"Expected {name} of shape (K, {model.n_states}, {model.n_actions}), "
                         f"got {np.shape(arrays)}")
    return X


def optimal_policies(mdp: MDPLike, rewards: Any, *, gamma: float, terminal: Any = None,
                     tol: float = 1e-8) -> np.ndarray:
    """Greedy optimal policies ``(K, S)`` (action indices) of rewards ``(K, S, A)`` by value
    iteration (Eq. 2.20, values within ``tol`` of ``V*``), ``terminal`` states as in
    :func:`ltlrl.learners.value_iteration`."""
    from ltlrl.learners import value_iteration

    model = check_mdp(mdp)
    R = _stack(rewards, model, "rewards")
    return np.stack([value_iteration(mdp, r, gamma=gamma, terminal=terminal, tol=tol).policy
                     for r in R])


def expected_value_difference(mdp: MDPLike, true_rewards: Any, experts: Any, policies: Any,
                              assignment: Any, starts: Any, *, gamma: float,
                              terminal: Any = None, optimal_values: Any = None,
                              tol: float = 1e-8) -> np.ndarray:
    """EVD per demonstration (Choi and Kim 2012): ``V*_{r_e}(s0) - V^{pi_c}_{r_e}(s0)``.

    Args:
        mdp: the model the true rewards live on (a product MDP in the task-constrained
            studies; policies learned on the plain MDP are lifted to it first).
        true_rewards: ``(E, S, A)`` the experts' true rewards.
        experts: ``(n,)`` the true expert of each demonstration (index into ``true_rewards``).
        policies: ``(K, S)`` deterministic (action indices) or ``(K, S, A)`` stochastic
            policies on ``mdp``, one per learned cluster.
        assignment: ``(n,)`` each demonstration's cluster (index into ``policies``).
        starts: ``(n,)`` each demonstration's start state.
        gamma: the discount of the true rewards.
        terminal: optional terminal mask ``(S,)`` (no reward after entering).
        optimal_values: optional ``(E, S)`` ``V*`` of the true rewards (computed by value
            iteration to ``tol`` when not given; pass them when evaluating many clusterings
            of the same experts).

    Returns:
        ``(n,)`` float, non-negative up to the value-iteration tolerance (``V*`` is optimal).
    """
    from ltlrl.learners import policy_evaluation, value_iteration

    model = check_mdp(mdp)
    g = check_gamma(gamma)
    R = np.asarray(true_rewards, dtype=np.float64)
    S, A = model.n_states, model.n_actions
    if R.ndim != 3 or R.shape[1:] != (S, A):
        raise ValueError(f"Expected true rewards of shape (E, {S}, {A}), got {R.shape}")
    e = np.asarray(experts).ravel().astype(np.int64)
    c = np.asarray(assignment).ravel().astype(np.int64)
    s0 = np.asarray(starts).ravel().astype(np.int64)
    if not (e.shape == c.shape == s0.shape):
        raise ValueError(f"Expected experts, assignment and starts of the same length, got "
                         f"{e.size}, {c.size} and {s0.size}")
    pols = np.asarray(policies)
    if pols.ndim not in (2, 3) or pols.shape[1] != S:
        raise ValueError(f"Expected policies of shape (K, {S}) or (K, {S}, {A}), got "
                         f"{pols.shape}")
    for name, x, hi in (("experts", e, R.shape[0]), ("assignment", c, pols.shape[0]),
                        ("starts", s0, S)):
        bad = np.flatnonzero((x < 0) | (x >= hi))
        if bad.size:
            raise ValueError(f"demonstration {int(bad[0])}: expected {name} in [0, {hi}), got "
                             f"{int(x[bad[0]])}")
    if optimal_values is not None:
        V = np.asarray(optimal_values, dtype=np.float64)
        if V.shape != (R.shape[0], S):
            raise ValueError(f"Expected optimal values of shape ({R.shape[0]}, {S}), got "
                             f"{V.shape}")
    out = np.empty(e.size)
    for k in np.unique(e):
        v_star = V[k] if optimal_values is not None else \
            value_iteration(mdp, R[k], gamma=g, terminal=terminal, tol=tol).v
        for j in np.unique(c[e == k]):
            v = policy_evaluation(mdp, pols[j], R[k], gamma=g, terminal=terminal).v
            rows = np.flatnonzero((e == k) & (c == j))
            out[rows] = v_star[s0[rows]] - v[s0[rows]]
    return out


def mixture_log_likelihood(mdp: MDPLike, policies: Any, weights: Any, demos: Any, *,
                           include_dynamics: bool = False) -> np.ndarray:
    """``log sum_j Psi_j prod_t pi_j(a_t | s_t)`` per demonstration, ``(n,)``.

    ``policies`` ``(K, S, A)`` (or ``(S, A)``), ``weights`` ``(K,)`` summing to 1; the
    transition probabilities are left out unless ``include_dynamics`` (they are the same for
    every model of the same demonstrations).
    """
    model = check_mdp(mdp)
    pols = _stack(policies, model, "policies")
    w = np.asarray(weights, dtype=np.float64).ravel()
    if w.shape != (pols.shape[0],) or np.any(w < 0) or not np.isclose(w.sum(), 1.0):
        raise ValueError(f"Expected {pols.shape[0]} non-negative weights summing to 1, got "
                         f"{w.tolist()}")
    d = pack_demos(demos, model)
    L = log_likelihoods(d, pols, include_dynamics=include_dynamics)
    with np.errstate(divide="ignore"):
        return logsumexp(L + np.log(w)[None, :], axis=1)
