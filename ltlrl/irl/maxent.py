"""Maximum-entropy IRL (thesis Sec. 3.4, Eqs. 3.4-3.11) and its building blocks.

The reward is linear in features, ``r_theta(s, a) = theta^T phi(s, a)``. For a given
``theta`` soft value iteration (``ltlrl.learners.soft_value_iteration``, Eqs. 3.1-3.3) gives
the maximum-entropy policy ``pi(a|s) = exp(Q(s, a) - V(s))`` (Eq. 3.4); the log-likelihood
gradient of the demonstrations is the difference of feature expectations (Eq. 3.11)::

    dL/dtheta = phi_bar_D - phi_bar_pi,
    phi_bar_D  = (1/n) sum_i sum_t gamma^t phi(s_t^i, a_t^i)       (Eq. 3.38, Algorithm 1)
    phi_bar_pi = sum_{s,a} D_pi(s, a) phi(s, a)                    (Eq. 3.39, Algorithm 2)

with the policy visitation ``D_pi`` started from the empirical start states of the
demonstrations. By default it uses the demonstrations' own horizons
(``horizon="demonstrations"``), so both feature expectations have the same total mass; see
:mod:`ltlrl.irl.visitation`.

:class:`IRLProblem` bundles the validated inputs for :mod:`ltlrl.irl.clustering` as well:
soft VI for a ``theta``, the weighted feature-expectation gradient (Eq. 3.27), the weighted
trajectory log-likelihood and its exact gradient, and an M-step with a line search that never
decreases the weighted log-likelihood (used by EM, Algorithm 3).

Warm starts. Consecutive soft-VI calls of one optimisation (gradient steps of MaxEnt IRL, the
line-search candidates and M-steps of one cluster) solve for nearby rewards.
:meth:`IRLProblem.solve` keeps the soft values of the last few ``theta`` it solved and starts
each soft VI from those of the nearest one (``soft_value_iteration(..., v0=...)``): in MaxEnt
IRL the previous gradient step, in the clustering the same cluster's previous ``theta`` (the
clusters' rewards are far apart). The soft Bellman operator is a contraction, so the start
changes only the number of sweeps: the values are within ``vi_tol`` of the fixed point either
way (``warm_start=False`` starts every call from zero, for comparison).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from tqdm.auto import tqdm

from ltlrl.irl._common import (Features, SeedLike, as_generator, check_count, check_gamma,
                               check_mdp, check_positive, discounted_counts, pack_demos)
from ltlrl.irl.visitation import Propagator, _check_horizon, log_likelihoods
from ltlrl.learners.dp import SoftValueResult, soft_value_iteration
from ltlrl.product.contract import MDPLike, terminal_mask

__all__ = ["IRLResult", "maxent_irl", "IRLProblem"]


@dataclass(frozen=True, eq=False)
class IRLResult:
    """Result of :func:`maxent_irl`.

    Attributes:
        theta: ``(d,)`` learned reward weights, ``r(s, a) = theta^T phi(s, a)``.
        policy: ``(S, A)`` maximum-entropy policy of ``theta`` (Eq. 3.4).
        log_likelihood: ``sum_i log P(tau^i | theta)`` (policy and transition
            probabilities, start states conditioned on).
        history: ``{"log_likelihood": [...], "gradient_norm": [...]}`` per iteration
            (``gradient_norm`` is ``||phi_bar_D - phi_bar_pi||_inf``).
        feature_expectation: ``(d,)`` ``phi_bar_pi`` of ``policy``.
        expert_feature_expectation: ``(d,)`` ``phi_bar_D``.
        converged: whether ``||phi_bar_D - phi_bar_pi||_inf < tol`` was reached.
    """

    theta: np.ndarray
    policy: np.ndarray
    log_likelihood: float
    history: dict[str, list[float]] = field(repr=False)
    feature_expectation: np.ndarray = field(repr=False, default=None)
    expert_feature_expectation: np.ndarray = field(repr=False, default=None)
    converged: bool = False


class IRLProblem:
    """Validated inputs of an IRL run and the operations the algorithms need (internal).

    Args mirror :func:`maxent_irl`. ``theta`` vectors are ``(d,)``, weights over
    demonstrations are ``(n,)`` (``beta_ij`` of one cluster ``j``; all ones for MaxEnt IRL).
    """

    def __init__(self, mdp: MDPLike, features: Any, demos: Any, *, gamma: float,
                 temperature: float = 1.0, horizon: Any = "demonstrations",
                 terminal: Any = None, vi_tol: float = 1e-6, vi_max_iter: int = 100_000,
                 warm_start: bool = True) -> None:
        self.mdp = mdp
        self.model = check_mdp(mdp)
        self.gamma = check_gamma(gamma)
        self.horizon = _check_horizon(horizon, self.gamma)
        self.temperature = check_positive(temperature, "temperature")
        self.vi_tol = check_positive(vi_tol, "vi_tol")
        self.vi_max_iter = check_count(vi_max_iter, "vi_max_iter")
        self.features = Features(features, self.model)
        self.features.warn_if_badly_scaled(stacklevel=4)
        self.demos = pack_demos(demos, self.model)
        S, A = self.model.n_states, self.model.n_actions
        self.terminal = terminal_mask(terminal, self.model)
        if self.gamma >= 1.0 and not self.terminal.any():
            raise ValueError(
                "Expected gamma < 1 for a model without terminal states, got gamma = 1: soft "
                "value iteration (Eqs. 3.1-3.3) then has no fixed point (the soft values grow "
                "by the entropy at every sweep); pass gamma < 1, or terminal= the states "
                "where episodes end")
        self.prop = Propagator(self.model, self.terminal if self.terminal.any() else None)
        self._terminal_arg = self.terminal if self.terminal.any() else None
        Cd = discounted_counts(self.demos, self.gamma, S * A, A)
        #: ``(n, d)``: discounted feature counts phi(tau^i) = sum_t gamma^t phi(s_t, a_t).
        self.demo_features = self._count_features(Cd)
        self._Cd = Cd
        self._squared: tuple[Features, np.ndarray] | None = None   # for direction="scaled"
        self.warm_start = bool(warm_start)
        self._warm_thetas: list[np.ndarray] = []     # last solved thetas and their soft values
        self._warm_values: list[np.ndarray] = []
        #: number of soft-VI calls and of their sweeps (for benchmarks)
        self.n_soft_vi = 0
        self.n_sweeps = 0

    # ----------------------------------------------------------------- pieces
    def _count_features(self, C: sp.csr_matrix, F: Features | None = None) -> np.ndarray:
        """``C @ phi`` for counts ``C`` ``(n, S*A)``: ``(n, d)`` (``F`` default: the features)."""
        F = self.features if F is None else F
        S, A = self.model.n_states, self.model.n_actions
        if F.kind == "state":
            agg = sp.csr_matrix((np.ones(S * A), (np.arange(S * A), np.repeat(np.arange(S), A))),
                                shape=(S * A, S))
            C = C @ agg
        out = C @ F.matrix
        return np.asarray(out.toarray() if sp.issparse(out) else out)

    @property
    def n(self) -> int:
        return self.demos.n

    @property
    def dim(self) -> int:
        return self.features.dim

    #: how many recent ``(theta, soft values)`` pairs :meth:`solve` keeps for warm starts
    WARM_CACHE = 32

    def solve(self, theta: np.ndarray) -> SoftValueResult:
        """Soft VI for ``r = Phi theta`` (Eqs. 3.1-3.4); ``v`` within ``vi_tol`` of the fixed
        point. With warm starts on, it starts from the soft values of the nearest (Euclidean
        in ``theta``) of the last :attr:`WARM_CACHE` solved ``theta``."""
        theta = np.asarray(theta, dtype=np.float64)
        v0 = None
        if self.warm_start and self._warm_thetas:
            dist = np.linalg.norm(np.asarray(self._warm_thetas) - theta[None], axis=1)
            v0 = self._warm_values[int(np.argmin(dist))]
        self.n_soft_vi += 1
        res = soft_value_iteration(self.model, self.features.reward(theta), gamma=self.gamma,
                                   temperature=self.temperature, terminal=self._terminal_arg,
                                   tol=self.vi_tol, max_iter=self.vi_max_iter, v0=v0)
        self.n_sweeps += res.iterations
        if self.warm_start:
            self._warm_thetas.append(theta.copy())
            self._warm_values.append(res.v)
            if len(self._warm_thetas) > self.WARM_CACHE:
                del self._warm_thetas[0], self._warm_values[0]
        return res

    def policy(self, theta: np.ndarray) -> np.ndarray:
        """Maximum-entropy policy ``(S, A)`` of ``theta`` (soft VI, Eqs. 3.1-3.4)."""
        return self.solve(theta).policy

    def expert_features(self, weights: np.ndarray) -> np.ndarray:
        """``phi_bar_D`` of Eq. 3.38 with weights ``beta_ij`` (``(1/n) sum_i w_i phi(tau^i)``)."""
        return weights @ self.demo_features / self.n

    def policy_features(self, policy: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``phi_bar_pi`` of Eq. 3.39 / Algorithm 2 with weights ``beta_ij``."""
        D = self.prop.visitation(policy, self.demos, weights / self.n, self.gamma, self.horizon)
        return self.features.expectation(D)

    def scaled_direction(self, policy: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The MaxEnt gradient ``phi_bar_D - phi_bar_pi`` (Eq. 3.27) divided, feature by
        feature, by ``(E_D[phi_k^2] + E_pi[phi_k^2]) / 2`` (discounted second moments under
        the same visitations, plus a floor of ``1e-3`` of their mean).

        This is a diagonal preconditioner: the Hessian of the MaxEnt log-likelihood is minus
        the covariance of the discounted feature counts, and for sparse features (indicators)
        its diagonal is about the second moment. For an indicator the step is then about
        ``2 (c_D - c_pi) / (c_D + c_pi)``, the first-order form of the iterative-scaling
        update ``log(c_D / c_pi)`` (Della Pietra, Della Pietra and Lafferty 1997): rarely
        visited features move as fast as common ones, which the plain gradient does not do
        (on the chapter-3 driving task, 60 plain line-searched steps stop at a
        log-likelihood about 75 nats below this direction's).
        """
        if self._squared is None:
            F2 = self.features.squared()
            self._squared = (F2, self._count_features(self._Cd, F2))
        F2, demo_sq = self._squared
        D = self.prop.visitation(policy, self.demos, weights / self.n, self.gamma, self.horizon)
        phi_pi = self.features.expectation(D)
        phi_d = self.expert_features(weights)
        m2 = 0.5 * (weights @ demo_sq / self.n + F2.expectation(D))
        floor = 1e-3 * max(float(m2.mean()), 1e-300)
        return (phi_d - phi_pi) / (m2 + floor)

    def log_likelihoods(self, policies: np.ndarray) -> np.ndarray:
        """``(n, K)`` ``log P(tau^i | pi_j)`` including the transition probabilities."""
        return log_likelihoods(self.demos, policies)

    def weighted_log_likelihood(self, policy: np.ndarray, weights: np.ndarray) -> float:
        """``sum_i w_i log P(tau^i | pi)`` (the M-step objective of Eq. 3.25)."""
        return float(weights @ self.log_likelihoods(policy[None])[:, 0])

    def likelihood_gradient(self, policy: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Exact gradient of ``sum_i w_i sum_t log pi_theta(a_t|s_t)`` w.r.t. ``theta``.

        With ``log pi = (Q - V)/tau``, ``dV = Pi (phi + gamma P dV)``: the gradient is
        ``(1/tau) [phi(C) + sum_{s,a} x(s) pi(a|s) phi(s, a)]`` where ``C`` are the weighted
        state-action counts and ``x`` solves ``(I - gamma M^T) x = gamma P^T C - C_s`` (one
        sparse solve, like a visitation). Needs ``gamma < 1``.
        """
        S, A = self.model.n_states, self.model.n_actions
        live = self.prop.live
        c = np.asarray(self.demos.counts.T @ weights).ravel() * np.repeat(live, A)  # (S*A,)
        u = self.gamma * (self.prop.PT @ c) - c.reshape(S, A).sum(axis=1)
        x = self.prop.state_visitation_infinite(policy, u, self.gamma)
        pe = self.prop.effective(policy)
        g = self.features.expectation(c.reshape(S, A)) + self.features.expectation(pe * x[:, None])
        return g / self.temperature

    def m_step(self, theta: np.ndarray, policy: np.ndarray, weights: np.ndarray, *,
               n_steps: int, step_size: float, direction: str = "maxent",
               max_backtracks: int = 3, objective: float | None = None,
               ) -> tuple[np.ndarray, np.ndarray, float, float, int]:
        """Gradient ascent on ``sum_i w_i log P(tau^i | theta)`` that never decreases it.

        Each step moves along the MaxEnt gradient ``phi_bar_D - phi_bar_pi`` (Eq. 3.27;
        ``direction="maxent"``) or the exact likelihood gradient (``"likelihood"``),
        normalised by the total weight, and is accepted only if the weighted trajectory
        log-likelihood does not decrease; otherwise the step size is halved (at most
        ``max_backtracks`` times, then the M-step stops). Accepted steps grow the step size
        by 1.5.

        Returns ``(theta, policy, objective, step_size, n_accepted)``.
        """
        total = float(weights.sum())
        if total <= 0:
            return theta, policy, 0.0, step_size, 0
        if objective is None:
            objective = self.weighted_log_likelihood(policy, weights)
        n_accepted = 0
        for _ in range(n_steps):
            if direction == "maxent":
                diff = self.expert_features(weights) - self.policy_features(policy, weights)
                g = diff * (self.n / total)
            elif direction == "scaled":
                g = self.scaled_direction(policy, weights)
            else:
                g = self.likelihood_gradient(policy, weights) / total
            if not np.any(g):
                break
            accepted = False
            for _b in range(max_backtracks + 1):
                cand = theta + step_size * g
                pol = self.policy(cand)
                val = self.weighted_log_likelihood(pol, weights)
                if val >= objective:
                    theta, policy, objective = cand, pol, val
                    step_size *= 1.5
                    accepted = True
                    n_accepted += 1
                    break
                step_size *= 0.5
            if not accepted:
                break
        return theta, policy, objective, step_size, n_accepted


def maxent_irl(mdp: MDPLike, features: Any, demos: Any, *, gamma: float,
               temperature: float = 1.0, optimizer: str = "adam",
               learning_rate: float | None = None, max_iter: int = 500, tol: float = 1e-4,
               theta0: Any = None, init_scale: float = 0.01,
               horizon: Any = "demonstrations", terminal: Any = None,
               vi_tol: float = 1e-8, seed: SeedLike = None,
               progress: bool = True, warm_start: bool = True) -> IRLResult:
    """Maximum-entropy IRL (Ziebart et al.; thesis Sec. 3.4, Eqs. 3.4-3.11).

    Repeats: soft value iteration for ``r = Phi theta`` (Eqs. 3.1-3.4), the gradient
    ``phi_bar_D - phi_bar_pi`` (Eq. 3.11: Algorithm 1 minus Algorithm 2 feature
    expectations), and an ascent step, until ``||phi_bar_D - phi_bar_pi||_inf < tol``.

    Args:
        mdp: a ``LabelledMDP`` or ``ProductMDP`` (anything with ``n_states``, ``n_actions``,
            ``transitions`` CSR ``(S*A, S)``, ``initial``).
        features: ``(S, A, d)`` or ``(S, d)`` (broadcast over actions); dense, or scipy.sparse
            ``(S*A, d)`` / ``(S, d)``.
        demos: list of :class:`~ltlrl.irl.Trajectory` (use :func:`~ltlrl.irl.lift` first for
            a product MDP).
        gamma: discount factor.
        temperature: soft-VI temperature (1 is Eq. 3.1).
        optimizer: ``"adam"`` (default; Adam with ``beta1=0.9``, ``beta2=0.999``) or
            ``"gradient"`` (plain ascent ``theta += learning_rate * grad``).
        learning_rate: default ``0.1`` for Adam and ``1 - gamma`` for plain ascent (feature
            expectations scale like ``1/(1 - gamma)``).
        max_iter: maximal number of gradient steps.
        tol: stop when ``||phi_bar_D - phi_bar_pi||_inf < tol``.
        theta0: initial ``theta`` ``(d,)``; default ``N(0, init_scale^2)`` from ``seed``.
        horizon: policy-visitation horizon (``"demonstrations"``, ``None`` or an int).
        terminal: optional terminal-state mask (no reward, no action after entering).
        vi_tol: soft-VI tolerance (a bound on the sup-norm error of the soft values).
        seed: int or ``numpy.random.Generator``.
        progress: show a tqdm progress bar.
        warm_start: start each soft VI from the previous step's soft values (default; the
            result agrees with ``warm_start=False`` to within the tolerances, only faster).

    Returns:
        :class:`IRLResult`.

    Raises:
        ValueError: bad shapes, a state or action out of range (naming the demonstration and
            step), an empty demonstration list, an unknown optimizer.
    """
    if optimizer not in ("adam", "gradient"):
        raise ValueError(f"Expected optimizer 'adam' or 'gradient', got {optimizer!r}")
    prob = IRLProblem(mdp, features, demos, gamma=gamma, temperature=temperature,
                      horizon=horizon, terminal=terminal, vi_tol=vi_tol,
                      warm_start=warm_start)
    rng = as_generator(seed)
    max_iter = check_count(max_iter, "max_iter")
    tol = check_positive(tol, "tol")
    if learning_rate is None:
        lr = 0.1 if optimizer == "adam" else 1.0 - prob.gamma if prob.gamma < 1 else 0.1
    else:
        lr = check_positive(learning_rate, "learning_rate")
    d = prob.dim
    if theta0 is None:
        theta = rng.normal(0.0, check_positive(init_scale, "init_scale", allow_zero=True), d)
    else:
        theta = np.array(theta0, dtype=np.float64)
        if theta.shape != (d,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"Expected a finite theta0 of shape ({d},), got shape {theta.shape}")
    w = np.ones(prob.n)
    phi_d = prob.expert_features(w)
    m = np.zeros(d)
    v = np.zeros(d)
    b1, b2, eps = 0.9, 0.999, 1e-8
    hist: dict[str, list[float]] = {"log_likelihood": [], "gradient_norm": []}
    converged = False
    policy = prob.policy(theta)
    phi_pi = prob.policy_features(policy, w)
    bar = tqdm(range(1, max_iter + 1), desc="maxent IRL", disable=not progress, leave=False)
    for it in bar:
        grad = phi_d - phi_pi
        gn = float(np.max(np.abs(grad)))
        ll = float(prob.log_likelihoods(policy[None])[:, 0].sum())
        hist["log_likelihood"].append(ll)
        hist["gradient_norm"].append(gn)
        if progress:
            bar.set_postfix(loglik=f"{ll:.4g}", grad=f"{gn:.2e}")
        if gn < tol:
            converged = True
            break
        if optimizer == "adam":
            m = b1 * m + (1 - b1) * grad
            v = b2 * v + (1 - b2) * grad * grad
            theta = theta + lr * (m / (1 - b1 ** it)) / (np.sqrt(v / (1 - b2 ** it)) + eps)
        else:
            theta = theta + lr * grad
        policy = prob.policy(theta)
        phi_pi = prob.policy_features(policy, w)
    bar.close()
    if not converged:
        grad = phi_d - phi_pi
        if float(np.max(np.abs(grad))) < tol:
            converged = True
    ll = float(prob.log_likelihoods(policy[None])[:, 0].sum())
    return IRLResult(theta=theta, policy=policy, log_likelihood=ll, history=hist,
                     feature_expectation=phi_pi, expert_feature_expectation=phi_d,
                     converged=converged)
