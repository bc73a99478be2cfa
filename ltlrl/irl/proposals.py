"""Proposals for the new cluster of non-parametric BCIRL (thesis Algorithm 4, line 8).

Algorithm 4 draws the reward of the one "new table" of every sweep from the prior,
``theta_new ~ G_0 = N(0, prior_scale^2 I)``, and then re-seats each demonstration ``i`` with
``P(new | tau^i) ∝ alpha P(tau^i | theta_new)`` against ``P(j | tau^i) ∝ nc_j P(tau^i |
theta_j)`` (Eqs. 3.40, A.11). This is Neal's (2000) Algorithm 8 with ``m = 1`` auxiliary
component. With ``d`` features a prior draw is a poor explanation of any demonstration: on the
chapter-3 driving tasks (``d = 42-43``, 30 steps) it is about ``e^-27`` times less likely than
the fitted cluster, so the new table is never taken and the styles are never separated. (On
the 15 x 15 grid, ``d = 4``, the fitted single cluster is the uniform policy and a random
reward can beat it, which is why the thesis's grid experiment works.)

``new_cluster="fit"`` replaces the prior draw by a *data-driven* auxiliary component, as a
Bayesian-nonparametrics practitioner would (Neal 2000, Sec. 6; Jain and Neal 2004 use the
same idea in their split-merge proposals): a demonstration ``k`` is chosen uniformly at
random, and ``theta_new`` is obtained by ``proposal_steps`` line-searched MaxEnt ascent steps
(Eq. 3.27 with the weights ``e_k``) on that one demonstration, started from the reward of the
cluster ``k`` currently sits in (or from a prior draw when there is no cluster yet). The new
component is thus "the current behaviour of ``k``'s cluster, specialised to ``k``"; other
demonstrations of the same behaviour gain likelihood under it too, move to it in the
re-seating, and the M-step then fits it to all of them.

**What this is, exactly.** The re-seating is still the Gibbs conditional of Algorithm 8 *given*
the auxiliary parameter, with the CRP weight ``alpha`` for the new table. Because
``theta_new`` depends on the data (on ``tau^k``) and is not a draw from ``G_0``, and because
the occupied clusters' ``theta_j`` are point estimates refined by M-steps rather than
posterior draws (already so in Algorithm 4), the chain does **not** leave the Dirichlet-process
posterior invariant: no Metropolis-Hastings correction ``G_0(theta)/q(theta | tau^k)`` is
applied (``q`` is a deterministic fit, so its density is not defined). Like Algorithm 4 it is a
stochastic search (stochastic EM) for a high-likelihood partition under the CRP prior, in which
``alpha`` sets how much better the new cluster must explain a demonstration before it is
taken (``log(nc_j / alpha)`` nats). The final EM refinement of
:func:`~ltlrl.irl.nonparametric_bcirl` and the returned exact posteriors over the surviving
clusters are unchanged.

Functions here work on the arrays of a run (``thetas (K, d)``, ``beta (n, K)``) and an
:class:`~ltlrl.irl.maxent.IRLProblem`; :func:`~ltlrl.irl.nonparametric_bcirl` calls
:func:`propose_new_cluster` once per sweep.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NEW_CLUSTER_METHODS", "check_new_cluster", "cluster_penalty", "fit_to_demonstration",
           "propose_new_cluster", "crp_log_prior", "partition_score", "dissolve_clusters",
           "split_cluster", "merge_clusters"]

#: Sweeps a new cluster survives before the merge test of :func:`dissolve_clusters` applies.
MERGE_GRACE = 3

#: Accepted values of ``new_cluster``: ``"prior"`` (Algorithm 4 as printed) and ``"fit"``.
NEW_CLUSTER_METHODS = ("prior", "fit")


def check_new_cluster(method: Any) -> str:
    """Validate the ``new_cluster`` option (``"prior"`` or ``"fit"``)."""
    if not isinstance(method, str) or method not in NEW_CLUSTER_METHODS:
        raise ValueError(f"Expected new_cluster 'prior' or 'fit', got {method!r}")
    return method


def fit_to_demonstration(prob: Any, theta0: np.ndarray, index: int, *, n_steps: int,
                         step_size: float = 0.5, direction: str = "maxent",
                         policy0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A reward fitted to one demonstration: ``n_steps`` line-searched ascent steps on
    ``log P(tau^index | theta)`` from ``theta0`` (Eq. 3.27 with weights ``e_index``; the line
    search of :meth:`IRLProblem.m_step` keeps only steps that do not lower it).

    Args:
        prob: the run's :class:`~ltlrl.irl.maxent.IRLProblem`.
        theta0: ``(d,)`` start.
        index: the demonstration, ``0 <= index < prob.n``.
        n_steps: ascent steps (0 returns ``theta0`` and its policy).
        step_size: initial step (adapted by the line search).
        direction: ``"maxent"`` or ``"likelihood"`` (as ``m_step`` of the clustering).
        policy0: the soft-VI policy of ``theta0`` if known (saves one soft VI).

    Returns:
        ``(theta (d,), policy (S, A))``.
    """
    if not 0 <= int(index) < prob.n:
        raise ValueError(f"Expected a demonstration index in [0, {prob.n}), got {index}")
    theta = np.array(theta0, dtype=np.float64)
    policy = prob.policy(theta) if policy0 is None else policy0
    w = np.zeros(prob.n)
    w[int(index)] = 1.0
    theta, policy, _obj, _step, _acc = prob.m_step(theta, policy, w, n_steps=n_steps,
                                                   step_size=step_size, direction=direction)
    return theta, policy


def propose_new_cluster(prob: Any, rng: np.random.Generator, *, method: str,
                        thetas: np.ndarray, policies: np.ndarray, beta: np.ndarray,
                        prior_scale: float, n_steps: int = 10, step_size: float = 0.5,
                        direction: str = "maxent") -> tuple[np.ndarray, np.ndarray, dict]:
    """The auxiliary ("new table") component of one sweep of non-parametric BCIRL.

    - ``method="prior"``: ``theta ~ N(0, prior_scale^2 I)`` (Algorithm 4, line 8).
    - ``method="fit"``: a demonstration ``k`` chosen uniformly at random;
      ``theta`` = :func:`fit_to_demonstration` of ``k`` started from the reward of ``k``'s
      current cluster (``argmax_j beta_kj``), or from a prior draw when ``beta`` has no
      occupied cluster (the first sweep). See the module docstring for what this
      approximates.

    Args:
        prob: the run's :class:`~ltlrl.irl.maxent.IRLProblem`.
        rng: the run's generator (the prior draw is made for both methods, so the random
            stream has the same shape).
        method: ``"prior"`` or ``"fit"``.
        thetas: ``(K, d)`` current rewards; ``policies`` ``(K, S, A)`` their policies.
        beta: ``(n, K)`` current assignments.
        prior_scale: standard deviation of ``G_0``.
        n_steps, step_size, direction: of the fit (``"fit"`` only).

    Returns:
        ``(theta (d,), policy (S, A), info)`` with ``info["seed_demonstration"]`` (``-1`` for
        ``"prior"``) and ``info["start_cluster"]`` (``-1``: started from the prior draw).
    """
    method = check_new_cluster(method)
    draw = rng.normal(0.0, prior_scale, prob.dim)
    if method == "prior":
        return draw, prob.policy(draw), {"seed_demonstration": -1, "start_cluster": -1}
    k = int(rng.integers(prob.n))
    beta = np.asarray(beta)
    start, pol0 = draw, None
    j = -1
    if beta.shape[1] and beta[k].sum() > 0:
        j = int(np.argmax(beta[k]))
        start, pol0 = thetas[j], policies[j]
    theta, policy = fit_to_demonstration(prob, start, k, n_steps=n_steps, step_size=step_size,
                                         direction=direction, policy0=pol0)
    return theta, policy, {"seed_demonstration": k, "start_cluster": j}


def crp_log_prior(counts: np.ndarray, alpha: float) -> float:
    """Log CRP probability of a partition with occupied cluster sizes ``counts`` (Eqs.
    A.9-A.10 multiplied over the seating order): ``K log alpha + sum_j log Gamma(n_j) -
    log [Gamma(n + alpha) / Gamma(alpha)]``."""
    from scipy.special import gammaln

    c = np.asarray(counts, dtype=np.float64)
    c = c[c > 0]
    n = c.sum()
    return float(c.size * np.log(alpha) + gammaln(c).sum() - gammaln(n + alpha) + gammaln(alpha))


def cluster_penalty(n_parameters: int, n_steps: np.ndarray) -> np.ndarray:
    """Akaike's small-sample correction (AICc) per cluster, in nats: ``d N / (N - d - 1)``
    for a cluster of ``N`` demonstrated steps and ``d`` reward weights; ``d N`` (a cluster
    that cannot pay for itself) when ``N <= d + 1``."""
    N = np.asarray(n_steps, dtype=np.float64)
    d = float(n_parameters)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(N > d + 1, d * N / np.maximum(N - d - 1, 1.0), d * np.maximum(N, 1.0))


def partition_score(L: np.ndarray, labels: np.ndarray, n_parameters: int, *,
                    alpha: float, lengths: np.ndarray | None = None) -> float:
    """Score of a hard clustering with point-estimated rewards, used by the split and merge
    moves: ``log CRP(partition) + sum_i log P(tau^i | theta_{c_i}) - sum_j pen_j`` over the
    occupied clusters (``L`` ``(n, K_all)`` ``log P(tau^i | theta_j)``, ``labels`` ``(n,)``).

    ``pen_j`` is Akaike's correction: the in-sample log-likelihood of a cluster whose ``d``
    reward weights were fitted to its own members overstates its out-of-sample (predictive)
    log-likelihood by about ``d`` nats (AIC), more for small clusters (AICc,
    :func:`cluster_penalty`, with ``N_j`` the demonstrated steps of the cluster, when
    ``lengths`` ``(n,)`` is given). A Bayesian would integrate ``theta`` against ``G_0``
    instead (the marginal likelihood); with the M-step's unregularised fits (``|theta| ~ 20``
    on the driving tasks) the ``G_0 = N(0, I)`` density at the fitted point costs hundreds of
    nats per cluster and is no usable stand-in, while the predictive correction is exactly
    what the comparison of point estimates lacks.
    """
    labels = np.asarray(labels)
    counts = np.bincount(labels, minlength=L.shape[1])
    occ = counts > 0
    if lengths is None:
        pen = float(n_parameters) * np.count_nonzero(occ)
    else:
        steps = np.bincount(labels, weights=np.asarray(lengths, dtype=np.float64),
                            minlength=L.shape[1])
        pen = float(cluster_penalty(n_parameters, steps[occ]).sum())
    return float(crp_log_prior(counts, alpha) + L[np.arange(labels.size), labels].sum() - pen)


def dissolve_clusters(L: np.ndarray, beta: np.ndarray, n_parameters: int, *, alpha: float,
                      protect: np.ndarray | None = None, lengths: np.ndarray | None = None,
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Merge moves against over-splitting (used with ``new_cluster="fit"``).

    A data-driven new cluster always fits its seed demonstration better than the shared
    cluster, and a small cluster fitted to its own few members always explains them better
    than a large one, so without a price for a cluster the search keeps spurious ones (on the
    driving task: 6-9 clusters). Each cluster ``j``, smallest first, is tentatively dissolved
    (its members go to the other cluster that explains each best, the other rewards
    unchanged), and the move is kept when it does not lower :func:`partition_score` (CRP
    prior of the partition, log-likelihoods, ``n_parameters`` nats per cluster). Repeated
    until no dissolution is accepted. Refitting the receiving clusters could only raise their
    likelihood, so the test is conservative (it keeps a cluster in doubt).

    Args:
        L: ``(n, K)`` ``log P(tau^i | theta_j)``.
        beta: ``(n, K)`` assignments (hard or re-sampled; the move uses ``argmax``).
        n_parameters: the price of a cluster in nats (``d``, the number of reward weights).
        protect: ``(K,)`` bool, clusters that may receive members but are not dissolved
            (:func:`~ltlrl.irl.nonparametric_bcirl` protects clusters younger than
            :data:`MERGE_GRACE` sweeps, which have not had the M-steps to grow yet).

    Returns:
        ``(keep (K,) bool, beta (n, K))``: the dissolved clusters' members have one-hot rows
        on their new clusters; other rows are unchanged. At least one cluster is kept.
    """
    beta = np.array(beta, dtype=np.float64)
    K = L.shape[1]
    keep = np.ones(K, dtype=bool)
    protect = np.zeros(K, dtype=bool) if protect is None else np.asarray(protect, dtype=bool)
    labels = beta.argmax(axis=1)
    changed = True
    while changed and keep.sum() > 1:
        changed = False
        current = partition_score(L, labels, n_parameters, alpha=alpha, lengths=lengths)
        counts = np.bincount(labels, minlength=K)
        order = [j for j in np.argsort(counts, kind="stable") if keep[j] and not protect[j]]
        for j in order:
            members = labels == j
            others = np.flatnonzero(keep & (np.arange(K) != j))
            new = labels.copy()
            if members.any():
                new[members] = others[np.argmax(L[np.ix_(members, others)], axis=1)]
            score = partition_score(L, new, n_parameters, alpha=alpha, lengths=lengths)
            if score >= current:
                keep[j] = False
                labels = new
                rows = np.flatnonzero(members)
                beta[rows] = 0.0
                beta[rows, new[rows]] = 1.0
                changed = True
                break
    return keep, beta


def split_cluster(prob: Any, rng: np.random.Generator, thetas: np.ndarray,
                  policies: np.ndarray, L: np.ndarray, labels: np.ndarray, *, alpha: float,
                  n_iter: int = 6, m_steps: int = 3, proposal_steps: int = 10,
                  step_size: float = 0.5, direction: str = "maxent") -> dict | None:
    """A split move (Jain and Neal 2004, with a restricted EM in place of restricted Gibbs).

    Two demonstrations ``k1 != k2`` are chosen uniformly at random; if they sit in the same
    cluster ``j`` (so larger clusters are split more often), two children are started from
    ``theta_j`` fitted to ``k1`` and to ``k2`` (:func:`fit_to_demonstration`), and ``n_iter``
    rounds of hard EM restricted to ``j``'s members (each member to the child that explains it
    better, ``k1``/``k2`` fixed; ``m_steps`` line-searched ascent steps per child) fit them.
    The split is accepted when it raises :func:`partition_score` (CRP prior, log-likelihoods,
    ``d`` nats per cluster); this is a greedy (MAP) acceptance, not a Metropolis-Hastings
    ratio: the restricted EM is deterministic given ``k1, k2``, so its proposal density is not
    available.

    Args:
        prob: the run's :class:`~ltlrl.irl.maxent.IRLProblem`.
        thetas, policies, L, labels: ``(K, d)``, ``(K, S, A)``, ``(n, K)``, ``(n,)``.
        alpha: CRP concentration.

    Returns:
        ``None`` when no split is proposed or it is rejected, otherwise a dict with
        ``cluster`` (``j``), ``thetas`` ``(2, d)`` and ``policies`` ``(2, S, A)`` of the two
        children (the first replaces ``j``, the second is new), ``labels`` ``(n,)`` (the new
        child has label ``K``), ``L`` ``(n, 2)`` and ``gain`` (score difference).
    """
    n = prob.n
    if n < 2:
        return None
    k1, k2 = (int(x) for x in rng.choice(n, 2, replace=False))
    j = int(labels[k1])
    if labels[k2] != j:
        return None
    members = np.flatnonzero(labels == j)
    kids = [fit_to_demonstration(prob, thetas[j], k, n_steps=proposal_steps,
                                 step_size=step_size, direction=direction, policy0=policies[j])
            for k in (k1, k2)]
    th = np.stack([kids[0][0], kids[1][0]])
    pol = np.stack([kids[0][1], kids[1][1]])
    steps = [step_size, step_size]
    Lc = prob.log_likelihoods(pol)
    for _ in range(n_iter):
        to_b = Lc[members, 1] > Lc[members, 0]
        to_b[members == k1], to_b[members == k2] = False, True
        for c, mask in ((0, ~to_b), (1, to_b)):
            w = np.zeros(n)
            w[members[mask]] = 1.0
            th[c], pol[c], _o, steps[c], _a = prob.m_step(th[c], pol[c], w, n_steps=m_steps,
                                                          step_size=steps[c],
                                                          direction=direction)
        Lc = prob.log_likelihoods(pol)
    to_b = Lc[members, 1] > Lc[members, 0]
    to_b[members == k1], to_b[members == k2] = False, True
    K = L.shape[1]
    new_labels = np.array(labels, copy=True)
    new_labels[members[to_b]] = K
    L_new = np.hstack([L, Lc[:, 1:2]])
    L_new[:, j] = Lc[:, 0]
    d = thetas.shape[1]
    lengths = prob.demos.lengths
    gain = partition_score(L_new, new_labels, d, alpha=alpha, lengths=lengths) - \
        partition_score(L, labels, d, alpha=alpha, lengths=lengths)
    if gain <= 0:
        return None
    return {"cluster": j, "thetas": th, "policies": pol, "labels": new_labels, "L": Lc,
            "gain": float(gain)}


def merge_clusters(prob: Any, thetas: np.ndarray, policies: np.ndarray, L: np.ndarray,
                   labels: np.ndarray, *, alpha: float, n_steps: int = 10,
                   step_size: float = 0.5, direction: str = "maxent",
                   protect: np.ndarray | None = None) -> dict | None:
    """A merge move with refitting (the counterpart of :func:`split_cluster`).

    Every unprotected occupied cluster ``j``, smallest first, is tried against the cluster
    ``k`` that explains its members best in total: ``theta_k`` is refitted to the members of
    both (``n_steps`` line-searched ascent steps from ``theta_k``) and the merge is accepted as
    soon as it does not lower :func:`partition_score`. Unlike :func:`dissolve_clusters` the
    receiver is refitted, which is what a small cluster of a few over-fitted demonstrations
    needs to lose its advantage.

    Returns:
        ``None`` (no merge accepted) or a dict with ``removed`` (``j``), ``into`` (``k``),
        ``theta`` ``(d,)``, ``policy`` ``(S, A)`` and ``L`` ``(n,)`` of the merged cluster,
        ``labels`` ``(n,)`` (``j``'s members relabelled ``k``) and ``gain``.
    """
    labels = np.asarray(labels)
    K = L.shape[1]
    counts = np.bincount(labels, minlength=K)
    occupied = np.flatnonzero(counts > 0)
    if occupied.size < 2:
        return None
    protect = np.zeros(K, dtype=bool) if protect is None else np.asarray(protect, dtype=bool)
    d = thetas.shape[1]
    lengths = prob.demos.lengths
    current = partition_score(L, labels, d, alpha=alpha, lengths=lengths)
    for j in occupied[np.argsort(counts[occupied], kind="stable")]:
        if protect[j]:
            continue
        members = labels == j
        others = occupied[occupied != j]
        k = int(others[np.argmax(L[np.ix_(members, others)].sum(axis=0))])
        union = members | (labels == k)
        w = union.astype(np.float64)
        th, pol, _o, _s, _a = prob.m_step(thetas[k], policies[k], w, n_steps=n_steps,
                                          step_size=step_size, direction=direction)
        Lk = prob.log_likelihoods(pol[None])[:, 0]
        new_labels = np.where(members, k, labels)
        L_new = np.array(L, copy=True)
        L_new[:, k] = Lk
        gain = partition_score(L_new, new_labels, d, alpha=alpha, lengths=lengths) - current
        if gain >= 0:
            return {"removed": int(j), "into": k, "theta": th, "policy": pol, "L": Lk,
                    "labels": new_labels, "gain": float(gain)}
    return None
