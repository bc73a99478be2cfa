"""Chapter 3, parts 2 and 3: the grid-world driving task (:mod:`ltlrl.envs.driving`, Fig.
3.2) and the highway simulator (:mod:`ltlrl.envs.highway`, Figs. 3.3-3.5): non-parametric
BCIRL (as printed and with split-merge moves), parametric BCIRL and MaxEnt IRL on each
feature set, the clusters found, likelihoods, and the learned behaviours on new traffic."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ltlrl import irl
from ltlrl.envs import driving, highway
from ltlrl.experiments.chapter3.common import GAMMA, demonstration_likelihood
from ltlrl.experiments.plots import plot_responsibilities, pyplot

__all__ = ["FEATURE_SETS", "SPLIT_MERGE", "RESTARTS", "driving_study", "highway_study"]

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


def _save_figures(fig: Any, path: Path, res: Any, resp_path: Path, what: str,
                  n_per_style: int) -> list[str]:
    """Save (and close) a study's figure ``fig`` to ``path``, and plot the responsibilities
    of its clustering ``res`` of ``n_per_style`` aggressive then as many evasive
    demonstrations to ``resp_path``; returns both file names."""
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    pyplot().close(fig)
    plot_responsibilities(np.asarray(res.responsibilities), resp_path,
                          title=f"{what}: responsibilities (1-{n_per_style} aggressive, "
                                f"{n_per_style + 1}-{2 * n_per_style} evasive)")
    return [path.name, resp_path.name]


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
    plt = pyplot()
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
    report["figures"] = _save_figures(fig, out / "fig3_2_driving.png", res,
                                      out / "driving_responsibilities.png",
                                      f"Grid driving, {report['best_bcirl']}", n_per_style)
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
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(11, 9))
    for ax, (k, title) in zip(axes, [(0, "aggressive (potential field), demonstration 1"),
                                     (1, "aggressive, demonstration 2"),
                                     (n_per_style, "evasive (potential field), demonstration 1"),
                                     (n_per_style + 1, "evasive, demonstration 2")]):
        highway.plot_highway(rolls[k], ax, title=title)
    report["figures"] = _save_figures(fig, out / "fig3_4_3_5_highway.png", res,
                                      out / "highway_responsibilities.png",
                                      f"Highway, {report['best_bcirl']}", n_per_style)
    report["setup"] = {"cells": "4.6 m x 4 m", "states": task.mdp.n_states, "gamma": GAMMA,
                       "demonstrations": f"{n_per_style} aggressive + {n_per_style} evasive",
                       "alpha": alpha, "seed": seed}
    return report

