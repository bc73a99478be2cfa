"""Chapter 3, part 4: how often non-parametric BCIRL recovers the two driving styles on
fresh data sets, and for every miss whether the clustering's score or the likelihood of new
demonstrations prefers the partition found to the styles' (a search failure or the
score's)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ltlrl import irl
from ltlrl.envs import driving, highway
from ltlrl.experiments.chapter3.common import GAMMA, demonstration_likelihood
from ltlrl.experiments.chapter3.driving import FEATURE_SETS, _features

__all__ = ["styles_job", "styles_study"]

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
    from ltlrl.experiments.sweep import group_results, job_seeds, sweep

    configs = [{"task": t, "features": fs, "proposal": prop, "seed": s, "alpha": alpha,
                "n_per_style": n_per_style, "length": length,
                **({} if max_iter is None else {"max_iter": int(max_iter)}),
                **({} if split_proposals is None else
                   {"split_proposals": int(split_proposals)})}
               for t in ("driving", "highway") for fs in FEATURE_SETS
               for prop in ("split-merge", "prior") for s in job_seeds(seed, runs)]
    results = sweep(styles_job, configs, executor=executor, progress=progress,
                    desc="chapter 3 driving styles")
    table, failed = group_results(configs, results,
                                  lambda c: f"{c['task']}, {c['features']}, {c['proposal']}")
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

