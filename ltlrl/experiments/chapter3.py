"""``ltlrl reproduce chapter3``: the experiments of thesis Sec. 3.7.

1. Grid world (15 x 15, four state-independent experts, :mod:`ltlrl.envs.experts`):
   Fig. 3.1 (responsibilities ``P(c_j | tau^i)`` against the demonstration index), and
   ``runs`` runs each of parametric BCIRL (``K = 4``, Algorithm 3) and non-parametric BCIRL
   (``alpha = 3``, Algorithm 4, as printed and with split-merge moves), every run on freshly
   generated data (the same data for the three), reporting how often each
   recovers the four behaviours (thesis: parametric about 25%, non-parametric always) and the
   learned policies with their spread over runs (thesis: ``[0.5, 0, 0, 0.5]`` with variance
   ``[0.05, 0, 0, 0.05]``).
2. Grid-world driving task (:mod:`ltlrl.envs.driving`, Fig. 3.2): 25 aggressive and 25
   evasive demonstrations, non-parametric BCIRL (Algorithm 4 as printed, and with the
   split-merge moves of :mod:`ltlrl.irl.proposals`, ``proposal="split-merge"``, which the
   headline numbers use) against one MaxEnt IRL over all of them,
   clusters found and their sizes, the demonstration likelihood of both, and the learned
   behaviours rolled out on new traffic.
3. Highway simulator (:mod:`ltlrl.envs.highway`, in place of Gazebo, Figs. 3.3-3.5): 25
   potential-field demonstrations of each style, discretised into 4.6 m x 4 m cells, then
   clustered (thesis: five clusters of 21, 19, 5, 4 and 1 demonstrations; likelihood 0.28
   for BCIRL against 0.09 for MaxEnt IRL).
4. Driving styles (``styles``): non-parametric BCIRL with both proposals on 10 fresh data sets
   of each driving task and feature set, how often the two styles are recovered, and for
   every miss whether the clustering's own score or the likelihood of new demonstrations
   prefers the partition found to the styles' (a search failure or the score's).

A run "recovers the four behaviours" when it ends with exactly four occupied clusters, the
adjusted Rand index of its assignment against the true experts is at least 0.9, and the
four clusters' average policies are closest to four *different* experts.

"Demonstration likelihood" is the per-step geometric mean of the demonstrated actions'
probabilities, ``exp(sum_i log p(tau^i) / sum_i T_i)``, with ``p(tau^i) = sum_j Psi_j
prod_t pi_j(a_t | s_t)`` for BCIRL (the mixture) and ``prod_t pi(a_t | s_t)`` for MaxEnt IRL
(the transition probabilities are the same for every model and left out). The thesis does
not define its figures of 0.28 and 0.09 precisely, so only the comparison carries over.

Everything is written to ``out``: ``chapter3.json`` and PNG figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlrl import irl
from ltlrl.envs import driving, experts, highway

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import MDPLike

__all__ = ["PARTS", "GRID_ALGORITHMS", "styles_job", "styles_study", "gridworld_job",
           "gridworld_study", "gridworld_maxent_baseline", "driving_study",
           "highway_study",
           "demonstration_likelihood", "reproduce_chapter3", "summary_lines"]

GAMMA = 0.9


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def demonstration_likelihood(mdp: MDPLike, policies: np.ndarray, weights: np.ndarray,
                             demos: list) -> float:
    """Per-step geometric-mean likelihood of the demonstrated actions under a mixture of
    policies ``(K, S, A)`` with weights ``(K,)`` (one policy: ``K = 1``)."""
    pols = np.asarray(policies, dtype=float)
    if pols.ndim == 2:
        pols = pols[None]
    w = np.asarray(weights, dtype=float).reshape(-1)
    L = irl.trajectory_log_likelihood(mdp, pols, demos, include_dynamics=False)
    L = np.asarray(L).reshape(len(demos), pols.shape[0])
    with np.errstate(divide="ignore"):
        mix = np.logaddexp.reduce(L + np.log(w)[None, :], axis=1)
    steps = sum(len(d) for d in demos)
    return float(np.exp(mix.sum() / steps))


def _visited_policy(policy: np.ndarray, states: np.ndarray) -> np.ndarray:
    """The policy averaged over the states the demonstrations visit (``(A,)``)."""
    return policy[states.ravel()].mean(axis=0)


# ----------------------------------------------------------------------------- grid world
#: The grid-world algorithm name of non-parametric BCIRL with ``proposal="split-merge"``.
GRID_SPLIT_MERGE = "nonparametric-split-merge"
#: The algorithms of the grid-world study.
GRID_ALGORITHMS = ("parametric", "nonparametric", GRID_SPLIT_MERGE)


def gridworld_job(config: dict) -> dict:
    """One run on fresh data (a :func:`~ltlrl.experiments.sweep` job; pure in ``config``).

    ``config``: ``algorithm`` (one of :data:`GRID_ALGORITHMS`), ``seed``, and
    optional ``alpha``, ``max_iter``, ``m_step``, ``proposal`` (non-parametric),
    ``split_proposals`` (split-merge; default the algorithm's own), ``n_per_expert``,
    ``length``.
    """
    seed = int(config["seed"])
    algorithm = config["algorithm"]
    rng = np.random.default_rng(seed)
    mdp = experts.grid_mdp()
    phi = experts.action_features(mdp.n_states)
    data = experts.generate_demonstrations(seed=rng,
                                           n_per_expert=int(config.get("n_per_expert", 25)),
                                           length=int(config.get("length", 30)))
    demos = [irl.Trajectory(s, a) for s, a in data.pairs()]
    t0 = time.perf_counter()
    kw = {}
    if "max_iter" in config:
        kw["max_iter"] = int(config["max_iter"])
    if "m_step" in config:
        kw["m_step"] = str(config["m_step"])
    if algorithm == "parametric":
        res = irl.bcirl(mdp, phi, demos, gamma=GAMMA, n_clusters=4, seed=rng, progress=False,
                        **kw)
    elif algorithm in ("nonparametric", GRID_SPLIT_MERGE):
        proposal = "split-merge" if algorithm == GRID_SPLIT_MERGE else \
            str(config.get("proposal", "prior"))
        if proposal == "split-merge" and "split_proposals" in config:
            kw["split_proposals"] = int(config["split_proposals"])
        res = irl.nonparametric_bcirl(mdp, phi, demos, gamma=GAMMA,
                                      alpha=float(config.get("alpha", 3.0)), seed=rng,
                                      proposal=proposal, progress=False, **kw)
    else:
        raise ValueError(f"Expected algorithm 'parametric', 'nonparametric' or "
                         f"'{GRID_SPLIT_MERGE}', got {algorithm!r}")
    seconds = time.perf_counter() - t0
    labels = np.asarray(res.labels)
    occupied = np.unique(labels)
    ari = float(irl.adjusted_rand_index(data.expert, labels))
    # each occupied cluster: its policy averaged over its demonstrations' states
    cluster_policy = {}
    match = {}
    for j in occupied:
        pol = _visited_policy(res.policies[j], data.states[labels == j, :-1])
        cluster_policy[int(j)] = pol
        match[int(j)] = int(np.argmin(np.abs(experts.EXPERT_POLICIES - pol[None]).sum(axis=1)))
    distinct = len(set(match.values())) == len(match)
    recovered = bool(occupied.size == 4 and ari >= 0.9 and distinct)
    learned = {str(match[j]): cluster_policy[j].tolist() for j in cluster_policy} \
        if recovered else {}
    return {
        "algorithm": algorithm,
        "seed": seed,
        "n_clusters": int(occupied.size),
        "sizes": sorted((int(np.sum(labels == j)) for j in occupied), reverse=True),
        "ari": ari,
        "recovered": recovered,
        "learned_policies": learned,
        "log_likelihood": float(res.log_likelihood),
        "iterations": len(res.history.get("log_likelihood", [])),
        "seconds": seconds,
        "responsibilities": np.asarray(res.responsibilities).round(4).tolist(),
        "cluster_expert": {str(j): m for j, m in match.items()},
        "true_expert": data.expert.tolist(),
    }


def _policy_summary(results: list[dict]) -> dict:
    out = {}
    for k in range(len(experts.EXPERT_POLICIES)):
        pols = np.array([r["learned_policies"][str(k)] for r in results
                         if r["recovered"] and str(k) in r["learned_policies"]])
        if pols.size:
            out[f"pi_{k + 1}"] = {"expert": experts.EXPERT_POLICIES[k].tolist(),
                                  "mean": pols.mean(axis=0).round(4).tolist(),
                                  "variance": pols.var(axis=0).round(5).tolist(),
                                  "std": pols.std(axis=0).round(4).tolist(),
                                  "runs": int(pols.shape[0])}
    return out


def _summary(results: list[dict]) -> dict:
    ok = [r for r in results if isinstance(r, dict)]
    if not ok:
        return {"runs": 0}
    n_clusters = np.array([r["n_clusters"] for r in ok])
    return {
        "runs": len(ok),
        "recovered": int(sum(r["recovered"] for r in ok)),
        "recovery_rate": float(np.mean([r["recovered"] for r in ok])),
        "n_clusters_histogram": {str(k): int(np.sum(n_clusters == k))
                                 for k in np.unique(n_clusters)},
        "ari_mean": float(np.mean([r["ari"] for r in ok])),
        "ari_min": float(np.min([r["ari"] for r in ok])),
        "seconds_mean": float(np.mean([r["seconds"] for r in ok])),
        "failure_partitions": sorted({tuple(r["sizes"]) for r in ok if not r["recovered"]}),
        "learned_policies": _policy_summary(ok),
    }


def _plot_responsibilities(resp: np.ndarray, path: Path, *, title: str,
                           order: list[int] | None = None,
                           column_titles: list[str] | None = None) -> Path:
    plt = _plt()
    resp = np.asarray(resp)
    K = resp.shape[1]
    order = list(range(K)) if order is None else order
    fig, axes = plt.subplots(1, K, figsize=(3.0 * K, 2.6), sharey=True, squeeze=False)
    idx = np.arange(1, resp.shape[0] + 1)
    for c, j in enumerate(order):
        ax = axes[0, c]
        ax.plot(idx, resp[:, j], ".", ms=4)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("demonstration i")
        ax.set_title(column_titles[c] if column_titles else f"cluster {c + 1}")
    axes[0, 0].set_ylabel(r"$P(c_j \mid \tau^i)$")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_recovery(summ: dict, path: Path, runs: dict[str, list[dict]]) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    runs = {name: res for name, res in runs.items() if res}
    width = 0.8 / max(len(runs), 1)
    for k, (name, res) in enumerate(runs.items()):
        nc = np.array([r["n_clusters"] for r in res])
        vals = np.arange(1, max(6, nc.max() + 1) + 1)
        axes[0].bar(vals + (k - (len(runs) - 1) / 2) * width, [np.sum(nc == v) for v in vals], width,
                    label=f"{name} ({summ[name]['recovery_rate']:.0%} recovered)")
        ari = np.array([r["ari"] for r in res])
        axes[1].hist(ari, bins=np.linspace(0, 1, 21), alpha=0.6, label=name)
    axes[0].set_xlabel("clusters found")
    axes[0].set_ylabel("runs")
    top = max(len(res) for res in runs.values()) if runs else 1
    axes[0].set_ylim(0, 1.45 * top)            # room for the legend above the bars
    axes[0].legend(fontsize=8, loc="upper left")
    axes[1].set_xlabel("adjusted Rand index vs. true experts")
    axes[1].legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_policies(pol_summary: dict, path: Path) -> Path:
    plt = _plt()
    names = ["right", "up", "left", "down"]
    fig, axes = plt.subplots(1, 4, figsize=(12, 2.8), sharey=True)
    for k in range(4):
        ax = axes[k]
        key = f"pi_{k + 1}"
        ax.bar(np.arange(4) - 0.2, experts.EXPERT_POLICIES[k], 0.4, label="expert", color="0.7")
        if key in pol_summary:
            m = np.array(pol_summary[key]["mean"])
            s = np.array(pol_summary[key]["std"])
            ax.bar(np.arange(4) + 0.2, m, 0.4, yerr=s, capsize=3, label="learned")
        ax.set_xticks(range(4), names)
        ax.set_title(rf"$\pi_{k + 1}$")
    axes[0].set_ylabel("probability")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def gridworld_study(out: Path, *, runs: int = 100, seed: int = 0, executor: Any = None,
                    progress: bool = True, alpha: float = 3.0,
                    max_iter: int | None = None, n_per_expert: int = 25,
                    length: int = 30, split_proposals: int | None = None) -> dict:
    """``runs`` runs of each algorithm on fresh data, Fig. 3.1, recovery rates, policies
    (``split_proposals``: of the split-merge runs, default the algorithm's own)."""
    from ltlrl.experiments.sweep import job_seeds, sweep

    seeds = job_seeds(seed, runs)
    configs = []
    for algorithm in GRID_ALGORITHMS:
        for s in seeds:
            c = {"algorithm": algorithm, "seed": s, "alpha": alpha,
                 "n_per_expert": n_per_expert, "length": length}
            if max_iter is not None:
                c["max_iter"] = max_iter
            if split_proposals is not None:
                c["split_proposals"] = int(split_proposals)
            configs.append(c)
    results = sweep(gridworld_job, configs, executor=executor, progress=progress,
                    desc="chapter 3 grid world")
    by: dict[str, list[dict]] = {name: [] for name in GRID_ALGORITHMS}
    failed = []
    for c, r in zip(configs, results):
        if isinstance(r, dict):
            by[c["algorithm"]].append(r)
        else:
            failed.append({"config": c, "error": str(getattr(r, "message", r))})
    summ = {name: _summary(res) for name, res in by.items()}
    files = []
    # Fig. 3.1 from the first non-parametric run, columns ordered by the expert they match
    if by["nonparametric"]:
        first = by["nonparametric"][0]
        resp = np.array(first["responsibilities"])
        cols = sorted(range(resp.shape[1]),
                      key=lambda j: first["cluster_expert"].get(str(j), 99))
        titles = [f"cluster {c + 1}" + (f" ($\\approx\\pi_{first['cluster_expert'][str(j)] + 1}$)"
                                        if str(j) in first["cluster_expert"] else "")
                  for c, j in enumerate(cols)]
        files.append(_plot_responsibilities(
            resp, out / "fig3_1_responsibilities.png", order=cols, column_titles=titles,
            title="Non-parametric BCIRL, 15 x 15 grid: responsibilities vs. demonstration index"))
    if by["parametric"]:
        first = by["parametric"][0]
        files.append(_plot_responsibilities(
            np.array(first["responsibilities"]), out / "gridworld_parametric_responsibilities.png",
            title="Parametric BCIRL (K = 4), same kind of data, first run"))
    if sum(bool(res) for res in by.values()) > 1:
        files.append(_plot_recovery(summ, out / "gridworld_recovery.png", by))
    files.append(_plot_policies(summ["nonparametric"].get("learned_policies", {}),
                                out / "gridworld_policies.png"))
    per_run = {name: [{k: v for k, v in r.items()
                       if k not in ("responsibilities", "true_expert")} for r in res]
               for name, res in by.items()}
    return {"summary": summ, "runs": per_run, "failed_jobs": failed,
            "figures": [str(f.name) for f in files],
            "setup": {"grid": "15 x 15", "slip": experts.SLIP, "gamma": GAMMA,
                      "demonstrations": "4 experts x 25, length 30, fresh data per run",
                      "alpha": alpha, "runs": runs, "seed": seed}}


def gridworld_maxent_baseline(*, seed: int = 0, progress: bool = True,
                              max_iter: int | None = None, n_per_expert: int = 25,
                              length: int = 30) -> dict:
    """One MaxEnt IRL over all 100 grid-world demonstrations (thesis: it learns the average
    policy ``[0.25, 0.25, 0.25, 0.25]``), with the per-step demonstration likelihood of it and
    of the true four-expert mixture."""
    rng = np.random.default_rng(seed)
    mdp = experts.grid_mdp()
    phi = experts.action_features(mdp.n_states)
    data = experts.generate_demonstrations(seed=rng, n_per_expert=n_per_expert, length=length)
    demos = [irl.Trajectory(s, a) for s, a in data.pairs()]
    res = irl.maxent_irl(mdp, phi, demos, gamma=GAMMA, seed=rng, progress=progress,
                         **({} if max_iter is None else {"max_iter": int(max_iter)}))
    truth = experts.expert_policy_table(mdp.n_states)
    return {"policy": _visited_policy(res.policy, data.states[:, :-1]).round(4).tolist(),
            "likelihood_maxent": demonstration_likelihood(mdp, res.policy, np.ones(1), demos),
            "likelihood_true_experts": demonstration_likelihood(mdp, truth, np.full(4, 0.25),
                                                                demos),
            "converged": bool(res.converged)}


# ----------------------------------------------------------------------------- driving
#: The feature sets compared on the driving tasks: the thesis's (situation x action indicators
#: plus the lateral position x) and the indicators alone.
FEATURE_SETS = ("indicators+x", "indicators")
#: Name of the non-parametric BCIRL variant with ``proposal="split-merge"``.
SPLIT_MERGE = "nonparametric BCIRL split-merge"
#: Restarts of parametric BCIRL on the driving tasks (the best log-likelihood is kept).
RESTARTS = 3


def _features(task: driving.DrivingTask, name: str) -> np.ndarray:
    return task.features if name == "indicators+x" else task.features[:, :, :-1]


def _describe(res, style, style_names, mdp, demos) -> dict:
    labels = np.asarray(res.labels)
    occupied = [int(j) for j in np.unique(labels)]
    occupied.sort(key=lambda j: -np.sum(labels == j))
    clusters = []
    for j in occupied:
        members = labels == j
        counts = {name: int(np.sum(members & (style == k))) for k, name in enumerate(style_names)}
        clusters.append({"cluster": j, "size": int(members.sum()), "styles": counts,
                         "majority": max(counts, key=counts.get),
                         "weight": float(res.weights[j])})
    return {"n_clusters": len(occupied), "sizes": [c["size"] for c in clusters],
            "clusters": clusters, "ari": float(irl.adjusted_rand_index(style, labels)),
            "likelihood": demonstration_likelihood(mdp, res.policies, res.weights, demos),
            "log_likelihood": float(res.log_likelihood)}


def _cluster_report(mdp, task, demos, style, style_names, *, alpha, seed, progress,
                    max_iter=None, split_proposals=None):
    """Non-parametric BCIRL, parametric BCIRL (K = number of styles) and one MaxEnt IRL, on
    each feature set. The variant reported as "best" is the BCIRL run with the highest
    log-likelihood (an unsupervised choice: the true styles are not used)."""
    rng = np.random.default_rng(seed)
    cap = {} if max_iter is None else {"max_iter": int(max_iter)}
    splits = {} if split_proposals is None else {"split_proposals": int(split_proposals)}
    variants: dict[str, dict] = {}
    fitted: dict[str, Any] = {}
    for fs in FEATURE_SETS:
        phi = _features(task, fs)
        t0 = time.perf_counter()
        res = irl.nonparametric_bcirl(mdp, phi, demos, gamma=GAMMA, alpha=alpha, seed=rng,
                                      progress=progress, **cap)
        rep = _describe(res, style, style_names, mdp, demos)
        rep["seconds"] = time.perf_counter() - t0
        variants[f"nonparametric BCIRL, {fs}"] = rep
        fitted[f"nonparametric BCIRL, {fs}"] = res
        # the same with split-merge moves (ltlrl.irl.proposals): Algorithm 4's prior draw of
        # the new cluster rarely opens one with 42-43 features
        t0 = time.perf_counter()
        res = irl.nonparametric_bcirl(mdp, phi, demos, gamma=GAMMA, alpha=alpha, seed=rng,
                                      progress=progress, proposal="split-merge", **cap,
                                      **splits)
        rep = _describe(res, style, style_names, mdp, demos)
        rep["seconds"] = time.perf_counter() - t0
        variants[f"{SPLIT_MERGE}, {fs}"] = rep
        fitted[f"{SPLIT_MERGE}, {fs}"] = res
        t0 = time.perf_counter()
        # EM has local optima: the best of RESTARTS runs by log-likelihood (unsupervised)
        runs = [irl.bcirl(mdp, phi, demos, gamma=GAMMA, n_clusters=len(style_names), seed=rng,
                          progress=progress, max_iter=cap.get("max_iter", 60))
                for _ in range(RESTARTS)]
        res = max(runs, key=lambda r: r.log_likelihood)
        rep = _describe(res, style, style_names, mdp, demos)
        rep["seconds"] = time.perf_counter() - t0
        rep["restart_log_likelihoods"] = [float(r.log_likelihood) for r in runs]
        rep["restart_ari"] = [float(irl.adjusted_rand_index(style, r.labels)) for r in runs]
        variants[f"parametric BCIRL K={len(style_names)}, {fs}"] = rep
        fitted[f"parametric BCIRL K={len(style_names)}, {fs}"] = res
        t0 = time.perf_counter()
        single = irl.maxent_irl(mdp, phi, demos, gamma=GAMMA, seed=rng, progress=progress,
                                max_iter=cap.get("max_iter", 300))
        variants[f"MaxEnt IRL, {fs}"] = {
            "n_clusters": 1, "sizes": [len(demos)],
            "likelihood": demonstration_likelihood(mdp, single.policy, np.ones(1), demos),
            "log_likelihood": float(single.log_likelihood),
            "seconds": time.perf_counter() - t0}
        fitted[f"MaxEnt IRL, {fs}"] = single
        # reference (uses the true styles, so not a clustering): one MaxEnt IRL per style.
        # It shows whether the features can tell the styles apart at all.
        t0 = time.perf_counter()
        per_style = [irl.maxent_irl(mdp, phi, [d for d, s in zip(demos, style) if s == k],
                                    gamma=GAMMA, seed=rng, progress=progress,
                                    max_iter=cap.get("max_iter", 300))
                     for k in range(len(style_names))]
        pols = np.stack([f.policy for f in per_style])
        w = np.array([np.mean(style == k) for k in range(len(style_names))])
        Lk = np.asarray(irl.trajectory_log_likelihood(mdp, pols, demos, include_dynamics=False))
        variants[f"reference: MaxEnt IRL per true style, {fs}"] = {
            "n_clusters": len(style_names),
            "sizes": [int(np.sum(style == k)) for k in range(len(style_names))],
            "likelihood": demonstration_likelihood(mdp, pols, w, demos),
            "log_likelihood": float(sum(f.log_likelihood for f in per_style)),
            "classification_accuracy": float(np.mean(np.argmax(Lk, axis=1) == style)),
            "seconds": time.perf_counter() - t0}
    best = max((k for k in variants if "BCIRL" in k), key=lambda k: variants[k]["log_likelihood"])
    thesis_np = f"{SPLIT_MERGE}, {FEATURE_SETS[0]}"
    thesis_me = f"MaxEnt IRL, {FEATURE_SETS[0]}"
    report = {
        "variants": variants,
        "best_bcirl": best,
        # the thesis's comparison: non-parametric BCIRL (with split-merge moves) against one
        # MaxEnt IRL, on its features; Algorithm 4 as printed is variant "nonparametric BCIRL"
        "nonparametric_variant": thesis_np,
        "n_clusters": variants[thesis_np]["n_clusters"],
        "sizes": variants[thesis_np]["sizes"],
        "ari": variants[thesis_np]["ari"],
        "likelihood_bcirl": variants[thesis_np]["likelihood"],
        "likelihood_maxent": variants[thesis_me]["likelihood"],
        "best": {"variant": best, "n_clusters": variants[best]["n_clusters"],
                 "sizes": variants[best]["sizes"], "ari": variants[best]["ari"],
                 "likelihood": variants[best]["likelihood"]},
    }
    return report, fitted[best], variants[best], fitted[thesis_me]


def driving_study(out: Path, *, seed: int = 0, alpha: float = 3.0, progress: bool = True,
                  n_per_style: int = 25, length: int = 30, test_rollouts: int = 50,
                  max_iter: int | None = None, split_proposals: int | None = None) -> dict:
    """The grid-world driving task: clustering, likelihoods, behaviours on new traffic
    (``split_proposals``: of the split-merge clusterings, default the algorithm's own)."""
    rng = np.random.default_rng(seed)
    task = driving.driving_task()
    rolls, style = driving.generate_driving_demonstrations(task, n_per_style=n_per_style,
                                                           length=length, seed=rng)
    demos = [irl.Trajectory(r.states, r.actions) for r in rolls]
    names = ("aggressive", "evasive")
    report, res, best, single = _cluster_report(task.mdp, task, demos, style, names,
                                                alpha=alpha, seed=rng, progress=progress,
                                                max_iter=max_iter,
                                                split_proposals=split_proposals)
    # roll out on new traffic: the experts, the best clustering's policies, the single MaxEnt
    traffic = [int(x) for x in rng.integers(0, 2**31, size=test_rollouts)]
    experts_pol = {"aggressive": driving.aggressive_policy(task),
                   "evasive": driving.evasive_policy(task)}
    behaviour = {}
    for name, pol in experts_pol.items():
        behaviour[f"expert {name}"] = driving.behaviour_statistics(
            task, [driving.simulate(task, pol, steps=length, seed=s) for s in traffic])
    learned = {}
    for c in best["clusters"]:
        if c["size"] < 3:
            continue
        key = f"cluster {c['cluster']} ({c['majority']}, {c['size']} demos)"
        pol = res.policies[c["cluster"]]
        learned.setdefault(c["majority"], pol)
        behaviour[key] = driving.behaviour_statistics(
            task, [driving.simulate(task, pol, steps=length, seed=s) for s in traffic])
    behaviour["maxent (all demonstrations)"] = driving.behaviour_statistics(
        task, [driving.simulate(task, single.policy, steps=length, seed=s) for s in traffic])
    report["behaviour_on_new_traffic"] = {"clustering": report["best_bcirl"], **behaviour}
    # Fig. 3.2: demonstration and learned behaviour of each style on new traffic
    plt = _plt()
    fig, axes = plt.subplots(4, 1, figsize=(11, 9))
    show = traffic[0]
    panels = [(rolls[0], "(a) aggressive driver, a demonstration"),
              (driving.simulate(task, learned.get("aggressive", single.policy), steps=length,
                                seed=show), "(b) aggressive driver, learned behaviour, new traffic"),
              (rolls[n_per_style], "(c) evasive driver, a demonstration"),
              (driving.simulate(task, learned.get("evasive", single.policy), steps=length,
                                seed=show), "(d) evasive driver, learned behaviour, new traffic")]
    for ax, (r, title) in zip(axes, panels):
        driving.plot_rollout(task, r, ax, title=title)
    fig.suptitle(f"Grid driving ({report['best_bcirl']})")
    fig.tight_layout()
    fig.savefig(out / "fig3_2_driving.png", dpi=100)
    plt.close(fig)
    _plot_responsibilities(np.asarray(res.responsibilities), out / "driving_responsibilities.png",
                           title=f"Grid driving, {report['best_bcirl']}: responsibilities "
                                 f"(1-{n_per_style} aggressive, {n_per_style + 1}-{2 * n_per_style} evasive)")
    report["figures"] = ["fig3_2_driving.png", "driving_responsibilities.png"]
    report["setup"] = {"lanes": task.n_lanes, "states": task.mdp.n_states,
                       "features": int(task.features.shape[-1]), "gamma": GAMMA,
                       "demonstrations": f"{n_per_style} aggressive + {n_per_style} evasive, "
                                         f"length {length}", "alpha": alpha, "seed": seed}
    return report


def highway_study(out: Path, *, seed: int = 0, alpha: float = 3.0, progress: bool = True,
                  n_per_style: int = 25, max_iter: int | None = None,
                  split_proposals: int | None = None) -> dict:
    """The continuous highway simulator: potential-field demonstrations, discretised, then
    clustered (``split_proposals`` as in :func:`driving_study`)."""
    rng = np.random.default_rng(seed)
    task = highway.highway_task()
    rolls, discs, style = highway.generate_highway_demonstrations(task, n_per_style=n_per_style,
                                                                  seed=rng)
    demos = [irl.Trajectory(d.states, d.actions) for d in discs]
    names = ("aggressive", "evasive")
    report, res, _, _ = _cluster_report(task.mdp, task, demos, style, names, alpha=alpha,
                                        seed=rng, progress=progress, max_iter=max_iter,
                                        split_proposals=split_proposals)
    steps = sum(len(d.actions) for d in discs)
    report["discretisation_corrections"] = float(sum(d.corrections for d in discs) / steps)
    plt = _plt()
    fig, axes = plt.subplots(4, 1, figsize=(11, 9))
    for ax, (k, title) in zip(axes, [(0, "aggressive (potential field), demonstration 1"),
                                     (1, "aggressive, demonstration 2"),
                                     (n_per_style, "evasive (potential field), demonstration 1"),
                                     (n_per_style + 1, "evasive, demonstration 2")]):
        highway.plot_highway(rolls[k], ax, title=title)
    fig.tight_layout()
    fig.savefig(out / "fig3_4_3_5_highway.png", dpi=100)
    plt.close(fig)
    _plot_responsibilities(np.asarray(res.responsibilities), out / "highway_responsibilities.png",
                           title=f"Highway, {report['best_bcirl']}: responsibilities "
                                 f"(1-{n_per_style} aggressive, {n_per_style + 1}-{2 * n_per_style} evasive)")
    report["figures"] = ["fig3_4_3_5_highway.png", "highway_responsibilities.png"]
    report["setup"] = {"cells": "4.6 m x 4 m", "states": task.mdp.n_states, "gamma": GAMMA,
                       "demonstrations": f"{n_per_style} aggressive + {n_per_style} evasive",
                       "alpha": alpha, "seed": seed}
    return report


def styles_job(config: dict) -> dict:
    """One clustering of fresh driving demonstrations (a sweep job; pure in ``config``).

    ``config``: ``task`` (``"driving"`` or ``"highway"``), ``seed`` (data and clustering),
    ``features`` (one of :data:`FEATURE_SETS`), optional ``alpha``, ``proposal``
    (default ``"split-merge"``), ``n_per_style``, ``length`` (grid driving only),
    ``max_iter`` (sweeps of the clustering and steps of the MaxEnt IRL baseline, default
    the clustering's own and 300, as in the driving studies), ``split_proposals``
    (split-merge only; default the clustering's own).
    Returns the clusters found, their ARI against the true styles, and the per-step
    demonstration likelihood of the clustering and of one MaxEnt IRL.
    """
    rng = np.random.default_rng(int(config["seed"]))
    if config["task"] == "driving":
        task = driving.driving_task()
    elif config["task"] == "highway":
        task = highway.highway_task()
    else:
        raise ValueError(f"Expected task 'driving' or 'highway', got {config['task']!r}")
    demos, style = _style_demonstrations(config, task, int(config.get("n_per_style", 25)), rng)
    phi = _features(task, str(config["features"]))
    cap = {"max_iter": int(config["max_iter"])} if "max_iter" in config else {}
    proposal = str(config.get("proposal", "split-merge"))
    splits = {"split_proposals": int(config["split_proposals"])} \
        if "split_proposals" in config and proposal == "split-merge" else {}
    t0 = time.perf_counter()
    res = irl.nonparametric_bcirl(task.mdp, phi, demos, gamma=GAMMA,
                                  alpha=float(config.get("alpha", 3.0)), seed=rng,
                                  proposal=proposal, progress=False, **cap, **splits)
    seconds = time.perf_counter() - t0
    single = irl.maxent_irl(task.mdp, phi, demos, gamma=GAMMA, seed=rng, progress=False,
                            **({"max_iter": 300} if not cap else cap))
    labels = np.asarray(res.labels)
    occupied = np.unique(labels)
    ari = float(irl.adjusted_rand_index(style, labels))
    diagnosis = _partition_diagnosis(task, phi, demos, labels, style,
                                     held_out=_held_out(config, task),
                                     alpha=float(config.get("alpha", 3.0)),
                                     n_steps=int(config.get("max_iter", 40)))
    # purity: the share of demonstrations in a cluster whose majority is their own style
    purity = float(sum(np.bincount(style[labels == j]).max() for j in occupied)
                   / labels.size)
    return {"task": config["task"], "features": config["features"],
            "proposal": str(config.get("proposal", "split-merge")), "seed": int(config["seed"]),
            "n_clusters": int(occupied.size),
            "sizes": sorted((int(np.sum(labels == j)) for j in occupied), reverse=True),
            "ari": ari, "purity": purity,
            "recovered": bool(occupied.size == 2 and ari >= 0.9),
            "likelihood_bcirl": demonstration_likelihood(task.mdp, res.policies, res.weights,
                                                         demos),
            "likelihood_maxent": demonstration_likelihood(task.mdp, single.policy, np.ones(1),
                                                          demos),
            "seconds": seconds, "diagnosis": diagnosis}


def _style_demonstrations(config: dict, task: Any, n_per_style: int,
                          rng: np.random.Generator) -> tuple[list, np.ndarray]:
    """``n_per_style`` demonstrations of each style of ``config["task"]`` (grid driving of
    ``config["length"]`` steps, or discretised highway drives) and their true styles."""
    if config["task"] == "driving":
        rolls, style = driving.generate_driving_demonstrations(
            task, n_per_style=n_per_style, length=int(config.get("length", 30)), seed=rng)
        return [irl.Trajectory(r.states, r.actions) for r in rolls], np.asarray(style)
    _rolls, discs, style = highway.generate_highway_demonstrations(
        task, n_per_style=n_per_style, seed=rng)
    return [irl.Trajectory(d.states, d.actions) for d in discs], np.asarray(style)


def _held_out(config: dict, task: Any) -> list:
    """Fresh demonstrations of both styles (twice as many as the job's: 50 each by default)
    from a stream independent of the job's."""
    rng = np.random.default_rng([int(config["seed"]), 1])
    return _style_demonstrations(config, task, 2 * int(config.get("n_per_style", 25)), rng)[0]


def _partition_diagnosis(task: Any, phi: np.ndarray, demos: list, labels: np.ndarray,
                         style: np.ndarray, *, held_out: list, alpha: float,
                         n_steps: int = 40) -> dict:
    """Is a partition the search ended in worse than the true styles' partition by the
    clustering's own score, and by the likelihood of new demonstrations?

    Both partitions are refitted the same way (``n_steps`` scaled M-steps per cluster from zero); the
    score is :func:`~ltlrl.irl.proposals.partition_score` (CRP prior + log-likelihood - AICc),
    the held-out value the mixture log-likelihood ``sum log sum_j Psi_j P(tau|theta_j)`` of
    ``held_out`` demonstrations. A run whose partition scores higher than the truth in-sample
    but lower held-out shows the limit of the score, not of the search.
    """
    from scipy.special import logsumexp

    from ltlrl.irl.maxent import IRLProblem
    from ltlrl.irl.proposals import partition_score

    prob = IRLProblem(task.mdp, phi, demos, gamma=GAMMA)
    test = IRLProblem(task.mdp, phi, held_out, gamma=GAMMA)
    out = {}
    for name, lab in (("found", labels), ("styles", style)):
        occ, lab = np.unique(lab, return_inverse=True)
        pols = []
        for k in range(occ.size):
            w = (lab == k).astype(np.float64)
            theta = np.zeros(prob.dim)
            pols.append(prob.m_step(theta, prob.policy(theta), w, n_steps=n_steps,
                                    step_size=0.5, direction="scaled")[1])
        pols = np.stack(pols)
        psi = np.bincount(lab) / lab.size
        out[f"score_{name}"] = partition_score(prob.log_likelihoods(pols), lab, prob.dim,
                                               alpha=alpha, lengths=prob.demos.lengths)
        out[f"held_out_{name}"] = float(logsumexp(test.log_likelihoods(pols) + np.log(psi),
                                                  axis=1).sum())
    return out


def styles_study(*, runs: int = 10, seed: int = 0, executor: Any = None,
                 progress: bool = True, alpha: float = 3.0, n_per_style: int = 25,
                 length: int = 30, max_iter: int | None = None,
                 split_proposals: int | None = None) -> dict:
    """Non-parametric BCIRL, with split-merge moves and as printed (``proposal="prior"``), on
    ``runs`` fresh data sets of each driving task and feature set: how often the two styles
    are recovered (exactly two clusters, ARI >= 0.9). The two proposals see the same data.
    ``split_proposals``: per split move (default the clustering's own)."""
    from ltlrl.experiments.sweep import job_seeds, sweep

    configs = [{"task": t, "features": fs, "proposal": prop, "seed": s, "alpha": alpha,
                "n_per_style": n_per_style, "length": length,
                **({} if max_iter is None else {"max_iter": int(max_iter)}),
                **({} if split_proposals is None else
                   {"split_proposals": int(split_proposals)})}
               for t in ("driving", "highway") for fs in FEATURE_SETS
               for prop in ("split-merge", "prior") for s in job_seeds(seed, runs)]
    results = sweep(styles_job, configs, executor=executor, progress=progress,
                    desc="chapter 3 driving styles")
    table: dict[str, dict] = {}
    failed = []
    for c, r in zip(configs, results):
        if not isinstance(r, dict):
            failed.append({"config": c, "error": str(getattr(r, "message", r))})
            continue
        table.setdefault(f"{c['task']}, {c['features']}, {c['proposal']}", []).append(r)
    summary = {}
    for key, rs in table.items():
        nc = np.array([r["n_clusters"] for r in rs])
        summary[key] = {
            "runs": len(rs), "recovered": int(sum(r["recovered"] for r in rs)),
            "n_clusters_histogram": {str(k): int(np.sum(nc == k)) for k in np.unique(nc)},
            "ari_mean": float(np.mean([r["ari"] for r in rs])),
            "ari_min": float(np.min([r["ari"] for r in rs])),
            "purity_mean": float(np.mean([r["purity"] for r in rs])),
            "likelihood_bcirl_mean": float(np.mean([r["likelihood_bcirl"] for r in rs])),
            "likelihood_maxent_mean": float(np.mean([r["likelihood_maxent"] for r in rs])),
            "seconds_mean": float(np.mean([r["seconds"] for r in rs])),
            "partitions_not_recovered": [r["sizes"] for r in rs if not r["recovered"]],
            # of the runs that did not recover the styles: how many ended in a partition that
            # the score ranks at least as high as the styles' (then the search is not what
            # failed), and how many of those predict new demonstrations worse than the styles
            "not_recovered_scoring_at_least_the_styles": int(sum(
                (not r["recovered"]) and d["score_found"] >= d["score_styles"]
                for r in rs for d in [r["diagnosis"]])),
            "not_recovered_predicting_new_demos_better": int(sum(
                (not r["recovered"]) and d["held_out_found"] > d["held_out_styles"]
                for r in rs for d in [r["diagnosis"]]))}
    return {"summary": summary, "runs": table, "failed_jobs": failed,
            "setup": {"method": f"non-parametric BCIRL (split-merge and prior), alpha {alpha}",
                      "demonstrations": f"{n_per_style} aggressive + {n_per_style} evasive per "
                                        f"run, fresh data (job_seeds({seed}, {runs}))"}}


# ----------------------------------------------------------------------------- entry point
#: The parts of :func:`reproduce_chapter3`.
PARTS = ("gridworld", "gridworld-maxent", "driving", "highway", "styles")

def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    return x


def reproduce_chapter3(out: str | Path = "results/chapter3", *, runs: int = 100, seed: int = 0,
                       executor: Any = None, progress: bool = True, alpha: float = 3.0,
                       parts: tuple[str, ...] = PARTS, style_runs: int | None = None,
                       max_iter: int | None = None, small: bool = False,
                       merge: bool = False, split_proposals: int | None = None) -> dict:
    """Run the chapter-3 experiments and write ``out/chapter3.json`` and the figures.

    Args:
        out: output folder (created).
        runs: runs of each algorithm on the grid world (thesis: 100).
        seed: master seed (every run derives its own, so results do not depend on where the
            runs execute).
        executor: where the grid-world runs go (see :func:`ltlrl.experiments.sweep`).
        progress: progress bars.
        alpha: the CRP concentration (thesis: 3).
        parts: any of :data:`PARTS`: ``"gridworld"``, ``"gridworld-maxent"`` (one MaxEnt IRL
            over the grid-world data), ``"driving"``, ``"highway"``, ``"styles"`` (the
            split-merge clustering on ``style_runs`` fresh data sets of each driving task).
        style_runs: data sets per driving task and feature set of the ``"styles"`` part
            (default 10; 1 with ``small``).
        max_iter: cap on EM iterations / sweeps / gradient steps of every algorithm run
            (default: the algorithms' own).
        small: tiny data sets (smoke tests): 5 demonstrations per expert or style, length
            15.
        merge: keep the parts of an existing ``out/chapter3.json`` that are not re-run.
        split_proposals: restricted EMs tried per split move of every split-merge
            clustering (default: the clustering's own, 4; smoke tests use 1).

    Returns:
        The dictionary written to ``chapter3.json``.
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"Expected a positive number of runs, got {runs!r}")
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise ValueError(f"Expected parts among {', '.join(PARTS)}, got {sorted(unknown)}")
    from ltlrl.experiments.files import check_output_folder, write_text_atomic

    out = check_output_folder(out)  # before any work
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    result: dict[str, Any] = {"thesis": {
        "gridworld": "parametric BCIRL recovers the four behaviours in about 25% of 100 runs, "
                     "non-parametric BCIRL always; learned policy [0.5, 0, 0, 0.5] with "
                     "variance [0.05, 0, 0, 0.05]; MaxEnt IRL learns [0.25]*4",
        "highway": "five clusters of 21, 19, 5, 4, 1 demonstrations; likelihood 0.28 "
                   "(BCIRL) against 0.09 (MaxEnt IRL)"}}
    if "gridworld" in parts:
        result["gridworld"] = gridworld_study(out, runs=int(runs), seed=seed, executor=executor,
                                              progress=progress, alpha=alpha, max_iter=max_iter,
                                              split_proposals=split_proposals,
                                              **({"n_per_expert": 5, "length": 15} if small
                                                 else {}))
    if "gridworld-maxent" in parts:
        result["gridworld_maxent"] = gridworld_maxent_baseline(
            seed=seed, progress=progress, max_iter=max_iter,
            **({"n_per_expert": 5, "length": 15} if small else {}))
    if "driving" in parts:
        result["driving"] = driving_study(out, seed=seed, alpha=alpha, progress=progress,
                                          max_iter=max_iter, split_proposals=split_proposals,
                                          **({"n_per_style": 5, "length": 15,
                                              "test_rollouts": 3} if small else {}))
    if "highway" in parts:
        result["highway"] = highway_study(out, seed=seed, alpha=alpha, progress=progress,
                                          max_iter=max_iter, split_proposals=split_proposals,
                                          **({"n_per_style": 5} if small else {}))
    if "styles" in parts:
        if style_runs is None:
            style_runs = 1 if small else 10
        result["styles"] = styles_study(runs=int(style_runs), seed=seed, executor=executor,
                                        progress=progress, alpha=alpha, max_iter=max_iter,
                                        split_proposals=split_proposals,
                                        **({"n_per_style": 5, "length": 15} if small else {}))
    result["seconds"] = time.perf_counter() - t0
    try:
        from importlib.metadata import version

        result["ltlrl_version"] = version("ltlrl")
    except Exception:  # pragma: no cover - not installed
        result["ltlrl_version"] = None
    result = _jsonable(result)
    path = out / "chapter3.json"
    if merge and path.is_file():
        old = json.loads(path.read_text(encoding="utf-8"))
        old.update({k: v for k, v in result.items() if k != "seconds"})
        old["seconds"] = {**(old.get("seconds") if isinstance(old.get("seconds"), dict)
                             else {"earlier": old.get("seconds")}),
                          "+".join(parts): result["seconds"]}
        result = old
    write_text_atomic(out / "chapter3.json", json.dumps(result, indent=1))
    return result


def summary_lines(result: dict) -> list[str]:
    """A few human-readable lines about a :func:`reproduce_chapter3` result."""
    lines = []
    g = result.get("gridworld")
    if g:
        for name in GRID_ALGORITHMS:
            s = g["summary"].get(name, {})
            if s.get("runs"):
                lines.append(f"grid world, {name} BCIRL: recovered the four behaviours in "
                             f"{s['recovered']}/{s['runs']} runs ({s['recovery_rate']:.0%}), "
                             f"mean ARI {s['ari_mean']:.3f}, clusters {s['n_clusters_histogram']}")
    m = result.get("gridworld_maxent")
    if m:
        lines.append(f"grid world, one MaxEnt IRL: policy {m['policy']} (likelihood "
                     f"{m['likelihood_maxent']:.3f}; true experts {m['likelihood_true_experts']:.3f})")
    for part in ("driving", "highway"):
        d = result.get(part)
        if d:
            lines.append(f"{part}: non-parametric BCIRL, split-merge (thesis features) "
                         f"{d['n_clusters']} "
                         f"clusters of sizes {d['sizes']} (ARI {d['ari']:.3f}), likelihood "
                         f"{d['likelihood_bcirl']:.3f} vs MaxEnt {d['likelihood_maxent']:.3f}; "
                         f"best BCIRL: {d['best']['variant']}, sizes {d['best']['sizes']}, ARI "
                         f"{d['best']['ari']:.3f}, likelihood {d['best']['likelihood']:.3f}")
    st = result.get("styles")
    if st:
        for key, v in st["summary"].items():
            lines.append(f"{key}: recovered the two styles in {v['recovered']}/"
                         f"{v['runs']} fresh data sets (mean ARI {v['ari_mean']:.2f}, clusters "
                         f"{v['n_clusters_histogram']}), likelihood "
                         f"{v['likelihood_bcirl_mean']:.3f} vs MaxEnt "
                         f"{v['likelihood_maxent_mean']:.3f}")
    return lines
