"""Behaviour-clustering IRL (thesis Sec. 3.6, Algorithms 3 and 4; appendix A).

The demonstrations come from ``m`` unknown behaviours ``c_j``, each a maximum-entropy agent
with its own reward ``r_j = theta_j^T phi`` (the generative model of Sec. 3.6). Both
algorithms alternate

- an E-step: ``beta_ij = P(c_j | tau^i) ∝ Psi(c_j) P(tau^i | theta_j)`` (Eqs. 3.15, 3.18,
  3.40), with ``P(tau^i | theta_j) = prod_t pi_j(a_t|s_t) P(s_{t+1}|s_t, a_t)`` computed in log
  space (a product of 30 probabilities underflows otherwise), and
- an M-step: for every cluster, ascent on ``sum_i beta_ij log P(tau^i | theta_j)`` along the
  weighted MaxEnt gradient ``phi_bar_D_j - phi_bar_pi_j`` (Eqs. 3.25-3.28, Algorithms 1-2),
  and ``Psi(c_j) = (1/n) sum_i beta_ij`` (Eq. 3.36).

:func:`bcirl` (Algorithm 3) has a fixed number ``K`` of clusters; its M-step accepts a step
only if the weighted log-likelihood does not decrease (a line search), so the EM
log-likelihood ``sum_i log sum_j Psi_j P(tau^i | theta_j)`` never decreases (appendix A.1).
:func:`nonparametric_bcirl` (Algorithm 4) puts a Chinese Restaurant Process prior on the
assignments (appendix A.2-A.3, Eq. A.11): each sweep draws one new cluster from the prior,
re-seats every demonstration by weighted re-sampling from its posterior, removes empty
clusters and takes M-steps. With ``proposal="split-merge"`` it also makes the data-driven
split and merge moves of :mod:`ltlrl.irl.proposals`, without which it cannot open a second
cluster when there are many features (the chapter-3 driving tasks).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import logsumexp
from tqdm.auto import tqdm

from ltlrl.irl._common import (SeedLike, as_generator, check_count, check_positive)
from ltlrl.irl.maxent import IRLProblem
from ltlrl.irl.proposals import (MERGE_GRACE, MergeMove, SplitMove, check_proposal,
                                 dissolve_clusters, merge_clusters, reassign_demonstrations,
                                 split_cluster)
from ltlrl.product.contract import MDPLike

__all__ = ["ClusteringResult", "bcirl", "nonparametric_bcirl", "adjusted_rand_index"]


@dataclass(frozen=True, eq=False)
class ClusteringResult:
    """Result of :func:`bcirl` and :func:`nonparametric_bcirl`.

    Attributes:
        responsibilities: ``(n, K)`` ``beta_ij = P(c_j | tau^i)`` (Eq. 3.18/3.40), rows sum
            to 1; column ``j`` belongs to ``thetas[j]`` and ``policies[j]``.
        labels: ``(n,)`` ``argmax_j beta_ij``.
        thetas: ``(K, d)`` reward weights of the clusters.
        policies: ``(K, S, A)`` maximum-entropy policies of the clusters (Eq. 3.4).
        weights: ``(K,)`` ``Psi(c_j)`` (Eq. 3.36), sums to 1.
        log_likelihood: ``sum_i log sum_j Psi_j P(tau^i | theta_j)`` (transition
            probabilities included, start states conditioned on).
        history: ``{"n_clusters": [...], "log_likelihood": [...]}`` per iteration.
        converged: whether the algorithm stopped by its convergence test rather than by
            running out of iterations. :func:`bcirl`: the EM log-likelihood improved by less
            than ``tol * |LL|`` before ``max_iter``. :func:`nonparametric_bcirl`: the hard
            assignment of the sampler stayed the same for ``patience`` sweeps (after
            ``min_iter``) before ``max_iter`` sweeps were used up (the final refinement of
            at most ``final_m_steps`` EM iterations is a budget, not part of the test).
    """

    responsibilities: np.ndarray
    labels: np.ndarray
    thetas: np.ndarray
    policies: np.ndarray
    weights: np.ndarray
    log_likelihood: float
    history: dict[str, list[float]] = field(repr=False)
    converged: bool = False

    @property
    def n_clusters(self) -> int:
        return int(self.thetas.shape[0])

    @property
    def mixture_weights(self) -> np.ndarray:
        """``(K,)`` the cluster prior ``Psi(c_j)``: the same array as :attr:`weights` (named so
        that it is not read as reward weights, which are :attr:`thetas`)."""
        return self.weights


#: M-step directions: ``"scaled"`` (the MaxEnt gradient, diagonally preconditioned),
#: ``"maxent"`` (Eq. 3.27 as printed), ``"likelihood"`` (exact gradient).
M_STEPS = ("scaled", "maxent", "likelihood")


def _posterior(log_prior: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, float]:
    """Responsibilities ``(n, K)`` and ``sum_i log sum_j exp(log_prior_j + L_ij)``."""
    joint = L + log_prior[None, :]
    norm = logsumexp(joint, axis=1)
    return np.exp(joint - norm[:, None]), float(norm.sum())


def _check_direction(direction: str) -> str:
    if direction not in M_STEPS:
        raise ValueError(f"Expected m_step 'scaled', 'maxent' or 'likelihood', got {direction!r}")
    return direction


def _check_em_options(max_iter: Any, m_steps: Any, step_size: Any, tol: Any,
                      prior_scale: Any) -> tuple[int, int, float, float, float]:
    """The options both clustering algorithms share, validated: ``(max_iter >= 1,
    m_steps >= 0, step_size > 0, tol >= 0, prior_scale > 0)``."""
    return (check_count(max_iter, "max_iter"), check_count(m_steps, "m_steps", minimum=0),
            check_positive(step_size, "step_size"),
            check_positive(tol, "tol", allow_zero=True),
            check_positive(prior_scale, "prior_scale"))


def bcirl(mdp: MDPLike, features: Any, demos: Any, *, gamma: float, n_clusters: int,
          temperature: float = 1.0, max_iter: int = 100, m_steps: int = 3,
          step_size: float = 0.5, m_step: str = "scaled", tol: float = 1e-5,
          prior_scale: float = 1.0, horizon: Any = "demonstrations", terminal: Any = None,
          vi_tol: float = 1e-6, seed: SeedLike = None, progress: bool = True,
          warm_start: bool = True) -> ClusteringResult:
    """Parametric behaviour-clustering IRL: EM with ``K`` clusters (Algorithm 3).

    Initialisation: ``theta_j ~ N(0, prior_scale^2 I)`` (line 3), ``Psi = 1/K`` (line 4).
    Each iteration: soft VI per cluster (line 9); E-step ``beta_ij ∝ Psi_j P(tau^i|theta_j)``
    in log space (lines 10-12, Eq. 3.18); M-step ``Psi_j = mean_i beta_ij`` (line 19, Eq. 3.36)
    and up to ``m_steps`` ascent steps per cluster along ``phi_bar_D_j - phi_bar_pi_j``
    (lines 13-18, Eq. 3.27) with a line search: a step is kept only if
    ``sum_i beta_ij log P(tau^i|theta_j)`` does not decrease (else the step is halved), which
    makes the EM log-likelihood monotone (generalised EM, appendix A.1). Stops when the
    log-likelihood improves by less than ``tol * |LL|`` or after ``max_iter`` iterations.

    Args:
        mdp, features, demos, gamma, temperature, horizon, terminal, vi_tol: as in
            :func:`~ltlrl.irl.maxent_irl`.
        n_clusters: ``K >= 1``.
        m_steps: ascent steps per cluster and EM iteration (Algorithm 3 takes one).
        step_size: initial step size (adapted per cluster by the line search; the direction is
            normalised by the cluster's total responsibility, so it is a per-demonstration
            feature-expectation difference).
        m_step: the ascent direction: ``"scaled"`` (default: the MaxEnt gradient of Eq. 3.27
            divided feature by feature by the features' second moments, a diagonal Newton
            step, see :meth:`IRLProblem.scaled_direction`), ``"maxent"`` (Eq. 3.27 as
            printed) or ``"likelihood"`` (the exact gradient of the weighted trajectory
            log-likelihood). All three are line-searched on the same objective; ``"scaled"``
            converges in about 10 steps where the plain gradient needs hundreds with many
            sparse features (on the 15 x 15 grid a parametric run takes 0.3 s instead of 22 s).
        prior_scale: standard deviation of the random initial ``theta_j``.
        seed: int or Generator.
        progress: tqdm progress bar.
        warm_start: start each soft VI from the soft values of the nearest ``theta`` solved
            before (the same cluster's previous one; default). The result agrees with
            ``warm_start=False`` to within ``vi_tol``, with fewer sweeps.

    Returns:
        :class:`ClusteringResult` (``history["log_likelihood"]`` is non-decreasing).
    """
    prob = IRLProblem(mdp, features, demos, gamma=gamma, temperature=temperature,
                      horizon=horizon, terminal=terminal, vi_tol=vi_tol, warm_start=warm_start)
    rng = as_generator(seed)
    K = check_count(n_clusters, "n_clusters")
    max_iter, m_steps, step0, tol, scale = _check_em_options(max_iter, m_steps, step_size, tol,
                                                             prior_scale)
    direction = _check_direction(m_step)
    thetas = rng.normal(0.0, scale, (K, prob.dim))
    policies = np.stack([prob.policy(t) for t in thetas])
    psi = np.full(K, 1.0 / K)
    steps = np.full(K, step0)
    hist: dict[str, list[float]] = {"n_clusters": [], "log_likelihood": []}
    L = prob.log_likelihoods(policies)
    bar = tqdm(range(max_iter), desc="BCIRL (EM)", disable=not progress, leave=False)
    ll = -np.inf
    converged = False
    for _ in bar:
        with np.errstate(divide="ignore"):
            beta, ll = _posterior(np.log(psi), L)                     # E-step
        hist["n_clusters"].append(K)
        hist["log_likelihood"].append(ll)
        if progress:
            bar.set_postfix(loglik=f"{ll:.6g}")
        if len(hist["log_likelihood"]) > 1:
            prev = hist["log_likelihood"][-2]
            if ll - prev <= tol * abs(prev):
                converged = True
                break
        psi = beta.mean(axis=0)                                       # Eq. 3.36
        for j in range(K):                                            # Eq. 3.25
            w = beta[:, j]
            obj = float(w @ L[:, j])
            thetas[j], policies[j], _obj, steps[j], _acc = prob.m_step(
                thetas[j], policies[j], w, n_steps=m_steps, step_size=steps[j],
                direction=direction, objective=obj)
        L = prob.log_likelihoods(policies)
    bar.close()
    with np.errstate(divide="ignore"):
        beta, ll = _posterior(np.log(psi), L)
    if hist["log_likelihood"][-1] != ll:
        hist["n_clusters"].append(K)
        hist["log_likelihood"].append(ll)
    return ClusteringResult(responsibilities=beta, labels=beta.argmax(axis=1), thetas=thetas,
                            policies=policies, weights=psi, log_likelihood=ll, history=hist,
                            converged=converged)


def _bootstrap(rng: np.random.Generator, post: np.ndarray, n_particles: int) -> np.ndarray:
    """Weighted re-sampling of a distribution (Algorithm 4, line 16)."""
    draws = rng.choice(post.size, size=n_particles, p=post)
    return np.bincount(draws, minlength=post.size) / n_particles


def _mixture_posterior(psi: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`_posterior` with mixture weights ``psi`` ``(K,)`` (a zero weight is ``-inf``)."""
    with np.errstate(divide="ignore"):
        return _posterior(np.log(psi), L)


@dataclass(eq=False)
class _Clusters:
    """The clusters of a :func:`nonparametric_bcirl` run: entry ``j`` of every array (column
    ``j`` of the ``(n, K)`` ones) belongs to cluster ``j``, and every change of the set of
    clusters goes through :meth:`add` or :meth:`keep`, so the arrays stay aligned.

    Attributes:
        thetas: ``(K, d)`` reward weights.
        policies: ``(K, S, A)`` their soft-VI policies.
        steps: ``(K,)`` each cluster's current step size (adapted by the line search).
        L: ``(n, K)`` ``log P(tau^i | theta_j)``.
        beta: ``(n, K)`` the current (re-sampled or hard) assignments.
        frozen: ``(K,)`` the last M-step could not improve the cluster.
        age: ``(K,)`` sweeps the cluster has survived (0 in the sweep that opened it).
        seen: ``(n, K)`` the weights of the cluster's last M-step (a frozen cluster whose
            weights are unchanged skips its M-step).
    """

    thetas: np.ndarray
    policies: np.ndarray
    steps: np.ndarray
    L: np.ndarray
    beta: np.ndarray
    frozen: np.ndarray
    age: np.ndarray
    seen: np.ndarray

    @classmethod
    def empty(cls, n: int, d: int, n_states: int, n_actions: int) -> _Clusters:
        return cls(thetas=np.zeros((0, d)), policies=np.zeros((0, n_states, n_actions)),
                   steps=np.zeros(0), L=np.zeros((n, 0)), beta=np.zeros((n, 0)),
                   frozen=np.zeros(0, dtype=bool), age=np.zeros(0, dtype=np.int64),
                   seen=np.zeros((n, 0)))

    @property
    def K(self) -> int:
        return int(self.thetas.shape[0])

    def add(self, theta: np.ndarray, policy: np.ndarray, L: np.ndarray, step: float) -> None:
        """A new cluster (last column) with reward ``theta`` ``(d,)``, its policy ``(S, A)``,
        ``L`` ``(n,)`` and step size ``step``; no members, not frozen, age 0."""
        n = self.L.shape[0]
        self.thetas = np.vstack([self.thetas, theta[None]])
        self.policies = np.concatenate([self.policies, policy[None]])
        self.L = np.hstack([self.L, L[:, None]])
        self.steps = np.append(self.steps, step)
        self.beta = np.hstack([self.beta, np.zeros((n, 1))])
        self.frozen = np.append(self.frozen, False)
        self.age = np.append(self.age, 0)
        self.seen = np.hstack([self.seen, np.zeros((n, 1))])

    def keep(self, which: np.ndarray) -> None:
        """Keep only the clusters ``which`` (a ``(K,)`` bool mask or sorted indices)."""
        self.thetas, self.policies, self.steps = (self.thetas[which], self.policies[which],
                                                  self.steps[which])
        self.L, self.beta, self.seen = self.L[:, which], self.beta[:, which], self.seen[:, which]
        self.frozen, self.age = self.frozen[which], self.age[which]

    def set_cluster(self, j: int, theta: np.ndarray, policy: np.ndarray,
                    L: np.ndarray) -> None:
        """Replace cluster ``j``'s reward, policy and ``L`` column; it is no longer frozen."""
        self.thetas[j], self.policies[j], self.L[:, j] = theta, policy, L
        self.frozen[j] = False

    def hard(self, labels: np.ndarray) -> None:
        """One-hot assignments ``beta`` from ``labels`` ``(n,)`` over the current clusters."""
        self.beta = np.eye(self.K)[labels]

    def apply_merge(self, move: MergeMove) -> None:
        """Cluster ``move.removed`` merged into ``move.into`` (refitted)."""
        self.set_cluster(move.into, move.theta, move.policy, move.L)
        keep = np.arange(self.K) != move.removed
        self.hard(move.labels)
        self.keep(keep)

    def apply_split(self, move: SplitMove, step: float) -> None:
        """Cluster ``move.cluster`` replaced by the first child; the second is a new cluster
        (step size ``step``)."""
        j = move.cluster
        self.add(move.thetas[1], move.policies[1], move.L[:, 1], step)
        self.set_cluster(j, move.thetas[0], move.policies[0], move.L[:, 0])
        self.hard(move.labels)


def nonparametric_bcirl(mdp: MDPLike, features: Any, demos: Any, *, gamma: float,
                        alpha: float = 3.0, temperature: float = 1.0, max_iter: int = 100,
                        min_iter: int = 10, patience: int = 5, m_steps: int = 1,
                        final_m_steps: int = 20, step_size: float = 0.5,
                        m_step: str = "auto", n_particles: int = 1, prior_scale: float = 1.0,
                        tol: float = 1e-5,
                        horizon: Any = "demonstrations", terminal: Any = None,
                        vi_tol: float = 1e-6, seed: SeedLike = None,
                        progress: bool = True, proposal: str = "prior",
                        proposal_steps: int = 10, split_proposals: int = 4,
                        warm_start: bool = True,
                        split_iterations: int = 10) -> ClusteringResult:
    """Non-parametric behaviour-clustering IRL with a CRP prior (Algorithm 4).

    Starts with no clusters (``beta_i = 0``, line 4). Each sweep:

    1. draws one new cluster ``theta_new ~ N(0, prior_scale^2 I)`` from the prior (line 8)
       and its soft-VI policy;
    2. re-seats every demonstration ``i`` in turn (lines 10-17): removes its mass from the
       soft counts ``nc`` (line 15), forms the CRP posterior
       ``beta'_ij ∝ p_j P(tau^i | theta_j)`` with ``p_j ∝ nc_j`` for occupied clusters and
       ``p_new ∝ alpha`` for the new one (Eqs. 3.40, A.11), in log space, and sets ``beta_i``
       by weighted re-sampling of ``n_particles`` draws from ``beta'_i`` (line 16,
       ``bootStrap``); once the new cluster is occupied it is an ordinary cluster for the rest
       of the sweep;
    3. removes empty clusters (line 18, ``nc.sparsify()``);
    4. takes ``m_steps`` line-searched ascent steps per cluster along
       ``phi_bar_D_j - phi_bar_pi_j`` with weights ``beta_j`` (lines 19-24) and sets
       ``Psi_j = nc_j / n`` (line 25).

    Stops after ``max_iter`` sweeps, or (after ``min_iter``) when the hard assignment has not
    changed for ``patience`` sweeps. Then up to ``final_m_steps`` EM iterations (as in
    :func:`bcirl`, stopping when the log-likelihood improves by less than ``tol * |LL|``)
    refine the ``theta_j``, and the returned responsibilities are the posteriors
    ``beta_ij ∝ Psi_j P(tau^i|theta_j)`` over the surviving clusters.

    Args:
        alpha: CRP concentration (the thesis uses 3; "values ranging till 20 gave similar
            results").
        n_particles: draws of the weighted re-sampling (1: a hard CRP seat, as in a
            Gibbs sampler for a Dirichlet-process mixture).
        proposal: ``"prior"`` (default: Algorithm 4 as printed) or ``"split-merge"``: after
            each sweep's M-step, a merge move (the smallest cluster, not younger than
            ``MERGE_GRACE`` sweeps, is merged into the cluster that explains its members best
            and refitted) and a split move (the cluster of two random demonstrations is
            split by the best of ``split_proposals`` soft EMs restricted to its members, from
            random responsibilities), each accepted when it raises the CRP prior of the
            partition plus the log-likelihood minus an AICc price per cluster; after the
            sweeps, single demonstrations are moved between clusters (with refits) while that
            raises the same score, and merges are repeated until none is accepted. See
            :mod:`ltlrl.irl.proposals` for what this approximates. Needed with many features
            (the driving tasks, 42-43), where a prior draw rarely explains a demonstration
            well enough to open a new cluster.
        proposal_steps: ascent steps that fit a merged cluster to its members
            (``"split-merge"`` only).
        m_step: ``"auto"`` (default): ``"maxent"`` with ``proposal="prior"`` (Algorithm 4
            as printed, one step along Eq. 3.27 per sweep: its clusters form while the
            rewards are still rough, and with the faster ``"scaled"`` steps the first cluster
            fits the average of all demonstrations so well that a prior draw beats it less
            often -- 9/10 instead of 10/10 small 4-expert grids), ``"scaled"`` with
            ``"split-merge"`` (its moves compare fitted clusters, so the fits should be
            converged). Or any direction of :func:`bcirl`.
        split_proposals: restricted EMs tried per split move (the best is kept; see
            :func:`~ltlrl.irl.proposals.split_cluster`).
        split_iterations: rounds of each restricted EM (``n_iter`` of
            :func:`~ltlrl.irl.proposals.split_cluster`; fewer rounds make a split move
            cheaper, the split moves being most of the cost of ``"split-merge"``).
        others: as in :func:`bcirl`.

    Returns:
        :class:`ClusteringResult`; ``history`` records the number of clusters and the
        log-likelihood ``sum_i log sum_j Psi_j P(tau^i|theta_j)`` after every sweep (it is not
        monotone: the sampler may explore), and finally after the refinement; ``converged``
        is True when the partition settled (``patience`` unchanged sweeps) before
        ``max_iter`` (see :class:`ClusteringResult`).

    Progress: with ``progress=True`` a tqdm bar advances once per sweep and shows the number
    of clusters and the log-likelihood (a sweep over 10,000 demonstrations of the 15 x 15
    grid takes about 3-6 s on one core); ``progress=False`` silences it.
    """
    prob = IRLProblem(mdp, features, demos, gamma=gamma, temperature=temperature,
                      horizon=horizon, terminal=terminal, vi_tol=vi_tol, warm_start=warm_start)
    rng = as_generator(seed)
    alpha = check_positive(alpha, "alpha")
    max_iter, m_steps, step0, tol, scale = _check_em_options(max_iter, m_steps, step_size, tol,
                                                             prior_scale)
    min_iter = check_count(min_iter, "min_iter", minimum=0)
    patience = check_count(patience, "patience")
    final_m_steps = check_count(final_m_steps, "final_m_steps", minimum=0)
    n_particles = check_count(n_particles, "n_particles")
    proposal = check_proposal(proposal)
    if m_step == "auto":
        m_step = "maxent" if proposal == "prior" else "scaled"
    direction = _check_direction(m_step)
    proposal_steps = check_count(proposal_steps, "proposal_steps", minimum=0)
    split_proposals = check_count(split_proposals, "split_proposals")
    split_iterations = check_count(split_iterations, "split_iterations")
    moves = proposal == "split-merge"
    fit = {"alpha": alpha, "step_size": step0, "direction": direction}

    cl = _Clusters.empty(prob.n, prob.dim, prob.model.n_states, prob.model.n_actions)
    hist: dict[str, list[float]] = {"n_clusters": [], "log_likelihood": []}
    labels_prev = None
    stable = 0
    settled = False                           # the partition stopped changing (convergence)
    bar = tqdm(range(max_iter), desc="non-parametric BCIRL", disable=not progress, leave=False)
    for sweep in bar:
        cl.age = cl.age + 1                   # sweeps each cluster has survived
        # line 8: a new cluster from the prior
        th_new = rng.normal(0.0, scale, prob.dim)
        pol_new = prob.policy(th_new)
        cl.add(th_new, pol_new, prob.log_likelihoods(pol_new[None])[:, 0], step0)
        nc = _reseat(rng, cl.beta, cl.L, alpha=alpha, n_particles=n_particles)  # lines 10-17
        keep = nc > 1e-12                     # line 18: remove empty clusters
        cl.keep(keep)
        nc = nc[keep]
        _sweep_m_steps(prob, cl, n_steps=m_steps, direction=direction)  # lines 19-24
        if moves and cl.K > 1:                # merge moves (ltlrl.irl.proposals)
            keep, cl.beta = dissolve_clusters(cl.L, cl.beta, prob.dim, alpha=alpha,
                                              protect=cl.age < MERGE_GRACE,
                                              lengths=prob.demos.lengths)
            cl.keep(keep)
            nc = cl.beta.sum(axis=0)
        if moves and cl.K > 1:                # merge move with refitting
            merge = merge_clusters(prob, cl.thetas, cl.policies, cl.L, cl.beta.argmax(axis=1),
                                   n_steps=proposal_steps, protect=cl.age < MERGE_GRACE,
                                   **fit)
            if merge is not None:
                cl.apply_merge(merge)
                nc = cl.beta.sum(axis=0)
        if moves:                             # split move (ltlrl.irl.proposals)
            split = split_cluster(prob, rng, cl.thetas, cl.policies, cl.L,
                                  cl.beta.argmax(axis=1), n_proposals=split_proposals,
                                  n_iter=split_iterations, **fit)
            if split is not None:
                cl.apply_split(split, step0)
                nc = cl.beta.sum(axis=0)
        _, ll = _mixture_posterior(nc / prob.n, cl.L)  # line 25: Psi_j = nc_j / n
        hist["n_clusters"].append(cl.K)
        hist["log_likelihood"].append(ll)
        if progress:
            bar.set_postfix(clusters=cl.K, loglik=f"{ll:.6g}")
        labels = cl.beta.argmax(axis=1)
        if labels_prev is not None and labels_prev.shape == labels.shape and \
                cl.K == len(np.unique(labels)) and _same_partition(labels, labels_prev):
            stable += 1
        else:
            stable = 0
        labels_prev = labels
        if sweep + 1 >= min_iter and stable >= patience:
            settled = True
            break
    bar.close()
    if moves:
        _final_moves(prob, cl, n_steps=proposal_steps, **fit)
    post, psi, ll = _refine(prob, cl, n_iter=final_m_steps, tol=tol, direction=direction)
    if not hist["log_likelihood"] or hist["log_likelihood"][-1] != ll:
        hist["n_clusters"].append(cl.K)
        hist["log_likelihood"].append(ll)
    return ClusteringResult(responsibilities=post, labels=post.argmax(axis=1),
                            thetas=cl.thetas, policies=cl.policies, weights=psi,
                            log_likelihood=ll, history=hist, converged=settled)


def _reseat(rng: np.random.Generator, beta: np.ndarray, L: np.ndarray, *, alpha: float,
            n_particles: int) -> np.ndarray:
    """Re-seat every demonstration in a random order (Algorithm 4, lines 10-17), updating the
    rows of ``beta`` ``(n, K)`` in place; the last column is the new cluster, which has CRP
    mass ``alpha`` while it is empty. Returns the soft counts ``nc`` ``(K,)``."""
    nc = beta.sum(axis=0)
    for i in rng.permutation(beta.shape[0]):
        nc = nc - beta[i]
        nc[np.abs(nc) < 1e-12] = 0.0
        prior = nc.copy()
        if prior[-1] <= 0:            # the new cluster is still empty: CRP mass alpha
            prior[-1] = alpha
        with np.errstate(divide="ignore"):
            logp = np.log(np.maximum(prior, 0.0)) + L[i]
        post = np.exp(logp - logsumexp(logp))
        beta[i] = _bootstrap(rng, post / post.sum(), n_particles)
        nc = nc + beta[i]
    return nc


def _sweep_m_steps(prob: IRLProblem, cl: _Clusters, *, n_steps: int, direction: str) -> None:
    """Algorithm 4, lines 19-24: ``n_steps`` ascent steps per cluster with weights
    ``beta_j``, skipped for a cluster whose members did not change and whose last M-step could
    not improve it any more; then ``L`` is recomputed."""
    for j in range(cl.K):
        w = cl.beta[:, j]
        if cl.frozen[j] and np.array_equal(w, cl.seen[:, j]):
            continue
        cl.thetas[j], cl.policies[j], _o, cl.steps[j], acc = prob.m_step(
            cl.thetas[j], cl.policies[j], w, n_steps=n_steps, step_size=cl.steps[j],
            direction=direction)
        cl.frozen[j] = acc == 0
        cl.seen[:, j] = w
    cl.L = prob.log_likelihoods(cl.policies)


def _final_moves(prob: IRLProblem, cl: _Clusters, *, n_steps: int, alpha: float,
                 step_size: float, direction: str) -> None:
    """After the sweeps of ``proposal="split-merge"``: single-demonstration moves over the
    occupied clusters, then dissolutions and merges (none protected) until none is
    accepted."""
    if cl.K > 1:                              # single-demonstration moves
        labels = cl.beta.argmax(axis=1)
        occ = np.unique(labels)
        cl.keep(occ)
        cl.thetas, cl.policies, cl.L, labels, _moves = reassign_demonstrations(
            prob, cl.thetas, cl.policies, cl.L, np.searchsorted(occ, labels), alpha=alpha,
            step_size=step_size, direction=direction)
        cl.hard(labels)
    if cl.K > 1:                              # last merges, none protected
        keep, cl.beta = dissolve_clusters(cl.L, cl.beta, prob.dim, alpha=alpha,
                                          lengths=prob.demos.lengths)
        cl.keep(keep)
        while cl.K > 1:
            merge = merge_clusters(prob, cl.thetas, cl.policies, cl.L, cl.beta.argmax(axis=1),
                                   alpha=alpha, n_steps=n_steps, step_size=step_size,
                                   direction=direction)
            if merge is None:
                break
            cl.apply_merge(merge)


def _refine(prob: IRLProblem, cl: _Clusters, *, n_iter: int, tol: float,
            direction: str) -> tuple[np.ndarray, np.ndarray, float]:
    """The final refinement of :func:`nonparametric_bcirl`: up to ``n_iter`` EM iterations
    (one M-step per cluster each, monotone as in :func:`bcirl`) from ``Psi = mean beta``,
    stopping when the log-likelihood improves by less than ``tol * |LL|``; clusters that lost
    all responsibility are dropped. Returns ``(responsibilities (n, K), Psi (K,), LL)``."""
    psi = cl.beta.sum(axis=0) / prob.n
    post, ll = _mixture_posterior(psi, cl.L)
    for _ in range(n_iter):
        psi = post.mean(axis=0)
        for j in range(cl.K):
            w = post[:, j]
            cl.thetas[j], cl.policies[j], _o, cl.steps[j], _acc = prob.m_step(
                cl.thetas[j], cl.policies[j], w, n_steps=1, step_size=cl.steps[j],
                direction=direction, objective=float(w @ cl.L[:, j]))
        cl.L = prob.log_likelihoods(cl.policies)
        post, ll_new = _mixture_posterior(psi, cl.L)
        done = ll_new - ll <= tol * abs(ll)
        ll = ll_new
        if done:
            break
    keep = post.sum(axis=0) > 1e-9           # drop clusters that lost all responsibility
    if not np.all(keep):
        cl.keep(keep)
        psi = psi[keep] / psi[keep].sum()
        post, ll = _mixture_posterior(psi, cl.L)
    return post, psi, ll


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    return adjusted_rand_index(a, b) == 1.0


def adjusted_rand_index(labels_true: Any, labels_pred: Any) -> float:
    """Adjusted Rand index of two labellings (Hubert and Arabie, 1985); 1 for equal partitions.

    ``ARI = (sum_ij C(n_ij, 2) - E) / (0.5 (sum_i C(a_i, 2) + sum_j C(b_j, 2)) - E)`` with
    ``E = sum_i C(a_i, 2) sum_j C(b_j, 2) / C(n, 2)``, from the contingency table ``n_ij``.
    Returns 1.0 when both labellings put everything in one cluster (or all apart).
    """
    a = np.asarray(labels_true).ravel()
    b = np.asarray(labels_pred).ravel()
    if a.shape != b.shape:
        raise ValueError(f"Expected two labellings of the same length, got {a.size} and {b.size}")
    n = a.size
    if n < 2:
        return 1.0
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    table = np.zeros((ai.max() + 1, bi.max() + 1), dtype=np.int64)
    np.add.at(table, (ai, bi), 1)

    def c2(x: np.ndarray) -> float:
        x = x.astype(np.float64)
        return float((x * (x - 1) / 2).sum())

    index = c2(table)
    sa, sb = c2(table.sum(axis=1)), c2(table.sum(axis=0))
    expected = sa * sb / (n * (n - 1) / 2)
    maximum = 0.5 * (sa + sb)
    if maximum == expected:
        return 1.0
    return (index - expected) / (maximum - expected)
