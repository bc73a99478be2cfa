"""Apprenticeship learning via IRL (Abbeel and Ng 2004; thesis Sec. 2.4, "SVM based IRL").

The reward is linear, ``r(s, a) = w^T phi(s, a)``, so the return of a policy is
``w^T mu(pi)`` (Eqs. 2.52-2.56) with ``mu(pi)`` its discounted feature expectation (Eq. 2.10).
Starting from the optimal policy of a random ``w^(0)``, each iteration

1. finds the point ``mu_bar`` of the convex hull of ``mu(pi^(0)), ..., mu(pi^(i-1))`` closest
   to the expert's ``mu_E`` (Eqs. 2.60-2.63, with the mixture weights summing to **1**; the
   thesis prints 0 in Eq. 2.63) -- a small quadratic program solved with cvxpy; and sets
   ``w = mu_E - mu_bar`` (``method="projection"``), or solves the max-margin problem
   ``max_{t, ||w||_2 <= 1} t`` s.t. ``w^T mu_E >= w^T mu^(j) + t`` for all ``j``
   (``method="max_margin"``, a second-order cone program, cvxpy);
2. stops if the distance ``||mu_E - mu_bar||`` (projection) or the margin ``t`` (max margin)
   is at most ``epsilon`` -- by the minimax theorem both equal the distance from ``mu_E`` to
   the hull, so the final mixture is within ``epsilon`` of the expert;
3. otherwise computes the optimal policy ``pi^(i)`` of ``r = w^T phi`` by value iteration
   (``ltlrl.learners.value_iteration``, Eq. 2.20) and its feature expectation.

The result is a *mixture*: follow ``pi^(j)`` for a whole episode with probability
``lambda_j`` (Eqs. 2.57-2.59); its feature expectation is ``sum_j lambda_j mu^(j)`` (Eq. 2.11).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ltlrl.irl._common import SeedLike, as_generator, check_count, check_positive
from ltlrl.irl.maxent import IRLProblem
from ltlrl.product.contract import MDPLike

__all__ = ["ApprenticeshipResult", "apprenticeship", "closest_point_in_hull"]


@dataclass(frozen=True, eq=False)
class ApprenticeshipResult:
    """Result of :func:`apprenticeship`.

    Names: ``weights`` here are *reward* weights (also readable as :attr:`thetas`, the name
    :class:`~ltlrl.irl.ClusteringResult` and :class:`~ltlrl.irl.IRLResult` use for them); the
    *mixture* weights of the policies are ``mixture`` (``ClusteringResult.weights`` are the
    mixture weights of its clusters).

    Attributes:
        weights: ``(k, d)`` reward weights ``w^(i)`` whose optimal policies were computed
            (row 0 the random start); the same array as :attr:`thetas`.
        policies: ``(k, S, A)`` the (deterministic, one-hot) optimal policies ``pi^(i)``.
        mixture: ``(k,)`` mixture probabilities ``lambda`` (non-negative, sum to 1).
        feature_expectation: ``(d,)`` the mixture's feature expectation
            ``sum_i lambda_i mu(pi^(i))``.
        expert_feature_expectation: ``(d,)`` ``mu_E`` of the demonstrations (Eq. 3.38).
        policy_feature_expectations: ``(k, d)`` ``mu(pi^(i))``.
        distance: ``||mu_E - feature_expectation||_2``.
        converged: whether the distance / margin reached ``epsilon``.
        history: ``{"distance": [...], "margin": [...]}`` per iteration (``margin`` only
            for ``method="max_margin"``).
    """

    weights: np.ndarray
    policies: np.ndarray
    mixture: np.ndarray
    feature_expectation: np.ndarray
    expert_feature_expectation: np.ndarray
    policy_feature_expectations: np.ndarray = field(repr=False, default=None)
    distance: float = float("nan")
    converged: bool = False
    history: dict[str, list[float]] = field(repr=False, default_factory=dict)

    @property
    def thetas(self) -> np.ndarray:
        """``(k, d)`` reward weights: :attr:`weights` under the name the clustering results
        use."""
        return self.weights


def closest_point_in_hull(points: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Weights ``lambda`` (``(k,)``, ``>= 0``, sum 1) minimising ``||target - points^T lambda||``
    (Eqs. 2.60-2.63); a quadratic program solved with cvxpy."""
    import cvxpy as cp

    M = np.asarray(points, dtype=np.float64)
    k = M.shape[0]
    if k == 1:
        return np.ones(1)
    # scale for conditioning; the minimiser does not change
    scale = max(1.0, float(np.max(np.abs(M))), float(np.max(np.abs(target))))
    lam = cp.Variable(k, nonneg=True)
    prob = cp.Problem(cp.Minimize(cp.sum_squares((M / scale).T @ lam - target / scale)),
                      [cp.sum(lam) == 1])
    _solve(prob)
    x = np.clip(np.asarray(lam.value, dtype=np.float64).ravel(), 0.0, None)
    return x / x.sum()


def _solve(prob: Any) -> None:
    import cvxpy as cp

    for solver in ("CLARABEL", "ECOS", "OSQP", "SCS"):
        if solver not in cp.installed_solvers():
            continue
        try:
            prob.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if prob.status in ("optimal", "optimal_inaccurate"):
            return
    raise RuntimeError(f"Expected cvxpy to solve the apprenticeship sub-problem, got status "
                       f"{prob.status!r}")


def _max_margin(points: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
    """``max_{t, ||w|| <= 1} t`` s.t. ``w^T target >= w^T mu_j + t`` (Abbeel and Ng, Sec. 3)."""
    import cvxpy as cp

    M = np.asarray(points, dtype=np.float64)
    d = M.shape[1]
    w = cp.Variable(d)
    t = cp.Variable()
    cons = [cp.norm(w, 2) <= 1, (target[None, :] - M) @ w >= t]
    prob = cp.Problem(cp.Maximize(t), cons)
    _solve(prob)
    return np.asarray(w.value, dtype=np.float64).ravel(), float(t.value)


def apprenticeship(mdp: MDPLike, features: Any, demos: Any, *, gamma: float,
                   method: str = "projection", epsilon: float | None = None,
                   max_iter: int = 100, horizon: Any = None, terminal: Any = None,
                   seed: SeedLike = None, progress: bool = True,
                   warm_start: bool = True) -> ApprenticeshipResult:
    """Apprenticeship learning (Abbeel and Ng; thesis Sec. 2.4, Eqs. 2.57-2.63).

    Args:
        mdp: ``LabelledMDP`` / ``ProductMDP`` (MDP-like).
        features: ``(S, A, d)`` or ``(S, d)``.
        demos: list of :class:`~ltlrl.irl.Trajectory`; ``mu_E`` is their mean discounted
            feature count (Eq. 3.38) and the policies' ``mu(pi)`` start from their start states.
        gamma: discount ``< 1``.
        method: ``"projection"`` (closest point of the hull, cvxpy QP) or ``"max_margin"``
            (cvxpy SOCP).
        epsilon: stopping distance; default ``1e-3 * max(1, ||mu_E||)``.
        max_iter: maximal number of RL steps.
        horizon: feature-expectation horizon of the policies, default ``None`` (infinite,
            as in Abbeel and Ng: then ``mu_E`` from demonstrations of length ``T`` is exact
            up to ``gamma^T``); ``"demonstrations"`` uses the demonstrations' lengths.
        terminal: optional terminal-state mask.
        seed: for the random ``w^(0)``.
        progress: tqdm progress bar.
        warm_start: start each value iteration from the previous RL step's values (default;
            the values are within the tolerance ``1e-10`` of ``V*`` either way).

    Returns:
        :class:`ApprenticeshipResult`.
    """
    if method not in ("projection", "max_margin"):
        raise ValueError(f"Expected method 'projection' or 'max_margin', got {method!r}")
    from ltlrl.learners import value_iteration

    prob = IRLProblem(mdp, features, demos, gamma=gamma, horizon=horizon, terminal=terminal)
    rng = as_generator(seed)
    max_iter = check_count(max_iter, "max_iter")
    S, A = prob.model.n_states, prob.model.n_actions
    ones = np.ones(prob.n)
    mu_e = prob.expert_features(ones)
    eps = (1e-3 * max(1.0, float(np.linalg.norm(mu_e))) if epsilon is None
           else check_positive(epsilon, "epsilon"))

    warm: list[np.ndarray] = []            # values of the previous RL step (warm start)

    def rl(w: np.ndarray) -> np.ndarray:
        nrm = float(np.linalg.norm(w))
        r = prob.features.reward(w / nrm if nrm > 0 else w)
        res = value_iteration(prob.model, r, gamma=prob.gamma, terminal=prob._terminal_arg,
                              tol=1e-10, v0=warm[-1] if warm and warm_start else None)
        warm[:] = [res.v]
        pol = np.zeros((S, A))
        pol[np.arange(S), res.policy] = 1.0
        return pol

    w = rng.normal(size=prob.dim)
    weights = [w]
    policies = [rl(w)]
    mus = [prob.policy_features(policies[0], ones)]
    hist: dict[str, list[float]] = {"distance": []}
    if method == "max_margin":
        hist["margin"] = []
    converged = False
    bar = tqdm(range(max_iter), desc=f"apprenticeship ({method})", disable=not progress,
               leave=False)
    for _ in bar:
        M = np.array(mus)
        lam = closest_point_in_hull(M, mu_e)
        mu_bar = lam @ M
        dist = float(np.linalg.norm(mu_e - mu_bar))
        hist["distance"].append(dist)
        if method == "projection":
            w = mu_e - mu_bar
            crit = dist
        else:
            w, margin = _max_margin(M, mu_e)
            hist["margin"].append(margin)
            crit = margin
        if progress:
            bar.set_postfix(distance=f"{dist:.3g}")
        if crit <= eps or dist <= eps:
            converged = True
            break
        pol = rl(w)
        weights.append(w)
        policies.append(pol)
        mus.append(prob.policy_features(pol, ones))
    bar.close()
    M = np.array(mus)
    lam = closest_point_in_hull(M, mu_e)
    mu_bar = lam @ M
    dist = float(np.linalg.norm(mu_e - mu_bar))
    converged = converged or dist <= eps
    return ApprenticeshipResult(weights=np.array(weights), policies=np.array(policies),
                                mixture=lam, feature_expectation=mu_bar,
                                expert_feature_expectation=mu_e, policy_feature_expectations=M,
                                distance=dist, converged=converged, history=hist)
