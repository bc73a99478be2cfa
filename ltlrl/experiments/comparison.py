"""``ltlrl compare``: shaped vs unshaped actor-critic on a grid-world task (thesis Sec. 4.5).

:func:`run_comparison` is the library function behind the command. It

1. loads the map (the chapter-4 world by default, or an ASCII map file; see
   :func:`ltlrl.experiments.planning.load_map`) and the task (the chapter-4 task
   ``(F(r1 & F r3) | F(r2 & F r3)) & G !o`` by default), warning about any atom of the task that
   no cell carries;
2. translates the task with **finite (LTLf) semantics** (an episode succeeds when its trace
   satisfies the task and ends there) and composes the product, with ``violation="sink"`` when
   violations terminate the episode (the default) or ``"stay"`` for the thesis's soft
   obstacles (``violation="penalty"``, ``penalty=-5``);
3. computes ``Pmax`` with :func:`ltlrl.product.max_satisfaction` (same semantics);
4. trains the variants with :func:`ltlrl.learners.compare` (``runs`` independent seeds each,
   ``iterations`` iterations of 10 episodes, so 2,000 episodes per run by default);
5. writes ``OUT/results.json`` (exactly the schema of :func:`results_schema`), ``OUT/details.json`` (the
   full :class:`~ltlrl.learners.compare.ComparisonResult`: rewards, hyperparameters, greedy
   success probabilities, timings) and ``OUT/learning_curves.png`` (mean and 10-90% band over
   runs, as thesis Fig. 4.3).

``results.json``::

    {"spec", "map", "pmax", "runs", "iterations",
     "variants": {name: {"mean_return": [[per iteration] per run],
                         "success_rate": [[...] per run],
                         "first_success": [iteration or null per run],
                         "final_success_probability": [per run]}}}

``map`` is the map as ASCII text (first line = top row); ``final_success_probability`` is the
exact probability that the run's final (stochastic) policy satisfies the task, by policy
evaluation on the product.

Variants (:data:`VARIANTS`) come in two presets (:data:`PRESETS`). ``preset="ltlrl"`` (the
default of ``ltlrl compare``; ours, chosen on the generated suite of
:mod:`ltlrl.experiments.suite`, see docs/shaping_suite.md):

- ``shaped``: the actor-critic with an action-value critic ``Q`` (``critic="action"``)
  initialised by one step of the model on the risk-aware heuristic
  ``critic_init(method="risk")`` times the accept reward, the all-actions natural-gradient
  actor, a slow critic (``beta = 0.001``), and the discount, horizon and advantage scale
  derived from the product (:func:`ltlrl.learners.episode_settings.episode_settings`);
- ``unshaped``: the same learner from a zero critic;
- ``product``: the same learner from the product-graph heuristic ``method="product"``;
- ``thesis``: the thesis's method exactly as printed (below);
- ``q-learning``: epsilon-greedy tabular Q-learning from zero with the same derived discount
  and horizon.

``preset="thesis"`` (the chapter-4 reproduction; the settings chosen on the chapter-4 world):

- ``shaped``: actor-critic from the Eq. 4.33 critic (:func:`ltlrl.shaping.critic_init`,
  ``method="thesis"``, Manhattan distance on grids), the thesis's method (Sec. 4.4 updates,
  gamma 0.95, 100 steps; ``thesis`` is the same variant in both presets);
- ``unshaped``: actor-critic from a zero critic;
- ``product``: actor-critic from the product-graph critic (``method="product"``);
- ``potential``: actor-critic from a zero critic with potential-based reward shaping (Eq. 4.1)
  by the Eq. 4.33 heuristic. With a tabular critic and TD updates linear in the TD error this
  is *the same learner* as ``shaped`` (the critic of one is the critic of the other minus the
  potential; Wiewiora 2003, and the thesis's own argument of Sec. 4.2): from the same seed the
  two agree to round-off, which the large policy steps amplify after a dozen iterations, so
  runs then differ individually but not in distribution;
- ``q-learning``: epsilon-greedy tabular Q-learning from zero (the peers' baseline).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import LabelledMDP, ProductMDP

__all__ = ["VARIANTS", "DEFAULT_VARIANTS", "DEFAULT_ITERATIONS", "AC_HYPERPARAMETERS", "PRESETS",
           "LTLRL_AC_HYPERPARAMETERS", "risk_critic",
           "ComparisonRun", "build_task", "make_variants", "run_comparison", "results_schema",
           "thesis_critic", "product_critic"]

#: Variant names understood by :func:`make_variants` (and ``ltlrl compare --variants``).
VARIANTS = ("shaped", "unshaped", "product", "potential", "q-learning", "thesis")
#: ``"ltlrl"``: our defaults (work across the generated suite); ``"thesis"``: Sec. 4.4 as
#: printed with the settings chosen on the chapter-4 world.
PRESETS = ("ltlrl", "thesis")
DEFAULT_VARIANTS = ("shaped", "unshaped")
#: Iterations of 10 episodes: 2,000 episodes per run.
DEFAULT_ITERATIONS = 200
#: Actor-critic hyperparameters of every actor-critic variant, in both reward settings (chosen
#: on the chapter-4 world with seed 0 and confirmed on seed 1000: see docs/chapter4.md,
#: section 6; these are ltlrl.learners.ActorCritic's defaults, spelled out so that
#: results.json / details.json record them). ``critic_update="sequential"`` is step 4 of
#: Sec. 4.4 applied once per sample (batched exactly).
AC_HYPERPARAMETERS = {"gamma": 0.95, "alpha": 3.0, "beta": 0.05, "rollouts": 10, "horizon": 100,
                      "critic_update": "sequential"}
#: Q-learning hyperparameters (epsilon-greedy, same budget and discount).
QL_HYPERPARAMETERS = {"gamma": 0.95, "alpha": 0.5, "epsilon": 0.1, "rollouts": 10,
                      "horizon": 100}
#: Our actor-critic (preset ``"ltlrl"``): action-value critic, natural-gradient actor on the
#: advantages divided by ``accept * (1 - gamma)``, slow critic; discount, horizon and
#: advantage scale derived from the product (``"auto"``, see
#: :mod:`ltlrl.learners.episode_settings`). Chosen on the suite's tuning seeds
#: (docs/shaping_suite.md).
LTLRL_AC_HYPERPARAMETERS = {"gamma": "auto", "alpha": 0.5, "beta": 0.0003, "rollouts": 10,
                            "horizon": "auto", "critic": "action", "advantage_scale": "auto"}
#: Q-learning with the derived discount and horizon (preset ``"ltlrl"``).
LTLRL_QL_HYPERPARAMETERS = {"gamma": "auto", "alpha": 0.5, "epsilon": 0.1, "rollouts": 10,
                            "horizon": "auto"}


def thesis_critic(product: ProductMDP, gamma: float) -> np.ndarray:
    """Eq. 4.33 on ``product``: Manhattan distances when the MDP has grid positions,
    shortest-path distances otherwise."""
    from ltlrl.shaping import critic_init

    has_pos = getattr(product.mdp, "positions", None) is not None
    return critic_init(product, gamma=gamma, method="thesis",
                       distance="manhattan" if has_pos else "shortest_path")


def risk_critic(product: ProductMDP, gamma: float) -> np.ndarray:
    """The risk-aware heuristic (``critic_init(method="risk")``)."""
    from ltlrl.shaping import critic_init

    return critic_init(product, gamma=gamma, method="risk")


def product_critic(product: ProductMDP, gamma: float) -> np.ndarray:
    """The product-graph critic (``critic_init(method="product")``)."""
    from ltlrl.shaping import critic_init

    return critic_init(product, gamma=gamma, method="product")


def check_variant_names(names: Sequence[str], allowed: Sequence[str]) -> list[str]:
    """``list(names)``, or a ``ValueError`` for none, an unknown or a repeated name."""
    names = list(names)
    if not names:
        raise ValueError(f"Expected at least one variant among {list(allowed)}, got none")
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise ValueError(f"Expected variants among {list(allowed)}, got {unknown}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"Expected each variant once, got {dup} more than once")
    return names


def make_variants(names: Sequence[str] = DEFAULT_VARIANTS, *, preset: str = "ltlrl") -> list:
    """The :class:`ltlrl.learners.Variant` objects of the named variants of ``preset`` (see the
    module docstring). Raises ``ValueError`` naming an unknown variant or preset."""
    from ltlrl.learners.compare import Variant

    names = check_variant_names(names, VARIANTS)
    if preset not in PRESETS:
        raise ValueError(f"Expected a preset among {list(PRESETS)}, got {preset!r}")
    ac = dict(AC_HYPERPARAMETERS)
    if preset == "ltlrl":
        ours = dict(LTLRL_AC_HYPERPARAMETERS)
        table = {
            "shaped": lambda: Variant("shaped", critic_init=risk_critic, scale_critic=True,
                                      hyperparameters=ours),
            "unshaped": lambda: Variant("unshaped", critic_init=None, hyperparameters=ours),
            "product": lambda: Variant("product", critic_init=product_critic,
                                       scale_critic=True, hyperparameters=ours),
            "potential": lambda: Variant("potential", critic_init=None, potential=risk_critic,
                                         hyperparameters=ours),
            "q-learning": lambda: Variant("q-learning", learner="q_learning",
                                          hyperparameters=dict(LTLRL_QL_HYPERPARAMETERS)),
            "thesis": lambda: Variant("thesis", critic_init=thesis_critic, hyperparameters=ac),
        }
        return [table[n]() for n in names]
    table = {
        "thesis": lambda: Variant("thesis", critic_init=thesis_critic, hyperparameters=ac),
        "shaped": lambda: Variant("shaped", critic_init=thesis_critic, hyperparameters=ac),
        "unshaped": lambda: Variant("unshaped", critic_init=None, hyperparameters=ac),
        "product": lambda: Variant("product", critic_init=product_critic, hyperparameters=ac),
        "potential": lambda: Variant("potential", critic_init=None, potential=thesis_critic,
                                     hyperparameters=ac),
        "q-learning": lambda: Variant("q-learning", learner="q_learning",
                                      hyperparameters=dict(QL_HYPERPARAMETERS)),
    }
    return [table[n]() for n in names]


@dataclass(frozen=True, eq=False)
class TaskSetup:
    """What :func:`build_task` returns: the grid, labelled MDP, automaton, product, Pmax."""

    grid: Any
    mdp: LabelledMDP
    automaton: Any
    product: ProductMDP
    pmax: float
    spec: str
    map_text: str
    unknown_atoms: tuple[str, ...]


def _one_line(exc: Exception) -> str:
    reason = getattr(exc, "reason", None)
    if reason is not None and hasattr(exc, "position") and hasattr(exc, "text"):
        return f"{reason} at position {exc.position} of the formula {exc.text!r}"
    return " ".join(str(exc).split())


def build_task(map_source: Any = None, spec: str | None = None, *,
               violation: str = "terminate", semantics: str = "finite",
               slip: float = 0.1) -> TaskSetup:
    """World, task automaton, product and Pmax of a comparison.

    ``map_source``: ``None`` (the chapter-4 world), a :class:`~ltlrl.envs.GridWorld`, an
    ASCII map text (contains a newline), a built-in map name or a map file path. Atoms of
    ``spec`` that no cell carries are declared on the MDP (they never hold) and named in a
    ``UserWarning``. Errors are ``ValueError``/``FileNotFoundError`` with one-line messages.
    """
    from ltlrl.envs import CHAPTER4_TASK, GridWorld, chapter4_world
    from ltlrl.experiments.planning import load_map
    from ltlrl.ltl import parse, translate
    from ltlrl.product import LabelledMDP, compose, max_satisfaction

    if violation not in ("terminate", "penalty"):
        raise ValueError(f"Expected violation 'terminate' or 'penalty', got {violation!r}")
    if semantics not in ("finite", "infinite"):
        raise ValueError(f"Expected semantics 'finite' or 'infinite', got {semantics!r}")
    spec = CHAPTER4_TASK if spec is None else spec
    try:
        if map_source is None:
            grid = chapter4_world(slip=slip)
        elif isinstance(map_source, GridWorld):
            grid = map_source
        else:
            text = str(map_source)
            if "\n" not in text:
                text = load_map(map_source)
            grid = GridWorld.from_ascii(text, slip=slip)
    except ValueError as exc:
        raise ValueError(f"bad map: {_one_line(exc)}") from None
    try:
        formula = parse(spec)
    except ValueError as exc:
        raise ValueError(f"bad spec: {_one_line(exc)}") from None
    mdp = grid.to_mdp()
    missing = tuple(sorted(set(formula.atoms) - set(mdp.atoms)))
    if missing:
        warnings.warn(f"atom(s) {', '.join(missing)} of the task label no cell of the map "
                      f"(the map has {', '.join(sorted(mdp.atoms)) or 'no atoms'}); they never "
                      "hold", UserWarning, stacklevel=2)
        mdp = LabelledMDP.from_sparse(mdp.transitions, mdp.labels, mdp.initial,
                                      action_names=mdp.action_names, positions=mdp.positions,
                                      atoms=set(mdp.atoms) | set(missing))
    try:
        automaton = translate(formula, semantics=semantics)
    except ValueError as exc:
        raise ValueError(f"bad spec: {_one_line(exc)}") from None
    product = compose(mdp, automaton, violation="sink" if violation == "terminate" else "stay")
    pmax = float(max_satisfaction(mdp, automaton, semantics=semantics).probability)
    return TaskSetup(grid=grid, mdp=mdp, automaton=automaton, product=product, pmax=pmax,
                     spec=str(spec), map_text=grid.to_ascii(), unknown_atoms=missing)


def results_schema(result: Any) -> dict[str, Any]:
    """The ``results.json`` dict of a :class:`ComparisonResult` (exactly its keys)."""
    def rows(a: np.ndarray) -> list:
        return [[None if not np.isfinite(x) else float(x) for x in r] for r in np.asarray(a)]

    return {
        "spec": result.spec, "map": result.map, "pmax": float(result.pmax),
        "runs": int(result.runs), "iterations": int(result.iterations),
        "variants": {name: {
            "mean_return": rows(v.mean_return),
            "success_rate": rows(v.success_rate),
            "first_success": [None if x is None else int(x) for x in v.first_success],
            "final_success_probability": [float(x) for x in v.final_success_probability],
        } for name, v in result.variants.items()},
    }


def write_comparison_files(out: Path, results: dict[str, Any], details: dict[str, Any],
                           result: Any, *, title: str) -> list[Path]:
    """Write ``out/results.json``, ``out/details.json`` and ``out/learning_curves.png``
    (``result.plot``) atomically; returns the paths."""
    from ltlrl.experiments.files import atomic_path, write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    p = write_text_atomic(out / "results.json", json.dumps(results, indent=1) + "\n")
    d = write_text_atomic(out / "details.json", json.dumps(details, indent=1))
    png = out / "learning_curves.png"
    with atomic_path(png) as tmp:
        result.plot(tmp, title=title)
    return [p, d, png]


@dataclass(frozen=True, eq=False)
class ComparisonRun:
    """The result of :func:`run_comparison`: the comparison, the task setup, written files."""

    result: Any
    setup: TaskSetup
    files: tuple[Path, ...]
    seconds: float

    def summary(self) -> str:
        backend = getattr(self.setup.automaton, "backend", None) or "unknown"
        groups: dict[tuple, list[str]] = {}
        for name, v in self.result.variants.items():
            h = v.description.get("hyperparameters", {})
            groups.setdefault((h.get("gamma", 0.95), h.get("horizon", 100)), []).append(name)
        settings = "; ".join(f"{', '.join(n)}: gamma {float(g):.4g}, horizon {int(t)} steps"
                             for (g, t), n in groups.items())
        lines = [f"task: {self.setup.spec}  (finite semantics: LTLf over the episode; "
                 f"translated by {backend})",
                 f"settings: {settings} (preset 'ltlrl' derives them from the map: "
                 "ltlrl.learners.episode_settings)",
                 self.result.summary(), f"wall time {self.seconds:.1f} s"]
        lines += [f"wrote {p}" for p in self.files]
        return "\n".join(lines)


def run_comparison(map_source: Any = None, spec: str | None = None, *, runs: int = 20,
                   iterations: int = DEFAULT_ITERATIONS, seed: int = 0,
                   out: str | Path | None = "results/compare",
                   variants: Sequence[str] = DEFAULT_VARIANTS, violation: str = "terminate",
                   penalty: float = -5.0, accept: float = 10.0, slip: float = 0.1,
                   progress: bool = True, executor: Any = None,
                   preset: str = "ltlrl") -> ComparisonRun:
    """Compare learner variants on a task (the library function behind ``ltlrl compare``).

    Args:
        map_source: see :func:`build_task` (default: the chapter-4 world).
        spec: LTL task (default: the chapter-4 task), read with finite semantics.
        runs: independent runs per variant; iterations: actor-critic iterations per run (10
            episodes each; default 200, i.e. 2,000 episodes).
        seed: root seed (run ``j`` of every variant uses the ``j``-th spawned seed).
        out: output folder (``None``: write nothing).
        variants: names among :data:`VARIANTS`.
        violation: ``"terminate"`` (default: a violation ends the episode, no reward) or
            ``"penalty"`` (the thesis's soft obstacles: the agent may cross and pays
            ``penalty``, default -5).
        accept: reward on satisfying the task (default +10).
        progress: progress bar; executor: a ``concurrent.futures.Executor`` or an executor
            specification of :func:`ltlrl.experiments.sweep.resolve_executor` (``"local"``,
            ``"local:N"``, ``"serial"``, ``"dask://HOST:PORT"``; default: a local process
            pool).
        preset: ``"ltlrl"`` (default: our learner, settings derived from the product) or
            ``"thesis"`` (Sec. 4.4 as printed with the chapter-4 settings); see the module
            docstring.

    The optimum an episode can reach is ``Pmax`` within the episode's horizon (the derived
    horizon of the ``"ltlrl"`` preset, 100 steps for ``"thesis"``): it is computed exactly
    (``max_satisfaction(..., horizon=T)``) and is the reference of the "90% of Pmax" columns.
    """
    import time

    from ltlrl.learners import TaskReward
    from ltlrl.experiments.sweep import executor_scope
    from ltlrl.learners.compare import compare

    t0 = time.perf_counter()
    from ltlrl.experiments.files import check_output_folder
    from ltlrl.product import max_satisfaction

    if out is not None:
        out = check_output_folder(out)  # before any work
    vs = make_variants(variants, preset=preset)
    setup = build_task(map_source, spec, violation=violation, slip=slip)
    reward = TaskReward(accept=float(accept), violation=violation,
                        penalty=float(penalty) if violation == "penalty" else 0.0)
    if setup.pmax == 0.0:
        raise ValueError(f"bad task: {setup.spec!r} cannot be satisfied on this map "
                         "(Pmax = 0): there is nothing to learn")
    try:
        horizons = {int(v.resolved(setup.product, reward).get("horizon", 100)) for v in vs}
    except ValueError as exc:
        raise ValueError(f"bad task: {_one_line(exc)}") from None
    horizon = max(horizons)
    pmax_bounded = float(max_satisfaction(setup.mdp, setup.automaton, semantics="finite",
                                          horizon=horizon).probability)
    with executor_scope(executor, n_jobs=max(1, int(runs)) * len(vs)) as ex:
        result = compare(setup.product, vs, runs=runs, iterations=iterations, seed=seed,
                         executor=ex, reward=reward, pmax=setup.pmax, spec=setup.spec,
                         map=setup.map_text, semantics="finite", progress=progress,
                         pmax_bounded=pmax_bounded, horizon=horizon,
                         backend=getattr(setup.automaton, "backend", None))
    files: list[Path] = []
    if out is not None:
        files = write_comparison_files(out, results_schema(result), result.to_dict(), result,
                                       title=f"{setup.spec}  [violation: {violation}]")
    return ComparisonRun(result=result, setup=setup, files=tuple(files),
                         seconds=time.perf_counter() - t0)
