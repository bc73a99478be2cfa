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
from ltlrl.irl.proposals import (MERGE_GRACE, check_proposal, dissolve_clusters,
                                 merge_clusters, reassign_demonstrations, split_cluster)
from ltlrl.product.contract import MDPLike

__all__ = ["ClusteringResult", "bcirl", "nonparametric_bcirl", "adjusted_rand_index"]


@dataclass(frozen=True)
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
    max_iter = check_count(max_iter, "max_iter")
    m_steps = check_count(m_steps, "m_steps", minimum=0)
    step0 = check_positive(step_size, "step_size")
    tol = check_positive(tol, "tol", allow_zero=True)
    scale = check_positive(prior_scale, "prior_scale")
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
    max_iter = check_count(max_iter, "max_iter")
    min_iter = check_count(min_iter, "min_iter", minimum=0)
    patience = check_count(patience, "patience")
    m_steps = check_count(m_steps, "m_steps", minimum=0)
    final_m_steps = check_count(final_m_steps, "final_m_steps", minimum=0)
    step0 = check_positive(step_size, "step_size")
    n_particles = check_count(n_particles, "n_particles")
    scale = check_positive(prior_scale, "prior_scale")
    tol = check_positive(tol, "tol", allow_zero=True)
    proposal = check_proposal(proposal)
    if m_step == "auto":
        m_step = "maxent" if proposal == "prior" else "scaled"
    direction = _check_direction(m_step)
    proposal_steps = check_count(proposal_steps, "proposal_steps", minimum=0)
    split_proposals = check_count(split_proposals, "split_proposals")
    split_iterations = check_count(split_iterations, "split_iterations")
    n, d = prob.n, prob.dim

    thetas = np.zeros((0, d))
    policies = np.zeros((0, prob.model.n_states, prob.model.n_actions))
    steps = np.zeros(0)
    L = np.zeros((n, 0))                      # log P(tau^i | theta_j)
    beta = np.zeros((n, 0))                   # current (re-sampled) assignments
    hist: dict[str, list[float]] = {"n_clusters": [], "log_likelihood": []}
    labels_prev = None
    stable = 0
    settled = False                           # the partition stopped changing (convergence)
    frozen = np.zeros(0, dtype=bool)
    age = np.zeros(0, dtype=np.int64)
    beta_seen = np.zeros((n, 0))
    bar = tqdm(range(max_iter), desc="non-parametric BCIRL", disable=not progress, leave=False)
    for sweep in bar:
        # line 8: a new cluster from the prior
        th_new = rng.normal(0.0, scale, d)
        pol_new = prob.policy(th_new)
        thetas = np.vstack([thetas, th_new[None]])
        policies = np.concatenate([policies, pol_new[None]])
        steps = np.append(steps, step0)
        L = np.hstack([L, prob.log_likelihoods(pol_new[None])])
        beta = np.hstack([beta, np.zeros((n, 1))])
        K = thetas.shape[0]
        nc = beta.sum(axis=0)
        # lines 10-17: re-seat every demonstration
        for i in rng.permutation(n):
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
        # line 18: remove empty clusters
        keep = nc > 1e-12
        thetas, policies, steps = thetas[keep], policies[keep], steps[keep]
        L, beta, nc = L[:, keep], beta[:, keep], nc[keep]
        frozen = np.append(frozen, False)[keep]
        age = np.append(age + 1, 0)[keep]     # sweeps each cluster has survived
        beta_seen = np.hstack([beta_seen, np.zeros((n, 1))])[:, keep]
        K = thetas.shape[0]
        # lines 19-25: M-step per cluster (skipped for a cluster whose members did not change
        # and whose last M-step could not improve it any more)
        for j in range(K):
            w = beta[:, j]
            if frozen[j] and np.array_equal(w, beta_seen[:, j]):
                continue
            thetas[j], policies[j], _o, steps[j], acc = prob.m_step(
                thetas[j], policies[j], w, n_steps=m_steps, step_size=steps[j],
                direction=direction)
            frozen[j] = acc == 0
            beta_seen[:, j] = w
        L = prob.log_likelihoods(policies)
        if proposal == "split-merge" and K > 1:  # merge moves (ltlrl.irl.proposals)
            keep, beta = dissolve_clusters(L, beta, d, alpha=alpha, protect=age < MERGE_GRACE,
                                           lengths=prob.demos.lengths)
            thetas, policies, steps, L = thetas[keep], policies[keep], steps[keep], L[:, keep]
            beta, frozen, beta_seen = beta[:, keep], frozen[keep], beta_seen[:, keep]
            age = age[keep]
            nc = beta.sum(axis=0)
            K = thetas.shape[0]
        if proposal == "split-merge" and K > 1:  # merge move with refitting
            merge = merge_clusters(prob, thetas, policies, L, beta.argmax(axis=1), alpha=alpha,
                                   n_steps=proposal_steps, step_size=step0,
                                   direction=direction, protect=age < MERGE_GRACE)
            if merge is not None:
                k = merge["into"]
                thetas[k], policies[k], L[:, k] = merge["theta"], merge["policy"], merge["L"]
                frozen[k] = False
                keep = np.arange(K) != merge["removed"]
                beta = np.eye(K)[merge["labels"]]
                thetas, policies, steps, L = thetas[keep], policies[keep], steps[keep], L[:, keep]
                beta, frozen, beta_seen = beta[:, keep], frozen[keep], beta_seen[:, keep]
                age = age[keep]
                nc = beta.sum(axis=0)
                K = thetas.shape[0]
        if proposal == "split-merge":  # split move (ltlrl.irl.proposals)
            split = split_cluster(prob, rng, thetas, policies, L, beta.argmax(axis=1),
                                  alpha=alpha, step_size=step0, direction=direction,
                                  n_proposals=split_proposals, n_iter=split_iterations)
            if split is not None:
                j = split["cluster"]
                thetas = np.vstack([thetas, split["thetas"][1:]])
                thetas[j] = split["thetas"][0]
                policies = np.concatenate([policies, split["policies"][1:]])
                policies[j] = split["policies"][0]
                L = np.hstack([L, split["L"][:, 1:]])
                L[:, j] = split["L"][:, 0]
                steps = np.append(steps, step0)
                frozen = np.append(frozen, False)
                frozen[j] = False
                age = np.append(age, 0)
                beta_seen = np.hstack([beta_seen, np.zeros((n, 1))])
                K = thetas.shape[0]
                beta = np.eye(K)[split["labels"]]
                nc = beta.sum(axis=0)
        psi = nc / n
        with np.errstate(divide="ignore"):
            _, ll = _posterior(np.log(psi), L)
        hist["n_clusters"].append(K)
        hist["log_likelihood"].append(ll)
        if progress:
            bar.set_postfix(clusters=K, loglik=f"{ll:.6g}")
        labels = beta.argmax(axis=1)
        if labels_prev is not None and labels_prev.shape == labels.shape and \
                K == len(np.unique(labels)) and _same_partition(labels, labels_prev):
            stable += 1
        else:
            stable = 0
        labels_prev = labels
        if sweep + 1 >= min_iter and stable >= patience:
            settled = True
            break
    bar.close()
    if proposal == "split-merge" and thetas.shape[0] > 1:  # single-demonstration moves
        labels = beta.argmax(axis=1)
        occ = np.unique(labels)
        thetas, policies, steps, L = thetas[occ], policies[occ], steps[occ], L[:, occ]
        labels = np.searchsorted(occ, labels)
        thetas, policies, L, labels, _moves = reassign_demonstrations(
            prob, thetas, policies, L, labels, alpha=alpha, step_size=step0,
            direction=direction)
        beta = np.eye(thetas.shape[0])[labels]
    if proposal == "split-merge" and thetas.shape[0] > 1:  # last merges, none protected
        keep, beta = dissolve_clusters(L, beta, d, alpha=alpha, lengths=prob.demos.lengths)
        thetas, policies, steps = thetas[keep], policies[keep], steps[keep]
        L, beta = L[:, keep], beta[:, keep]
        while thetas.shape[0] > 1:
            merge = merge_clusters(prob, thetas, policies, L, beta.argmax(axis=1), alpha=alpha,
                                   n_steps=proposal_steps, step_size=step0,
                                   direction=direction)
            if merge is None:
                break
            k = merge["into"]
            thetas[k], policies[k], L[:, k] = merge["theta"], merge["policy"], merge["L"]
            keep = np.arange(thetas.shape[0]) != merge["removed"]
            beta = np.eye(thetas.shape[0])[merge["labels"]][:, keep]
            thetas, policies, steps, L = thetas[keep], policies[keep], steps[keep], L[:, keep]
    # final refinement: EM steps on the surviving clusters (monotone, as in bcirl)
    psi = beta.sum(axis=0) / n
    with np.errstate(divide="ignore"):
        post, ll = _posterior(np.log(psi), L)
    for _ in range(final_m_steps):
        psi = post.mean(axis=0)
        for j in range(thetas.shape[0]):
            w = post[:, j]
            thetas[j], policies[j], _o, steps[j], _acc = prob.m_step(
                thetas[j], policies[j], w, n_steps=1, step_size=steps[j],
                direction=direction, objective=float(w @ L[:, j]))
        L = prob.log_likelihoods(policies)
        with np.errstate(divide="ignore"):
            post, ll_new = _posterior(np.log(psi), L)
        done = ll_new - ll <= tol * abs(ll)
        ll = ll_new
        if done:
            break
    # drop clusters that lost all responsibility in the refinement
    keep = post.sum(axis=0) > 1e-9
    if not np.all(keep):
        thetas, policies, L, psi = thetas[keep], policies[keep], L[:, keep], psi[keep]
        psi = psi / psi.sum()
        with np.errstate(divide="ignore"):
            post, ll = _posterior(np.log(psi), L)
    if not hist["log_likelihood"] or hist["log_likelihood"][-1] != ll:
        hist["n_clusters"].append(int(thetas.shape[0]))
        hist["log_likelihood"].append(ll)
    return ClusteringResult(responsibilities=post, labels=post.argmax(axis=1), thetas=thetas,
                            policies=policies, weights=psi, log_likelihood=ll, history=hist,
                            converged=settled)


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
