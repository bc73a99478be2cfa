"""Split-merge moves for non-parametric BCIRL (``proposal="split-merge"``).

Algorithm 4 (thesis Sec. 3.6, line 8) draws the reward of the one "new table" of every sweep
from the prior, ``theta_new ~ G_0 = N(0, prior_scale^2 I)``, and re-seats each demonstration
``i`` with ``P(new | tau^i) ∝ alpha P(tau^i | theta_new)`` against ``P(j | tau^i) ∝ nc_j
P(tau^i | theta_j)`` (Eqs. 3.40, A.11): Neal's (2000) Algorithm 8 with ``m = 1`` auxiliary
component. With ``d`` features a prior draw is a poor explanation of any demonstration: on the
chapter-3 driving tasks (``d = 42-43``, 30 steps) about ``e^-27`` times less likely than the
fitted cluster, so the new table is practically never taken (the styles were recovered in 2
of 40 runs, docs/chapter3.md). (On the 15 x 15 grid, ``d = 4``, the single fitted cluster is
the uniform policy, which a random reward can beat.)

The standard remedy (Jain and Neal 2004) keeps the Gibbs re-seating and adds moves that change
the partition by whole groups of demonstrations:

- :func:`split_cluster`: two demonstrations chosen at random; if they share a cluster, it
  is split by the best of several soft EMs restricted to its members, each from random
  responsibilities (Jain and Neal's restricted Gibbs scans, with EM in place of Gibbs);
- :func:`merge_clusters` (with refitting) and :func:`dissolve_clusters` (without): a small
  cluster is merged into the cluster that explains its members best;
- :func:`reassign_demonstrations`: single demonstrations moved between clusters, both
  refitted (a demonstration has helped fit its own cluster, so Gibbs re-seating against the
  point estimates rarely moves it).

A move is accepted when it raises :func:`partition_score`: the log CRP probability of the
partition, plus the demonstrations' log-likelihoods under the clusters' point-estimated
rewards, minus an AICc price per cluster (:func:`cluster_penalty`, about ``d`` nats).

**What this is, exactly.** Jain and Neal accept a split or merge with a Metropolis-Hastings
ratio of marginal likelihoods, prior and proposal densities, which makes the chain leave the
Dirichlet-process posterior invariant. Here the rewards are point estimates refined by
M-steps (already so in Algorithm 4) and the proposal is a deterministic fit, so neither the
marginal likelihood nor the proposal density is available. The acceptance is therefore greedy
on a penalised-likelihood (MAP-like) score, with the predictive (AICc) correction standing in
for the Occam factor of the marginal likelihood: the method is a stochastic search for a
high-scoring partition under the CRP prior, not a posterior sampler. (We also tried the
literal variant, Algorithm 8 with its auxiliary component fitted to one random
demonstration and no price per cluster: it overfits the seed and keeps 6-9 clusters on the
driving task; with the price and the moves below it did not settle within 100 sweeps and
ended with one cluster in 3 of 4 runs. Neither is offered.) The thesis's ``G_0 =
N(0, I)`` density as the price does not work either: the unregularised MaxEnt fits have
``|theta| ~ 20`` there, so it charges about 250 nats per cluster and prefers one cluster even
over the true styles (log-likelihood gain about 150).

Functions here take the arrays of a run (``thetas (K, d)``, ``L (n, K)`` log-likelihoods,
``labels (n,)``) and, to fit, an :class:`~ltlrl.irl.maxent.IRLProblem`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

__all__ = ["PROPOSALS", "MERGE_GRACE", "check_proposal", "cluster_penalty",
           "fit_to_demonstration", "crp_log_prior", "partition_score", "dissolve_clusters",
           "SplitMove", "MergeMove", "split_cluster", "merge_clusters",
           "reassign_demonstrations"]

#: Sweeps a new cluster survives before the merge test of :func:`dissolve_clusters` applies.
MERGE_GRACE = 3

#: Extra ascent steps on each child once a split's restricted EM has settled its members, so
#: that its gain compares (nearly) converged fits.
POLISH = 10

#: Accepted values of ``proposal``: ``"prior"`` (Algorithm 4 as printed), ``"split-merge"``.
PROPOSALS = ("prior", "split-merge")


class _Move:
    """Dict-style read access (``move["gain"]``) to the fields of a move, as the moves were
    first returned as dicts."""

    def __getitem__(self, key: str) -> Any:
        if key not in {f.name for f in fields(self)}:
            raise KeyError(key)
        return getattr(self, key)


@dataclass(frozen=True, eq=False)
class SplitMove(_Move):
    """An accepted split move of :func:`split_cluster`.

    Attributes:
        cluster: ``j``, the cluster split; the first child replaces it, the second is new.
        thetas: ``(2, d)`` reward weights of the two children.
        policies: ``(2, S, A)`` their soft-VI policies.
        labels: ``(n,)`` the new hard assignment (the new child has label ``K``).
        L: ``(n, 2)`` ``log P(tau^i | theta_child)``.
        gain: rise of :func:`partition_score` (positive).
    """

    cluster: int
    thetas: np.ndarray
    policies: np.ndarray
    labels: np.ndarray
    L: np.ndarray
    gain: float


@dataclass(frozen=True, eq=False)
class MergeMove(_Move):
    """An accepted merge move of :func:`merge_clusters`.

    Attributes:
        removed: ``j``, the cluster merged away.
        into: ``k``, the cluster that receives ``j``'s members and is refitted.
        theta: ``(d,)`` and policy: ``(S, A)`` of the merged cluster ``k``.
        L: ``(n,)`` ``log P(tau^i | theta_k)`` after the refit.
        labels: ``(n,)`` the new hard assignment (``j``'s members relabelled ``k``; label
            ``j`` stays unused).
        gain: rise of :func:`partition_score` (non-negative).
    """

    removed: int
    into: int
    theta: np.ndarray
    policy: np.ndarray
    L: np.ndarray
    labels: np.ndarray
    gain: float


def check_proposal(method: Any) -> str:
    """Validate the ``proposal`` option of :func:`~ltlrl.irl.nonparametric_bcirl`."""
    if not isinstance(method, str) or method not in PROPOSALS:
        raise ValueError(f"Expected proposal 'prior' or 'split-merge', got {method!r}")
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
    """Merge moves against over-splitting (used with ``proposal="split-merge"``).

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
                  n_iter: int = 10, m_steps: int = 3,
                  step_size: float = 0.5, direction: str = "maxent",
                  n_proposals: int = 1) -> SplitMove | None:
    """A split move (Jain and Neal 2004, with a restricted EM in place of restricted Gibbs).

    Two demonstrations ``k1 != k2`` are chosen uniformly at random; if they sit in the same
    cluster ``j`` (so larger clusters are split more often), ``n_proposals`` two-way splits of
    ``j``'s members are proposed, each by ``n_iter`` rounds of a soft EM restricted to the
    members (Algorithm 3 with ``K = 2`` on ``j``'s demonstrations: both children start at
    ``theta_j``, the responsibilities at random, ``Dirichlet(1, 1)``, with ``k1`` and ``k2``
    on different children; ``m_steps`` line-searched steps per child and round), then
    hardened and polished (:data:`POLISH` steps per child). The proposal with the largest
    gain of :func:`partition_score` (CRP prior, log-likelihoods, AICc price per cluster) is
    accepted if the gain is positive. This is a greedy (MAP) acceptance, not a
    Metropolis-Hastings ratio (the proposal density of an EM is not available).

    Why this proposal: random restarts of EM are what finds the styles in the parametric case
    (Sec. 3.7: EM has local optima), and a restricted EM over one cluster's members is the
    same search inside a split. Seeding the children with rewards fitted to ``k1`` and ``k2``
    alone (the first version of this move) overfits the seeds: on the driving task it proposed
    the true split in 4 of 20 attempts, and on the highway in 1 of 20 with a lower gain than
    wrong splits; the soft restricted EM proposes it in 14/20 and 6-7/20, and there it has
    the largest gain.

    Args:
        prob: the run's :class:`~ltlrl.irl.maxent.IRLProblem`.
        thetas, policies, L, labels: ``(K, d)``, ``(K, S, A)``, ``(n, K)``, ``(n,)``.
        alpha: CRP concentration.

    Returns:
        ``None`` when no split is proposed or it is rejected, otherwise a
        :class:`SplitMove`: ``cluster`` (``j``), ``thetas`` ``(2, d)`` and ``policies``
        ``(2, S, A)`` of the two children (the first replaces ``j``, the second is new),
        ``labels`` ``(n,)`` (the new child has label ``K``), ``L`` ``(n, 2)`` and ``gain``
        (score difference). Its fields can also be read as ``move["gain"]``.
    """
    n = prob.n
    if n < 2:
        return None
    k1, k2 = (int(x) for x in rng.choice(n, 2, replace=False))
    j = int(labels[k1])
    if labels[k2] != j:
        return None
    members = np.flatnonzero(labels == j)
    pairs = [(k1, k2)]
    for _ in range(n_proposals - 1):
        pairs.append(tuple(int(x) for x in rng.choice(members, 2, replace=False)))
    d = thetas.shape[1]
    lengths = prob.demos.lengths
    current = partition_score(L, labels, d, alpha=alpha, lengths=lengths)
    best = None
    for a, b in pairs:
        fit = _restricted_split(prob, rng, thetas[j], policies[j], members, a, b,
                                n_iter=n_iter, m_steps=m_steps, step_size=step_size,
                                direction=direction)
        if fit is None:
            continue
        th, pol, Lc, to_b = fit
        K = L.shape[1]
        new_labels = np.array(labels, copy=True)
        new_labels[members[to_b]] = K
        L_new = np.hstack([L, Lc[:, 1:2]])
        L_new[:, j] = Lc[:, 0]
        gain = partition_score(L_new, new_labels, d, alpha=alpha, lengths=lengths) - current
        if gain > 0 and (best is None or gain > best.gain):
            best = SplitMove(cluster=j, thetas=th, policies=pol, labels=new_labels, L=Lc,
                             gain=float(gain))
    return best


def _restricted_split(prob: Any, rng: np.random.Generator, theta: np.ndarray,
                      policy: np.ndarray, members: np.ndarray, k1: int, k2: int, *,
                      n_iter: int, m_steps: int, step_size: float, direction: str,
                      polish_steps: int = POLISH):
    """Two children of a cluster (reward ``theta``, members ``members``) fitted by a soft EM
    restricted to the members, from random responsibilities (``Dirichlet(1, 1)`` per member;
    ``k1`` and ``k2`` start on different children) and both children at ``theta``; then the
    members are hardened and each child gets ``polish_steps`` more steps on its own.

    Returns ``(thetas (2, d), policies (2, S, A), L (n, 2), to_b)`` with ``to_b``
    ``(len(members),)`` the members that go to the second child, or ``None`` when one child
    ends up empty."""
    n = prob.n
    R = rng.dirichlet([1.0, 1.0], size=members.size)
    R[members == k1], R[members == k2] = (1.0, 0.0), (0.0, 1.0)
    th = np.stack([theta, theta]).astype(np.float64)
    pol = np.stack([policy, policy])
    steps = [step_size, step_size]
    for _ in range(n_iter):
        for c in (0, 1):
            w = np.zeros(n)
            w[members] = R[:, c]
            th[c], pol[c], _o, steps[c], _a = prob.m_step(th[c], pol[c], w, n_steps=m_steps,
                                                          step_size=steps[c],
                                                          direction=direction)
        Lc = prob.log_likelihoods(pol)[members]
        with np.errstate(divide="ignore"):
            joint = Lc + np.log(R.mean(axis=0))[None, :]
        joint -= joint.max(axis=1, keepdims=True)
        R = np.exp(joint)
        R /= R.sum(axis=1, keepdims=True)
    to_b = R[:, 1] > R[:, 0]
    if to_b.all() or not to_b.any():
        return None
    for c, mask in ((0, ~to_b), (1, to_b)):
        w = np.zeros(n)
        w[members[mask]] = 1.0
        th[c], pol[c], _o, steps[c], _a = prob.m_step(th[c], pol[c], w, n_steps=polish_steps,
                                                      step_size=steps[c], direction=direction)
    return th, pol, prob.log_likelihoods(pol), to_b


def merge_clusters(prob: Any, thetas: np.ndarray, policies: np.ndarray, L: np.ndarray,
                   labels: np.ndarray, *, alpha: float, n_steps: int = 10,
                   step_size: float = 0.5, direction: str = "maxent",
                   protect: np.ndarray | None = None) -> MergeMove | None:
    """A merge move with refitting (the counterpart of :func:`split_cluster`).

    Every unprotected occupied cluster ``j``, smallest first, is tried against the cluster
    ``k`` that explains its members best in total: ``theta_k`` is refitted to the members of
    both (``n_steps`` line-searched ascent steps from ``theta_k``) and the merge is accepted as
    soon as it does not lower :func:`partition_score`. Unlike :func:`dissolve_clusters` the
    receiver is refitted, which is what a small cluster of a few over-fitted demonstrations
    needs to lose its advantage.

    Returns:
        ``None`` (no merge accepted) or a :class:`MergeMove`: ``removed`` (``j``), ``into``
        (``k``), ``theta`` ``(d,)``, ``policy`` ``(S, A)`` and ``L`` ``(n,)`` of the merged
        cluster, ``labels`` ``(n,)`` (``j``'s members relabelled ``k``) and ``gain``.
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
            return MergeMove(removed=int(j), into=k, theta=th, policy=pol, L=Lk,
                             labels=new_labels, gain=float(gain))
    return None


def reassign_demonstrations(prob: Any, thetas: np.ndarray, policies: np.ndarray,
                            L: np.ndarray, labels: np.ndarray, *, alpha: float,
                            m_steps: int = 3, step_size: float = 0.5,
                            direction: str = "maxent", margin: float = 25.0,
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Single-demonstration moves with refitting (a local search on :func:`partition_score`).

    A demonstration that sits in cluster ``j`` has helped fit ``theta_j``, so its in-sample
    ``log P(tau^i | theta_j)`` overstates how well ``j`` explains it, and Gibbs re-seating
    against the point estimates rarely moves it even when the partition without it scores
    higher (the driving tasks end with one or two demonstrations on the wrong side). For
    every demonstration ``i`` and every other cluster ``k`` that explains it within ``margin``
    nats of its own, the move ``i: j -> k`` is tried with both clusters refitted (``m_steps``
    line-searched steps from their current rewards) and kept when the score rises; demonstrations
    are visited in order of how much better the best other cluster explains them, and the
    sweep repeats until no move is accepted (at most ``n`` moves in all).

    Args:
        prob, thetas, policies, L, labels: as in :func:`split_cluster`; ``labels`` must have
            every cluster ``0..K-1`` occupied.

    Returns:
        ``(thetas, policies, L, labels, n_moves)`` (new arrays; no move empties a cluster:
        a demonstration alone in its cluster is not moved).
    """
    thetas, policies = np.array(thetas, copy=True), np.array(policies, copy=True)
    L, labels = np.array(L, copy=True), np.array(labels, copy=True)
    n, K = L.shape
    d = thetas.shape[1]
    lengths = prob.demos.lengths
    moves = 0
    if K < 2:
        return thetas, policies, L, labels, moves
    for c in range(K):              # converge the fits first, so that a move's refit gains
        w = (labels == c).astype(np.float64)   # only from the move
        thetas[c], policies[c] = prob.m_step(thetas[c], policies[c], w, n_steps=20,
                                             step_size=step_size, direction=direction)[:2]
    L = prob.log_likelihoods(policies)
    improved = True
    while improved and moves < n:
        improved = False
        current = partition_score(L, labels, d, alpha=alpha, lengths=lengths)
        own = L[np.arange(n), labels]
        other = np.where(np.arange(K)[None, :] == labels[:, None], -np.inf, L)
        slack = other.max(axis=1) - own
        for i in np.argsort(-slack, kind="stable"):
            if slack[i] < -margin:
                break
            j = int(labels[i])
            if np.count_nonzero(labels == j) < 2:
                continue
            for k in np.flatnonzero(L[i] - own[i] >= -margin):
                if k == j:
                    continue
                new_labels = labels.copy()
                new_labels[i] = k
                fits = {}
                for c in (j, int(k)):
                    w = (new_labels == c).astype(np.float64)
                    fits[c] = prob.m_step(thetas[c], policies[c], w, n_steps=m_steps,
                                          step_size=step_size, direction=direction)[:2]
                pol = np.stack([fits[j][1], fits[int(k)][1]])
                Lc = prob.log_likelihoods(pol)
                L_new = L.copy()
                L_new[:, j], L_new[:, k] = Lc[:, 0], Lc[:, 1]
                score = partition_score(L_new, new_labels, d, alpha=alpha, lengths=lengths)
                if score > current:
                    for c in (j, int(k)):
                        thetas[c], policies[c] = fits[c]
                    L, labels = L_new, new_labels
                    moves += 1
                    improved = True
                    break
            if improved:
                break
    return thetas, policies, L, labels, moves
