"""Reproduction of thesis chapter 4 (Sec. 4.5): shaped vs unshaped actor-critic.

:func:`reproduce_chapter4` runs the comparison of :mod:`ltlrl.experiments.comparison` on the
chapter-4 world and task ``(F(r1 & F r3) | F(r2 & F r3)) & G !o``, read with finite semantics
(LTLf: the episode ends with +10 when its trace satisfies the task), in two reward settings:

- ``penalty``: the thesis's setting, obstacles may be crossed at a reward of -5 (the product is
  composed with ``violation="stay"``);
- ``terminate``: entering an obstacle ends the episode without reward (``violation="sink"``),
  the default of ``ltlrl compare``.

Each setting trains the variants ``shaped`` (Eq. 4.33 critic initialisation), ``unshaped``
(zero critic) and ``product`` (the product-graph critic) ``runs`` times. Written under
``out_dir``:

- ``penalty/`` and ``terminate/``: ``results.json`` (the schema of ``ltlrl compare``), ``details.json``,
  ``learning_curves.png`` of each setting;
- ``fig4_3_mean_reward.png``: mean reward per iteration, mean and 10-90% band over the runs,
  both settings (thesis Fig. 4.3);
- ``fig4_4_task1_values.png`` / ``fig4_5_task2_values.png``: initial (Eq. 4.33) and learned
  (mean final critic of the ``shaped`` runs) values of Task 1 (the automaton state before
  ``r1``/``r2``) and Task 2 (after it) as heat maps, thesis setting (Figs. 4.4 and 4.5); the
  same for the terminating setting with the suffix ``_terminate``;
- ``chapter4.json``: every number (Pmax, final success probability of every run, how many runs
  reach 90% of Pmax, first successes, the initial TD errors of both critics on the steps where
  the automaton makes progress).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ltlrl.experiments.files import atomic_path, check_output_folder, write_text_atomic
from ltlrl.experiments.comparison import (AC_HYPERPARAMETERS, DEFAULT_ITERATIONS, product_critic,
                                          run_comparison, thesis_critic)

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import ProductMDP

__all__ = ["SETTINGS", "CHAPTER4_VARIANTS", "Chapter4Result", "reproduce_chapter4",
           "progress_td_errors"]

#: The two reward settings: name -> (violation, penalty).
SETTINGS = {"penalty": ("penalty", -5.0), "terminate": ("terminate", 0.0)}
CHAPTER4_VARIANTS = ("shaped", "unshaped", "product")


@dataclass(frozen=True)
class Chapter4Result:
    """What :func:`reproduce_chapter4` produced: the numbers (``data``, as in
    ``chapter4.json``), the written files, the per-setting comparison runs."""

    out: Path
    data: dict[str, Any]
    files: tuple[Path, ...]
    runs: dict[str, Any]

    def summary(self) -> str:
        d = self.data
        lines = [f"chapter 4: {d['spec']}  (finite semantics), "
                 f"{_count(d['runs'], 'run')} x {_count(d['iterations'], 'iteration')} x "
                 f"{_count(d['episodes_per_iteration'], 'episode')}"]
        for name, st in d["settings"].items():
            lines.append(f"[{name}] reward {st['reward']}, Pmax = {st['pmax']:.4f}")
            for v, s in st["variants"].items():
                fs = s["median_first_success"]
                lines.append(
                    f"  {v:<10} P(final) mean {s['mean']:.4f} (min {s['min']:.4f}, "
                    f"{s['mean_fraction_of_pmax']:.1%} of Pmax); >= 90% Pmax in "
                    f"{s['runs_reaching_90pct_pmax']}/{len(s['final_success_probability'])}; "
                    f"first success median {'never' if fs is None else f'{fs:g}'} "
                    f"({_count(s['runs_with_a_success'], 'run')})")
        lines += [f"wrote {p}" for p in self.files]
        return "\n".join(lines)


def _count(n: int, word: str) -> str:
    """``"1 run"``, ``"2 runs"``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def progress_td_errors(product: ProductMDP, values: np.ndarray, *, gamma: float,
                       accept: float = 10.0) -> dict[str, float]:
    """Initial TD errors ``r + gamma V(z') - V(z)`` of a critic on the product transitions
    where the automaton makes progress (its state changes and no violation happens), with the
    task reward ``accept`` on entering acceptance and ``V = 0`` after it.

    Eq. 4.33 makes these negative when a subgoal is reached (the value drops to the next
    subtask's); the product critic does not. Returns min / mean / fraction negative.
    """
    P = product.transitions.tocoo()
    A = product.n_actions
    z = P.row // A
    z1 = P.col
    q, q1 = product.automaton_state[z], product.automaton_state[z1]
    bad = np.asarray(product.rejecting | product.violating)
    acc = np.asarray(product.accepting)
    keep = (q != q1) & ~bad[z1] & ~bad[z] & ~acc[z]
    z, z1 = z[keep], z1[keep]
    r = np.where(acc[z1], accept, 0.0)
    delta = r + gamma * np.where(acc[z1], 0.0, values[z1]) - values[z]
    sub = ~acc[z1]  # subgoal steps (not the final one)
    d_sub = delta[sub]
    return {"transitions": int(keep.sum()), "subgoal_transitions": int(sub.sum()),
            "min_subgoal_td_error": float(d_sub.min()) if d_sub.size else 0.0,
            "mean_subgoal_td_error": float(d_sub.mean()) if d_sub.size else 0.0,
            "fraction_negative_subgoal": float(np.mean(d_sub < -1e-12)) if d_sub.size else 0.0}


def _variant_numbers(v: Any, pmax: float) -> dict[str, Any]:
    p = np.asarray(v.final_success_probability, dtype=float)
    fs = [x for x in v.first_success if x is not None]
    last = np.asarray(v.mean_return)[:, -10:]
    return {
        "final_success_probability": [float(x) for x in p],
        "final_greedy_success_probability": [float(x) for x in
                                             v.final_greedy_success_probability],
        "mean": float(p.mean()), "min": float(p.min()), "max": float(p.max()),
        "mean_fraction_of_pmax": float(p.mean() / pmax) if pmax > 0 else None,
        "runs_reaching_90pct_pmax": int(np.sum(p >= 0.9 * pmax)),
        "first_success": [None if x is None else int(x) for x in v.first_success],
        "runs_with_a_success": len(fs),
        "median_first_success": float(np.median(fs)) if fs else None,
        "mean_return_last_10_iterations": float(np.nanmean(last)),
        "seconds_per_run": float(np.mean(v.seconds)),
    }


def _cell_values(product: Any, values: np.ndarray, q: int) -> np.ndarray:
    """``(S,)`` values of the product states ``(s, q)`` (regular copies), NaN elsewhere."""
    S = product.mdp.n_states
    out = np.full(S, np.nan)
    sel = (np.asarray(product.automaton_state) == q)
    if getattr(product, "violation", "sink") == "stay":
        sel &= ~np.asarray(product.violating)
    out[np.asarray(product.mdp_state)[sel]] = values[sel]
    return out


def _value_figure(grid: Any, product: Any, initial: np.ndarray, learned: np.ndarray | None,
                  q: int, title: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ltlrl.envs import plot_gridworld

    n = 1 if learned is None else 2
    fig, axes = plt.subplots(1, n, figsize=(7.2 * n, 4.6), squeeze=False)
    plot_gridworld(grid, values=_cell_values(product, initial, q), ax=axes[0, 0],
                   title="(a) initialised value (Eq. 4.33)", value_label="V(s, q)")
    if learned is not None:
        plot_gridworld(grid, values=_cell_values(product, learned, q), ax=axes[0, 1],
                       title="(b) learned value (mean over the shaped runs)",
                       value_label="V(s, q)")
    for ax in axes[0]:
        ax.set_xlabel("x")
    fig.suptitle(title, fontsize=10)
    fig.text(0.5, -0.05, "Cells: x column from the left, y row from the bottom. Blank cells have "
             "no product state (s, q) for this automaton state: obstacles (entered only as "
             "violating copies or not at all) and the cells that complete the subtask.",
             ha="center", va="top", fontsize=8, wrap=True)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _reward_figure(runs: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(6.0 * len(runs), 4.2), squeeze=False)
    for ax, (name, run) in zip(axes[0], runs.items()):
        res = run.result
        for i, (vname, v) in enumerate(res.variants.items()):
            data = np.asarray(v.mean_return, dtype=float)
            x = np.arange(data.shape[1])
            mean = np.nanmean(data, axis=0)
            lo, hi = np.nanpercentile(data, [10, 90], axis=0)
            ax.plot(x, mean, color=f"C{i}", lw=1.5, label=vname)
            ax.fill_between(x, lo, hi, color=f"C{i}", alpha=0.2, lw=0)
        ax.axhline(res.pmax * float(res.reward["accept"]), color="k", ls="--", lw=1,
                   label="$10\\,P_{max}$")
        viol, pen = SETTINGS[name]
        what = f"cost {pen:g}" if viol == "penalty" else "end the episode"
        ax.set_title(f"{name}: obstacles {what}", fontsize=9)
        ax.set_xlabel("iteration (10 episodes each)")
        ax.set_ylabel("mean reward per episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Fig. 4.3: mean reward vs iterations ({res.runs} runs; mean and 10-90% band)",
                 fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def reproduce_chapter4(out_dir: str | Path, *, runs: int = 20,
                       iterations: int = DEFAULT_ITERATIONS, seed: int = 0,
                       progress: bool = True, executor: Any = None,
                       variants: Sequence[str] = CHAPTER4_VARIANTS) -> Chapter4Result:
    """Run the chapter-4 experiments and write the figures and numbers (module docstring).

    Args:
        out_dir: results folder (created).
        runs: runs per variant and setting (thesis: 20).
        iterations: actor-critic iterations per run, 10 episodes each (default 200: 2,000
            episodes).
        seed: root seed; both settings use it (paired runs).
        progress: progress bars; executor: a ``concurrent.futures.Executor`` or an executor
            specification (see :func:`ltlrl.experiments.sweep.resolve_executor`).
        variants: variant names (must include ``shaped`` for Figs. 4.4/4.5 learned panels).
    """
    t0 = time.perf_counter()
    out = check_output_folder(out_dir)  # before any work
    out.mkdir(parents=True, exist_ok=True)
    gamma = float(AC_HYPERPARAMETERS["gamma"])
    comparison_runs: dict[str, Any] = {}
    files: list[Path] = []
    settings: dict[str, Any] = {}
    from ltlrl.experiments.sweep import executor_scope

    with executor_scope(executor, n_jobs=max(1, int(runs)) * len(variants)) as ex:
        for name, (violation, penalty) in SETTINGS.items():
            comparison_runs[name] = run_comparison(
                None, None, runs=runs, iterations=iterations, seed=seed, out=out / name,
                variants=variants, violation=violation,
                penalty=penalty if violation == "penalty" else -5.0, progress=progress,
                executor=ex, preset="thesis")
    for name, run in comparison_runs.items():
        files.extend(run.files)
        res, setup = run.result, run.setup
        product = setup.product
        init_thesis = thesis_critic(product, gamma)
        init_product = product_critic(product, gamma)
        settings[name] = {
            "reward": res.reward, "pmax": float(res.pmax),
            "variants": {v: _variant_numbers(vr, res.pmax) for v, vr in res.variants.items()},
            "initial_td_errors_at_progress": {
                "thesis": progress_td_errors(product, init_thesis, gamma=gamma),
                "product": progress_td_errors(product, init_product, gamma=gamma)},
            "initial_value_at_start": {"thesis": float(init_thesis[product.initial]),
                                       "product": float(init_product[product.initial])},
        }
        # Figs. 4.4 / 4.5: Task 1 = automaton state at the start, Task 2 = its subtasks' target
        from ltlrl.shaping import decompose

        q_task1 = int(product.automaton_state[product.initial])
        sub = decompose(setup.automaton)
        q_task2 = int(sub[q_task1][0].target)
        shaped = res.variants.get("shaped")
        learned = None
        if shaped is not None and shaped.final_value is not None:
            learned = np.asarray(shaped.final_value, dtype=float).mean(axis=0)
        suffix = "" if name == "penalty" else "_terminate"
        setting_text = ("obstacles cost -5 (thesis)" if name == "penalty"
                        else "obstacles end the episode")
        files.append(_value_figure(
            setup.grid, product, init_thesis, learned, q_task1,
            f"Fig. 4.4: Task 1 (reach r1 or r2, avoid o), automaton state {q_task1}; "
            f"{setting_text}", out / f"fig4_4_task1_values{suffix}.png"))
        files.append(_value_figure(
            setup.grid, product, init_thesis, learned, q_task2,
            f"Fig. 4.5: Task 2 (reach r3, avoid o), automaton state {q_task2}; {setting_text}",
            out / f"fig4_5_task2_values{suffix}.png"))
    files.append(_reward_figure(comparison_runs, out / "fig4_3_mean_reward.png"))
    first = next(iter(comparison_runs.values()))
    data = {
        "spec": first.setup.spec, "semantics": "finite", "map": first.setup.map_text,
        "runs": int(runs), "iterations": int(iterations),
        "episodes_per_iteration": int(AC_HYPERPARAMETERS["rollouts"]),
        "seed": seed, "hyperparameters": dict(AC_HYPERPARAMETERS),
        "variants": list(variants), "settings": settings,
        "seconds": time.perf_counter() - t0,
    }
    path = out / "chapter4.json"
    files.append(path)
    data["files"] = [str(p.relative_to(out)) for p in files]
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")
    return Chapter4Result(out=out, data=data, files=tuple(files), runs=comparison_runs)
