"""Chapter 3, part 1: the 15 x 15 grid world with four state-independent experts
(:mod:`ltlrl.envs.experts`): Fig. 3.1, recovery rates of parametric and non-parametric BCIRL
over fresh data sets, the learned policies, and one MaxEnt IRL over all demonstrations."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ltlrl import irl
from ltlrl.envs import experts
from ltlrl.experiments.chapter3.common import GAMMA, demonstration_likelihood, visited_policy
from ltlrl.experiments.plots import plot_responsibilities, pyplot

__all__ = ["GRID_SPLIT_MERGE", "GRID_ALGORITHMS", "gridworld_job", "gridworld_study",
           "gridworld_maxent_baseline"]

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
        pol = visited_policy(res.policies[j], data.states[labels == j, :-1])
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


def _plot_recovery(summ: dict, path: Path, runs: dict[str, list[dict]]) -> Path:
    plt = pyplot()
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
    plt = pyplot()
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
    from ltlrl.experiments.sweep import group_results, job_seeds, sweep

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
    by, failed = group_results(configs, results, lambda c: c["algorithm"],
                               groups=GRID_ALGORITHMS)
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
        files.append(plot_responsibilities(
            resp, out / "fig3_1_responsibilities.png", order=cols, column_titles=titles,
            title="Non-parametric BCIRL, 15 x 15 grid: responsibilities vs. demonstration index"))
    if by["parametric"]:
        first = by["parametric"][0]
        files.append(plot_responsibilities(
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
    return {"policy": visited_policy(res.policy, data.states[:, :-1]).round(4).tolist(),
            "likelihood_maxent": demonstration_likelihood(mdp, res.policy, np.ones(1), demos),
            "likelihood_true_experts": demonstration_likelihood(mdp, truth, np.full(4, 0.25),
                                                                demos),
            "converged": bool(res.converged)}

