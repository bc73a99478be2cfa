"""Chapter 3, the entry point: :func:`reproduce_chapter3` runs the parts and writes
``chapter3.json``; :func:`summary_lines` reads a result."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from ltlrl.experiments.chapter3.driving import driving_study, highway_study
from ltlrl.experiments.chapter3.gridworld import (GRID_ALGORITHMS, gridworld_maxent_baseline,
                                                  gridworld_study)
from ltlrl.experiments.chapter3.styles import styles_study

__all__ = ["PARTS", "reproduce_chapter3", "summary_lines"]

#: The parts of :func:`reproduce_chapter3`.
PARTS = ("gridworld", "gridworld-maxent", "driving", "highway", "styles")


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
    from ltlrl.experiments.files import check_output_folder, jsonable, write_text_atomic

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
    result = jsonable(result)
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
