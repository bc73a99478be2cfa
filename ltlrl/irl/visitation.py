"""State-action visitation frequencies, feature expectations and trajectory likelihoods.

- :func:`visitation_from_demonstrations` -- thesis Algorithm 1 / Eq. 3.38: discounted,
  responsibility-weighted counts of the state-action pairs of the demonstrations.
- :func:`visitation_from_policy` -- thesis Algorithm 2 / Eq. 3.39 (occupancy recursion
  Eqs. 2.3-2.5, visitation Eqs. 2.8-2.9): the discounted state-action visitation of a policy
  started from the (responsibility-weighted) empirical start-state distribution of the
  demonstrations, computed with sparse matrix products (never a dense ``S x A x S`` tensor).
- :func:`feature_expectation` -- Eq. 3.37 / Eq. 2.10.
- :func:`trajectory_log_likelihood` -- ``log P(tau | pi) = sum_t log pi(a_t|s_t) +
  log P(s_{t+1}|s_t, a_t)`` (Algorithm 3, line 11), in log space.

Horizons. The demonstrations are finite, so Eq. 3.38 sums ``gamma^t`` over ``t < T_i`` only.
``visitation_from_policy(..., horizon=...)`` offers three readings:

- ``None`` (default): the infinite discounted sum ``sum_{t >= 0} gamma^t D_t`` (Eq. 2.8),
  solved exactly as the sparse linear system ``(I - gamma M^T) D = D_0``, ``M = Pi P``; the
  total mass is ``sum_i w_i / (1 - gamma)`` (needs ``gamma < 1``);
- ``"demonstrations"``: demonstration ``i`` contributes its start state for ``T_i`` steps,
  i.e. ``sum_{t < T_i} gamma^t`` -- the same horizon as Eq. 3.38, so the expert and policy
  feature expectations have the same total mass (``sum_i w_i (1 - gamma^T_i) / (1 - gamma)``);
  the IRL algorithms use this (Algorithm 2 also truncates, at ``N ~ 1/(1 - gamma)``);
- an int ``H``: every start state contributes ``H`` steps.

Both finite readings are evaluated by Horner's rule, one sparse product per step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ltlrl.irl._common import (Demos, Features, Model, check_count, check_gamma, check_mdp,
                               check_responsibilities, discounted_counts, log_policy, pack_demos)
from ltlrl.product.contract import MDPLike, as_float_array, first_invalid_row, terminal_mask

__all__ = ["visitation_from_demonstrations", "visitation_from_policy", "feature_expectation",
           "trajectory_log_likelihood"]

Horizon = int | str | None


def _check_horizon(horizon: Horizon, gamma: float) -> Horizon:
    if horizon is None:
        if gamma >= 1.0:
            raise ValueError("Expected gamma < 1 for the infinite-horizon visitation "
                             "(horizon=None), got gamma = 1; pass horizon='demonstrations' or an int")
        return None
    if isinstance(horizon, str):
        if horizon != "demonstrations":
            raise ValueError(f"Expected horizon None, 'demonstrations' or a positive int, got "
                             f"{horizon!r}")
        return horizon
    return check_count(horizon, "horizon")


class Propagator:
    """Sparse one-step propagation of state distributions under policies (Eq. 2.3).

    ``push(pi, x)`` returns ``x'(s') = sum_{s,a} P(s'|s,a) pi(a|s) x(s)`` as ``P^T (pi * x)``
    (one sparse product with the transposed transition matrix, kept once).
    """

    def __init__(self, model: Model, terminal: np.ndarray | None = None) -> None:
        self.model = model
        self.PT = model.P.T.tocsr()
        S = model.n_states
        self.live = np.ones(S) if terminal is None else (~terminal).astype(np.float64)

    def effective(self, policy: np.ndarray) -> np.ndarray:
        """The policy with rows of terminal states zeroed (no action after termination)."""
        return policy * self.live[:, None]

    def state_visitation(self, policy: np.ndarray, start_by_length: list[tuple[int, np.ndarray]],
                         gamma: float) -> np.ndarray:
        """``sum_g sum_{t < L_g} gamma^t M^t rho_g`` by Horner's rule; ``(S,)``.

        ``start_by_length``: pairs ``(L_g, rho_g)`` (start distribution contributing ``L_g``
        steps).
        """
        S = self.model.n_states
        groups = sorted(((int(L), rho) for L, rho in start_by_length if L > 0),
                        key=lambda x: -x[0])
        if not groups:
            return np.zeros(S)
        pe = self.effective(policy)
        T = groups[0][0]
        cum = np.zeros(S)
        y = np.zeros(S)
        k = 0
        for t in range(T - 1, -1, -1):
            while k < len(groups) and groups[k][0] > t:
                cum = cum + groups[k][1]
                k += 1
            if t == T - 1:
                y = cum.copy()
            else:
                y = cum + gamma * (self.PT @ (pe * y[:, None]).ravel())
        return y

    def state_visitation_infinite(self, policy: np.ndarray, rho: np.ndarray,
                                  gamma: float) -> np.ndarray:
        """Solve ``(I - gamma M^T) D = rho`` exactly (Eq. 2.8 summed to infinity); ``(S,)``."""
        S, A = self.model.n_states, self.model.n_actions
        pe = self.effective(policy)
        Pi_T = sp.csr_matrix((pe.ravel(), (np.arange(S * A), np.repeat(np.arange(S), A))),
                             shape=(S * A, S))
        Mt = (self.PT @ Pi_T).tocsc()
        lhs = (sp.identity(S, format="csc") - gamma * Mt).tocsc()
        return np.asarray(spla.spsolve(lhs, rho)).ravel()

    def visitation(self, policy: np.ndarray, demos: Demos, weights: np.ndarray, gamma: float,
                   horizon: Horizon) -> np.ndarray:
        """State-action visitation ``(S, A)`` of ``policy`` from the demonstrations' starts,
        demonstration ``i`` weighted by ``weights[i]`` (Eq. 3.39 with ``beta_ij / n``)."""
        S = self.model.n_states
        if horizon is None:
            rho = np.bincount(demos.starts, weights=weights, minlength=S)
            Ds = self.state_visitation_infinite(policy, rho, gamma)
        elif horizon == "demonstrations":
            groups = []
            for L in np.unique(demos.lengths):
                sel = demos.lengths == L
                groups.append((int(L), np.bincount(demos.starts[sel], weights=weights[sel],
                                                   minlength=S)))
            Ds = self.state_visitation(policy, groups, gamma)
        else:
            rho = np.bincount(demos.starts, weights=weights, minlength=S)
            Ds = self.state_visitation(policy, [(int(horizon), rho)], gamma)
        return self.effective(policy) * Ds[:, None]


def _policies(policy: Any, model: Model) -> tuple[np.ndarray, bool]:
    S, A = model.n_states, model.n_actions
    p = as_float_array(policy, f"a policy array of shape ({S}, {A}) or (K, {S}, {A})")
    single = p.ndim == 2
    if single:
        p = p[None]
    if p.ndim != 3 or p.shape[1:] != (S, A):
        raise ValueError(f"Expected a policy of shape ({S}, {A}) or (K, {S}, {A}), got shape "
                         f"{np.shape(policy)}")
    bad = first_invalid_row(p, 2)
    if bad is not None:
        k, s = bad
        raise ValueError(f"Expected non-negative finite policy probabilities, got "
                         f"{p[k, s].tolist()} at state {s}")
    sums = p.sum(axis=2)
    if np.any(np.abs(sums - 1) > 1e-6):
        k, s = map(int, np.argwhere(np.abs(sums - 1) > 1e-6)[0])
        raise ValueError(f"Expected policy rows summing to 1, got {sums[k, s]:.9g} at state {s}")
    return p, single


def visitation_from_demonstrations(mdp: MDPLike, demos: Any, *, gamma: float,
                                   responsibilities: Any = None) -> np.ndarray:
    """Discounted state-action visitation of the demonstrations (Algorithm 1, Eq. 3.38).

    ``D_j(s, a) = (1/n) sum_i sum_{t < T_i} gamma^t beta_ij 1(s_{i,t} = s, a_{i,t} = a)``,
    one sparse product of the ``(K, n)`` responsibilities with the ``(n, S*A)`` discounted
    count matrix.

    Args:
        mdp: MDP-like object (``n_states``, ``n_actions``, ``transitions``).
        demos: list of :class:`~ltlrl.irl.Trajectory` (``n`` of them).
        gamma: discount in ``(0, 1]``.
        responsibilities: ``None`` (all 1), ``(n,)`` or ``(n, K)`` weights ``beta_ij``.

    Returns:
        ``(S, A)`` (``responsibilities`` None or 1-d) or ``(K, S, A)``.
    """
    model = check_mdp(mdp)
    g = check_gamma(gamma)
    d = pack_demos(demos, model)
    beta, single = check_responsibilities(responsibilities, d.n)
    S, A = model.n_states, model.n_actions
    C = discounted_counts(d, g, S * A, A)
    D = np.asarray((C.T @ beta).T) / d.n                    # (K, S*A)
    D = D.reshape(-1, S, A)
    return D[0] if single else D


def visitation_from_policy(mdp: MDPLike, policy: Any, demos: Any, *, gamma: float,
                           responsibilities: Any = None, horizon: Horizon = None,
                           terminal: Any = None) -> np.ndarray:
    """Discounted state-action visitation of a policy (Algorithm 2, Eq. 3.39, Eqs. 2.3-2.9).

    The start distribution is the responsibility-weighted empirical distribution of the
    demonstrations' first states, ``D_{s,0} = (1/n) sum_i beta_ij 1(s = s_{i,0})`` (Eq. 3.39);
    it is propagated by ``D_{s', t+1} = sum_{s,a} P(s'|s,a) pi(a|s) D_{s,t}`` (Eq. 2.3) and
    ``D_{(s,a)} = pi(a|s) sum_t gamma^t D_{s,t}`` (Eqs. 2.4, 2.9). See the module docstring for
    ``horizon``. After entering a ``terminal`` state no action is taken (its mass stays in
    ``D_s`` but not in ``D_{(s,a)}``) and nothing propagates.

    Args:
        mdp: MDP-like object.
        policy: ``(S, A)`` or ``(K, S, A)`` (one policy per column of ``responsibilities``).
        demos: the demonstrations (their start states and lengths are used).
        gamma: discount (``< 1`` for ``horizon=None``).
        responsibilities: ``None``, ``(n,)`` or ``(n, K)``.
        horizon: ``None`` (infinite), ``"demonstrations"`` or an int.
        terminal: optional boolean mask ``(S,)`` or state indices.

    Returns:
        ``(S, A)`` or ``(K, S, A)``. With ``horizon=None`` and no terminal states the total
        mass of column ``j`` is ``sum_i beta_ij / (n (1 - gamma))``.
    """
    model = check_mdp(mdp)
    g = check_gamma(gamma)
    h = _check_horizon(horizon, g)
    d = pack_demos(demos, model)
    beta, single_b = check_responsibilities(responsibilities, d.n)
    pols, single_p = _policies(policy, model)
    K = beta.shape[1]
    if pols.shape[0] == 1 and K > 1:
        pols = np.repeat(pols, K, axis=0)
    if pols.shape[0] != K:
        raise ValueError(f"Expected one policy per column of responsibilities ({K}), got "
                         f"{pols.shape[0]} policies")
    prop = Propagator(model, terminal_mask(terminal, model))
    out = np.stack([prop.visitation(pols[j], d, beta[:, j] / d.n, g, h) for j in range(K)])
    return out[0] if single_b and single_p else out


def feature_expectation(mdp: MDPLike, features: Any, visitation: Any) -> np.ndarray:
    """``sum_{s,a} D(s, a) phi(s, a)`` (Eq. 3.37; Eq. 2.10 for state features).

    Args:
        features: ``(S, A, d)`` or ``(S, d)`` (dense or sparse, see :mod:`ltlrl.irl`).
        visitation: ``(S, A)`` or ``(K, S, A)``.

    Returns:
        ``(d,)`` or ``(K, d)``.
    """
    model = check_mdp(mdp)
    F = Features(features, model)
    D = np.asarray(visitation, dtype=np.float64)
    if D.shape[-2:] != (model.n_states, model.n_actions) or D.ndim not in (2, 3):
        raise ValueError(f"Expected a visitation of shape ({model.n_states}, {model.n_actions}) "
                         f"or (K, {model.n_states}, {model.n_actions}), got {D.shape}")
    return F.expectation(D)


def trajectory_log_likelihood(mdp: MDPLike, policy: Any, demos: Any, *,
                              include_dynamics: bool = True) -> np.ndarray:
    """``log P(tau^i | pi) = sum_t [log pi(a_t|s_t) + log P(s_{t+1}|s_t,a_t)]`` (log space).

    (Algorithm 3, line 11; the start state is conditioned on.) One sparse product of the
    ``(n, S*A)`` count matrix with ``log pi``.

    Args:
        policy: ``(S, A)`` or ``(K, S, A)``.
        include_dynamics: add the transition log-probabilities (the same for every policy).

    Returns:
        ``(n,)`` for one policy, ``(n, K)`` for ``K`` policies.
    """
    model = check_mdp(mdp)
    d = pack_demos(demos, model)
    pols, single = _policies(policy, model)
    L = log_likelihoods(d, pols, include_dynamics=include_dynamics)
    return L[:, 0] if single else L


def log_likelihoods(d: Demos, policies: np.ndarray, *, include_dynamics: bool = True) -> np.ndarray:
    """``(n, K)`` trajectory log-likelihoods under ``K`` policies ``(K, S, A)`` (internal)."""
    K = policies.shape[0]
    logp = log_policy(policies).reshape(K, -1).T           # (S*A, K)
    L = np.asarray(d.counts @ logp)
    if include_dynamics:
        L = L + d.log_dynamics[:, None]
    return L
