"""Compare learner variants on one product MDP over many seeds (thesis Sec. 4.5, Fig. 4.3).

A :class:`Variant` names a learner (``"actor_critic"``, ``"q_learning"`` or ``"reinforce"``), its
critic initialisation / shaping potential and hyperparameters. :func:`compare` trains every
variant ``runs`` times through any :mod:`concurrent.futures` executor (default: the local
process pool of :mod:`ltlrl.learners.executors`, one worker per usable CPU, the pool
``ltlrl.experiments.sweep`` starts too) and returns a :class:`ComparisonResult` that saves JSON
and plots learning curves (mean and spread over runs, as thesis Fig. 4.3). A run that raises
does not stop the others; afterwards a :class:`ComparisonError` lists every failed run
(:class:`RunFailure`: variant, run index, seed).

Seeds: ``np.random.SeedSequence(seed).spawn(runs)`` gives one independent seed per run; run ``j``
of every variant uses the ``j``-th seed (a paired design: variants are compared on common
random numbers, runs are independent of each other).

``final_success_probability`` of a run is exact: the probability that the run's final policy
(the stochastic softmax policy for the actor-critic and REINFORCE, the greedy policy for
Q-learning) reaches an accepting product state before any rejecting or violating one, by a
sparse linear solve on the product (:func:`~ltlrl.learners.reachability_probability`). For a
co-safe task read with finite semantics (LTLf) this is the probability that the episode's trace
satisfies the task; ``pmax`` is the maximum of the same quantity over all policies.
"""

from __future__ import annotations

import json
import os
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from tqdm.auto import tqdm

from ltlrl.learners._common import check_count, check_mdp, masked_probabilities
from ltlrl.learners.dp import max_reachability_probability, reachability_probability
from ltlrl.learners.episode_settings import AUTO, episode_settings
from ltlrl.learners.executors import as_finished, default_executor, stop_pool_now
from ltlrl.learners.registry import DEFAULT_GAMMA, DEFAULT_HORIZON, learner_names, learner_spec
from ltlrl.learners.reward import TaskReward
from ltlrl.product.contract import ProductLike

__all__ = ["Variant", "VariantResult", "ComparisonResult", "ComparisonError", "RunFailure",
           "compare", "LEARNERS"]

#: The built-in learners (:data:`ltlrl.learners.registry.LEARNER_REGISTRY` holds every
#: registered one, with its hyperparameters).
LEARNERS = learner_names()

#: A critic initialisation / potential: an ``(S,)`` array, a method name of
#: :func:`ltlrl.shaping.critic_init` (``"thesis"``, ``"product"``), ``"zero"``, or a callable
#: ``f(product, gamma) -> (S,) array``.
StateValues = np.ndarray | str | Callable[[ProductLike, float], np.ndarray] | None


@dataclass(frozen=True, eq=False)
class Variant:
    """One learner configuration of a comparison.

    Attributes:
        name: label in results and plots.
        learner: ``"actor_critic"`` (thesis Sec. 4.4), ``"q_learning"`` or ``"reinforce"``.
        critic_init: the initial critic (actor-critic; for Q-learning it initialises every
            action's Q-value): ``None``/``"zero"``, an ``(S,)`` array, a
            :func:`ltlrl.shaping.critic_init` method name, or ``f(product, gamma)``.
        potential: optional shaping potential (Eq. 4.1), same forms as ``critic_init``.
        reward: the :class:`TaskReward` (``None``: the one given to :func:`compare`).
        scale_critic: multiply the critic initialisation by the reward's ``accept`` (the
            heuristics of :func:`ltlrl.shaping.critic_init` are on the scale ``[0, 1]``).
        hyperparameters: learner keyword arguments: ``gamma``, ``alpha``, ``beta``,
            ``rollouts`` (episodes per iteration), ``horizon``, ``critic_update``
            (actor-critic: ``"sequential"`` or ``"mean"``), ``epsilon`` (Q-learning),
            ``baseline`` (REINFORCE), ``critic`` (actor-critic: ``"state"`` or ``"action"``),
            ``advantage_scale``. ``gamma``, ``horizon`` and ``advantage_scale`` may be
            ``"auto"``: derived from the product by
            :func:`ltlrl.learners.episode_settings.episode_settings`.
    """

    name: str
    learner: str = "actor_critic"
    critic_init: StateValues = None
    potential: StateValues = None
    reward: TaskReward | None = None
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    scale_critic: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Expected a non-empty string as variant name, got {self.name!r}")
        if self.learner not in learner_names():
            raise ValueError(f"Expected learner in {learner_names()} for variant "
                             f"{self.name!r}, got {self.learner!r}")
        spec = learner_spec(self.learner)
        unknown = sorted(set(self.hyperparameters) - spec.hyperparameters)
        if unknown:
            raise ValueError(f"Expected hyperparameters of {self.learner} among "
                             f"{sorted(spec.hyperparameters)} for variant {self.name!r}, "
                             f"got {unknown}")
        if self.reward is not None and not isinstance(self.reward, TaskReward):
            raise ValueError(f"Expected a TaskReward or None as reward of variant {self.name!r}, "
                             f"got {type(self.reward).__name__}")
        if not spec.takes_critic and self.critic_init is not None:
            raise ValueError(f"Expected no critic_init for the {self.learner} variant "
                             f"{self.name!r} ({self.learner} has no critic)")

    @property
    def gamma(self) -> float:
        """The discount (:data:`~ltlrl.learners.registry.DEFAULT_GAMMA` when not given);
        ``"auto"`` is resolved by :func:`compare`."""
        g = self.hyperparameters.get("gamma", DEFAULT_GAMMA)
        return g if g == AUTO else float(g)

    def resolved(self, product: ProductLike, reward: TaskReward) -> dict[str, Any]:
        """The hyperparameters with every ``"auto"`` value derived from ``product``
        (:func:`~ltlrl.learners.episode_settings.episode_settings`)."""
        hyper = dict(self.hyperparameters)
        auto = [k for k, v in hyper.items() if isinstance(v, str) and v == AUTO]
        if auto:
            unknown = sorted(set(auto) - {"gamma", "horizon", "advantage_scale"})
            if unknown:
                raise ValueError(f"Expected 'auto' only for gamma, horizon and advantage_scale "
                                 f"in variant {self.name!r}, got it for {unknown}")
            st = episode_settings(product, accept=reward.accept)
            for k in auto:
                hyper[k] = getattr(st, k)
        return hyper

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (arrays and callables by kind)."""
        def kind(x: Any) -> Any:
            if x is None or isinstance(x, str):
                return x
            if callable(x):
                return getattr(x, "__name__", "callable")
            return "array"
        return {"learner": self.learner, "critic_init": kind(self.critic_init),
                "scale_critic": self.scale_critic,
                "potential": kind(self.potential),
                "reward": None if self.reward is None else self.reward.to_dict(),
                "hyperparameters": {k: (v if isinstance(v, (int, float, str)) else str(v))
                                    for k, v in self.hyperparameters.items()}}


@dataclass(frozen=True, eq=False)
class _ProductArrays:
    """The picklable part of a product MDP that the workers need."""

    n_states: int
    n_actions: int
    transitions: sp.csr_matrix
    initial: Any
    accepting: np.ndarray
    rejecting: np.ndarray
    violating: np.ndarray
    violation: str | None
    #: bool ``(S, A)`` enabled-action mask of the product (``None``: every action enabled);
    #: the learners built from these arrays read it (``check_mdp``) and never sample a
    #: disabled action.
    enabled: np.ndarray | None = None


def _product_arrays(product: ProductLike) -> _ProductArrays:
    model = check_mdp(product)
    S = model.n_states
    masks = []
    for name in ("accepting", "rejecting", "violating"):
        if not hasattr(product, name):
            raise ValueError(f"Expected a ProductMDP with masks accepting/rejecting/violating, "
                             f"got {type(product).__name__} without {name!r}")
        m = np.asarray(getattr(product, name), dtype=bool)
        if m.shape != (S,):
            raise ValueError(f"Expected product.{name} of shape ({S},), got {m.shape}")
        masks.append(m.copy())
    return _ProductArrays(S, model.n_actions, model.P, product.initial, *masks,
                          getattr(product, "violation", None), model.enabled)


def _resolve(values: StateValues, product: ProductLike, gamma: float, what: str,
             variant: str) -> np.ndarray | None:
    S = int(product.n_states)
    if values is None:
        return None
    if isinstance(values, str):
        if values == "zero":
            return None
        from ltlrl.shaping import critic_init  # lower stage; imported lazily
        arr = critic_init(product, gamma=gamma, method=values)
    elif callable(values):
        arr = values(product, gamma)
    else:
        arr = values
    arr = np.array(arr, dtype=np.float64)
    if arr.shape != (S,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"Expected {what} of variant {variant!r} to give a finite array of shape "
                         f"({S},) (one value per product state), got shape {arr.shape}")
    return arr


def bounded_success_probability(model: _ProductArrays, policy: np.ndarray,
                                horizon: int) -> float:
    """Exact probability that the stationary ``policy`` ``(S, A)`` reaches an accepting product
    state within ``horizon`` steps from the start without entering a rejecting or violating
    one (``horizon`` sparse matrix-vector products with ``P_pi``, ``(S, S)`` CSR)."""
    S, A = model.n_states, model.n_actions
    pick = sp.csr_matrix((np.asarray(policy, dtype=np.float64).reshape(-1),
                          (np.repeat(np.arange(S), A), np.arange(S * A))), shape=(S, S * A))
    P_pi = sp.csr_matrix(pick @ model.transitions)
    acc = model.accepting
    dead = (model.rejecting | model.violating) & ~acc
    v = acc.astype(np.float64)
    for _ in range(int(horizon)):
        v = P_pi @ v
        v[acc] = 1.0
        v[dead] = 0.0
    return float(v[int(model.initial)])


def _followed(model: _ProductArrays, policy: np.ndarray) -> np.ndarray:
    """``policy`` ``(S, A)`` as the learners' samplers follow it: restricted to the enabled
    actions and renormalised (:func:`ltlrl.learners._common.masked_probabilities`; a softmax
    policy such as the actor-critic's keeps some mass on disabled actions, never taken)."""
    policy = np.asarray(policy, dtype=np.float64)
    if model.enabled is None:
        return policy
    return masked_probabilities(np.clip(policy, 0.0, None), model)


def _policy_of(agent: Any, model: _ProductArrays) -> np.ndarray:
    """The agent's current policy as ``(S, A)`` probabilities (as followed: see
    :func:`_followed`)."""
    return _followed(model, agent.policy)


def _run_one(model: _ProductArrays, learner: str, reward: TaskReward,
             critic: np.ndarray | None, potential: np.ndarray | None,
             hyper: dict[str, Any], iterations: int,
             seed: np.random.SeedSequence, eval_every: int = 0) -> dict[str, Any]:
    """Train one run and score its final policy (executed in a worker). With
    ``eval_every > 0`` the exact success probability within the run's horizon of the current
    policy is also recorded every ``eval_every`` iterations (and at the end)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    horizon = int(hyper.get("horizon", DEFAULT_HORIZON))
    curve: list[float] = []
    at: list[int] = []
    spec = learner_spec(learner)
    agent = spec.build(model, reward, critic, potential, rng, hyper)
    if eval_every > 0 and spec.incremental:
        curve.append(bounded_success_probability(model, _policy_of(agent, model), horizon))
        at.append(0)
        done = 0
        while done < iterations:
            k = min(eval_every, iterations - done)
            agent.train(k, progress=False)
            done += k
            curve.append(bounded_success_probability(model, _policy_of(agent, model), horizon))
            at.append(done)
        hist = agent.history()
    else:
        hist = agent.train(iterations, progress=False)
    fail = model.rejecting | model.violating
    init = int(model.initial)
    final = _followed(model, hist.policy)
    p = reachability_probability(model, final, model.accepting, avoid=fail)[init]
    greedy = np.zeros_like(final)
    greedy[np.arange(model.n_states), final.argmax(axis=1)] = 1.0
    pg = reachability_probability(model, greedy, model.accepting, avoid=fail)[init]
    pb = bounded_success_probability(model, final, horizon)
    return {"mean_return": hist.mean_return, "success_rate": hist.success_rate,
            "violation_rate": hist.violation_rate, "first_success": hist.first_success,
            "final_success_probability": float(p), "final_greedy_success_probability": float(pg),
            "final_bounded_success_probability": pb,
            "success_probability_curve": np.array(curve), "curve_iterations": np.array(at),
            "final_value": hist.value, "steps": hist.steps,
            "seconds": time.perf_counter() - t0}


@dataclass(frozen=True, eq=False)
class VariantResult:
    """Results of one variant over all runs.

    Attributes:
        mean_return: ``(runs, iterations)`` mean task return per iteration.
        success_rate: ``(runs, iterations)`` fraction of successful episodes per iteration.
        violation_rate: ``(runs, iterations)``.
        first_success: per run, the first iteration (0-based) with a successful episode, or
            ``None``.
        final_success_probability: ``(runs,)`` exact success probability of the final policy.
        final_greedy_success_probability: ``(runs,)`` same for its greedy (argmax) version.
        final_value: ``(runs, S)`` final critic / ``max_a Q`` (or ``None``).
        steps: ``(runs,)`` environment steps; seconds: ``(runs,)`` wall time per run.
        description: the variant's :meth:`Variant.describe` (with the resolved
            hyperparameters).
        final_bounded_success_probability: ``(runs,)`` exact probability that the final policy
            succeeds within the variant's horizon (what an episode can reach).
        success_probability_curve: ``(runs, n_evals)`` exact success probability within the
            horizon of the policy after ``curve_iterations[k]`` iterations (or ``None``).
        curve_iterations: ``(n_evals,)`` iterations of the curve's points.
        horizon: steps per episode of the variant.
    """

    mean_return: np.ndarray
    success_rate: np.ndarray
    violation_rate: np.ndarray
    first_success: list[int | None]
    final_success_probability: np.ndarray
    final_greedy_success_probability: np.ndarray
    final_value: np.ndarray | None
    steps: np.ndarray
    seconds: np.ndarray
    description: dict[str, Any] = field(default_factory=dict)
    final_bounded_success_probability: np.ndarray | None = None
    success_probability_curve: np.ndarray | None = None
    curve_iterations: np.ndarray | None = None
    horizon: int | None = None

    def episodes_to_reach(self, level: float) -> list[int | None]:
        """Per run, the episodes until the curve's exact success probability first reaches
        ``level`` (``None`` if it never does, or there is no curve)."""
        if self.success_probability_curve is None or self.curve_iterations is None:
            return [None] * len(self.first_success)
        per = int(self.description.get("hyperparameters", {}).get("rollouts", 10))
        out: list[int | None] = []
        for row in self.success_probability_curve:
            hit = np.flatnonzero(row >= level)
            out.append(None if hit.size == 0 else int(self.curve_iterations[hit[0]]) * per)
        return out

    def to_dict(self) -> dict[str, Any]:
        def rows(a: np.ndarray) -> list:
            return [[None if not np.isfinite(x) else float(x) for x in r] for r in a]
        extra: dict[str, Any] = {}
        if self.final_bounded_success_probability is not None:
            extra["final_bounded_success_probability"] = [
                float(x) for x in self.final_bounded_success_probability]
        if self.success_probability_curve is not None:
            extra["success_probability_curve"] = rows(self.success_probability_curve)
            extra["curve_iterations"] = [int(x) for x in self.curve_iterations]
        if self.horizon is not None:
            extra["horizon"] = int(self.horizon)
        return {"mean_return": rows(self.mean_return), "success_rate": rows(self.success_rate),
                "first_success": list(self.first_success),
                "final_success_probability": [float(x) for x in self.final_success_probability],
                "final_greedy_success_probability":
                    [float(x) for x in self.final_greedy_success_probability],
                "violation_rate": rows(self.violation_rate),
                "steps": [int(x) for x in self.steps],
                "seconds": [float(x) for x in self.seconds],
                "description": self.description, **extra}


@dataclass(frozen=True, eq=False)
class ComparisonResult:
    """All variants of a comparison; :meth:`save_json` writes the one schema of comparison
    results (``ltlrl compare``'s ``details.json``); ``results.json`` is its documented
    subset (keys ``spec, map, pmax, runs, iterations`` and per variant ``mean_return,
    success_rate, first_success, final_success_probability``, equal to the same keys here),
    and :meth:`load_json` reads both.

    Attributes: ``spec``, ``map`` (strings or ``None``), ``pmax``, ``runs``, ``iterations``,
    ``seed``, ``variants`` (name -> :class:`VariantResult`), ``semantics``, ``reward``;
    ``pmax_bounded``: the maximal probability of success within ``horizon`` steps (what an
    episode of that length can reach; the "90% of Pmax" goals are measured against it when
    given); ``backend``: the LTL translator that served (``"spot"`` or ``"builtin"``).
    """

    spec: str | None
    map: str | None
    pmax: float
    runs: int
    iterations: int
    seed: int | None
    variants: dict[str, VariantResult]
    semantics: str | None = None
    reward: dict[str, Any] | None = None
    pmax_bounded: float | None = None
    horizon: int | None = None
    backend: str | None = None

    @property
    def reference(self) -> float:
        """The optimum results are measured against: ``pmax_bounded`` if known, else ``pmax``."""
        return float(self.pmax if self.pmax_bounded is None else self.pmax_bounded)

    def to_dict(self) -> dict[str, Any]:
        return {"spec": self.spec, "map": self.map, "semantics": self.semantics,
                "pmax": float(self.pmax), "runs": self.runs, "iterations": self.iterations,
                "pmax_bounded": None if self.pmax_bounded is None else float(self.pmax_bounded),
                "horizon": self.horizon, "backend": self.backend,
                "seed": self.seed, "reward": self.reward,
                "variants": {k: v.to_dict() for k, v in self.variants.items()}}

    def save_json(self, path: str | os.PathLike) -> Path:
        """Write :meth:`to_dict` as JSON (creating the folder); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def load_json(cls, path: str | os.PathLike) -> ComparisonResult:
        """Read a file written by :meth:`save_json` (plain JSON, no pickle)."""
        try:
            d = json.loads(Path(path).read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"Expected a JSON comparison result in {path}, got invalid JSON at "
                             f"line {exc.lineno}, column {exc.colno}") from None
        for key in ("pmax", "runs", "iterations", "variants"):
            if key not in d:
                raise ValueError(f"Expected key {key!r} in the comparison result {path}")

        def arr(x: Any) -> np.ndarray:
            return np.array([[np.nan if v is None else v for v in r] for r in x], dtype=float)
        variants = {}
        for name, v in d["variants"].items():
            runs = len(v["final_success_probability"])
            variants[name] = VariantResult(
                mean_return=arr(v["mean_return"]), success_rate=arr(v["success_rate"]),
                violation_rate=arr(v.get("violation_rate", [[np.nan]] * runs)),
                first_success=list(v["first_success"]),
                final_success_probability=np.array(v["final_success_probability"], dtype=float),
                final_greedy_success_probability=np.array(
                    v.get("final_greedy_success_probability", [np.nan] * runs), dtype=float),
                final_value=None, steps=np.array(v.get("steps", [0] * runs)),
                seconds=np.array(v.get("seconds", [np.nan] * runs), dtype=float),
                description=v.get("description", {}),
                final_bounded_success_probability=(
                    None if "final_bounded_success_probability" not in v else
                    np.array(v["final_bounded_success_probability"], dtype=float)),
                success_probability_curve=(None if "success_probability_curve" not in v
                                           else arr(v["success_probability_curve"])),
                curve_iterations=(None if "curve_iterations" not in v
                                  else np.array(v["curve_iterations"], dtype=int)),
                horizon=v.get("horizon"))
        pb = d.get("pmax_bounded")
        return cls(spec=d.get("spec"), map=d.get("map"), pmax=float(d["pmax"]),
                   runs=int(d["runs"]), iterations=int(d["iterations"]), seed=d.get("seed"),
                   variants=variants, semantics=d.get("semantics"), reward=d.get("reward"),
                   pmax_bounded=None if pb is None else float(pb), horizon=d.get("horizon"),
                   backend=d.get("backend"))

    def summary(self) -> str:
        """A small text table: per variant the final exact success probability within the
        horizon (mean, min), the runs reaching 90% of the reference optimum, the median
        episodes until the exact success probability first reached it, the median first
        success; and a warning when no run of a variant ever succeeded."""
        ref = self.reference
        head = f"pmax = {self.pmax:.4f}"
        if self.pmax_bounded is not None:
            head += (f", within {self.horizon} steps {self.pmax_bounded:.4f} (the reference "
                     "of the 90% column)")
        runs_word = "run" if self.runs == 1 else "runs"
        it_word = "iteration" if self.iterations == 1 else "iterations"
        lines = [head + f"  ({self.runs} {runs_word} x {self.iterations} {it_word})",
                 f"{'variant':<16} {'P(final) mean':>13} {'min':>7} {'>=0.9 ref':>10} "
                 f"{'episodes to 0.9 ref':>20} {'first success':>16}"]
        warn = []
        for name, v in self.variants.items():
            p = (v.final_bounded_success_probability
                 if v.final_bounded_success_probability is not None
                 else v.final_success_probability)
            hits = int(np.sum(p >= 0.9 * ref))
            fs = [x for x in v.first_success if x is not None]
            med = f"{np.median(fs):.1f} ({len(fs)}/{len(v.first_success)})" if fs else "never"
            ep = [x for x in v.episodes_to_reach(0.9 * ref) if x is not None]
            eps = (f"{np.median(ep):.0f} ({len(ep)}/{len(v.first_success)})" if ep else
                   ("never" if v.success_probability_curve is not None else "-"))
            lines.append(f"{name:<16} {p.mean():>13.4f} {p.min():>7.4f} "
                         f"{hits:>5}/{len(p):<4} {eps:>20} {med:>16}")
            if not fs:
                warn.append(name)
        for name in warn:
            lines.append(f"warning: no run of {name!r} ever reached the goal in "
                         f"{self.iterations} iterations; try more iterations, a longer horizon "
                         "(hyperparameter 'horizon'), or a shaped variant ('shaped' uses the "
                         "risk-aware critic of ltlrl.shaping.critic_init(method='risk'))")
        return "\n".join(lines)

    def plot(self, path: str | os.PathLike, *, title: str | None = None,
             smooth: int = 1) -> Path:
        """Learning curves as thesis Fig. 4.3: mean return and success rate per iteration,
        mean over runs with the 10-90% band of the runs; where recorded, a third panel with the
        exact success probability of the current policy (within the horizon) against the
        optimum (dashed: ``pmax`` within the horizon, dotted: 90% of it). Every panel has a
        legend; the labels give each variant's mean exact final success probability.
        ``smooth > 1`` averages each run over a trailing window of that many iterations
        first. Saved as PNG."""
        smooth = check_count(smooth, "smooth")
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        curves = any(v.success_probability_curve is not None for v in self.variants.values())
        n = 3 if curves else 2
        fig, axes = plt.subplots(1, n, figsize=(5.2 * n, 4.2))
        ref = self.reference
        ref_label = (f"$P_{{max}}$ within {self.horizon} steps = {ref:.3f}"
                     if self.pmax_bounded is not None else f"$P_{{max}}$ = {ref:.3f}")
        for i, (name, v) in enumerate(self.variants.items()):
            colour = f"C{i}"
            p = (v.final_bounded_success_probability
                 if v.final_bounded_success_probability is not None
                 else v.final_success_probability)
            label = f"{name} (final P = {np.mean(p):.3f})"
            for ax, data in ((axes[0], v.mean_return), (axes[1], v.success_rate)):
                data = _trailing_mean(data, smooth)
                x = np.arange(data.shape[1])
                mean = np.nanmean(data, axis=0)
                lo, hi = np.nanpercentile(data, [10, 90], axis=0)
                ax.plot(x, mean, color=colour, label=label, lw=1.5)
                ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)
            if curves and v.success_probability_curve is not None:
                c = v.success_probability_curve
                x = v.curve_iterations
                lo, hi = np.nanpercentile(c, [10, 90], axis=0)
                axes[2].plot(x, np.nanmean(c, axis=0), color=colour, label=label, lw=1.5,
                             marker=".")
                axes[2].fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)
        for ax in axes[1:]:
            ax.axhline(ref, color="k", ls="--", lw=1, label=ref_label)
            ax.set_ylim(-0.02, 1.02)
        if curves:
            axes[2].axhline(0.9 * ref, color="k", ls=":", lw=1, label="90% of it")
            axes[2].set_ylabel("exact success probability of the policy")
        axes[0].set_ylabel("mean return per episode")
        axes[1].set_ylabel("success rate (episodes)")
        per = {v.description.get("hyperparameters", {}).get("rollouts", 10)
               for v in self.variants.values()}
        xlabel = (f"iteration ({per.pop()} episodes each)" if len(per) == 1 else "iteration")
        for ax in axes:
            ax.set_xlabel(xlabel)
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8)
        note = f"{self.runs} runs; mean and 10-90% band"
        if smooth > 1:
            note += f"; trailing mean over {smooth} iterations"
        fig.suptitle((title or (f"{self.spec}" if self.spec else "learning curves"))
                     + f"  ({note})", fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path


def _trailing_mean(data: np.ndarray, k: int) -> np.ndarray:
    """Mean over the last ``k`` iterations (fewer at the start), row by row."""
    if k <= 1:
        return data
    c = np.cumsum(np.nan_to_num(data), axis=1)
    c = np.concatenate([np.zeros((data.shape[0], 1)), c], axis=1)
    idx = np.arange(1, data.shape[1] + 1)
    lo = np.maximum(idx - k, 0)
    return (c[:, idx] - c[:, lo]) / (idx - lo)


@dataclass(frozen=True)
class RunFailure:
    """A run of :func:`compare` that raised, as :class:`ltlrl.experiments.sweep.JobFailure`
    reports a job: which run (its variant, run index and seed) failed how.

    Attributes:
        variant: the variant's name.
        run: the run's index ``j`` (its seed is ``SeedSequence(seed).spawn(runs)[j]``).
        seed: the root seed given to :func:`compare`.
        spawn_key: the run's ``SeedSequence.spawn_key``.
        error_type: the exception's class name, e.g. ``"ValueError"``.
        message: ``str(exception)``.
        traceback: the formatted traceback, as text (for a process pool it includes the
            worker's traceback).
    """

    variant: str
    run: int
    seed: int | None
    spawn_key: tuple[int, ...]
    error_type: str
    message: str
    traceback: str

    def summary(self) -> str:
        """One line: which run, with which seed, failed how."""
        return (f"variant {self.variant!r} run {self.run} (seed {self.seed}, spawn key "
                f"{self.spawn_key}): {self.error_type}: {self.message}")


class ComparisonError(RuntimeError):
    """Raised by :func:`compare` after every run has finished when some runs failed (as
    ``sweep(..., raise_on_error=True)`` raises ``SweepError``); ``failures`` holds a
    :class:`RunFailure` per failed run, ordered by variant and run."""

    def __init__(self, failures: Sequence[RunFailure], n_runs: int):
        self.failures = list(failures)
        self.n_runs = int(n_runs)
        super().__init__(f"{len(self.failures)} of {n_runs} runs failed (the other runs "
                         f"finished):\n  " + "\n  ".join(f.summary() for f in self.failures))

    def __reduce__(self) -> tuple[type, tuple[list[RunFailure], int]]:
        # rebuilt from its arguments (not from the message) when it crosses a process pool
        return (type(self), (self.failures, self.n_runs))


@dataclass(frozen=True, eq=False)
class _VariantJob:
    """A variant with everything its runs need, resolved on the product."""

    variant: Variant
    reward: TaskReward
    critic: np.ndarray | None
    potential: np.ndarray | None
    hyper: dict[str, Any]


def compare(product: ProductLike, variants: Sequence[Variant], *, runs: int, iterations: int,
            seed: int | None, executor: Executor | None = None, reward: TaskReward | None = None,
            pmax: float | None = None, spec: str | None = None, map: str | None = None,
            semantics: str | None = None, progress: bool = True,
            pmax_bounded: float | None = None, horizon: int | None = None,
            backend: str | None = None, eval_every: int = 10) -> ComparisonResult:
    """Train every variant ``runs`` times for ``iterations`` iterations and score the runs.

    Args:
        product: a ``ProductMDP`` (any :class:`~ltlrl.product.contract.ProductLike` object
            with ``accepting``, ``rejecting`` and ``violating`` masks).
        variants: :class:`Variant` objects with distinct names.
        runs: runs per variant; iterations: learner iterations per run (each iteration runs the
            variant's ``rollouts`` episodes, 10 by default).
        seed: root seed (``np.random.SeedSequence(seed).spawn(runs)``; run ``j`` of every
            variant uses seed ``j``).
        executor: any ``concurrent.futures.Executor`` (e.g. a dask ``client.get_executor()``);
            default: a local process pool with one worker per usable CPU
            (:func:`ltlrl.learners.executors.default_executor`, shut down at the end).
        reward: default :class:`TaskReward` of variants without their own (default
            ``TaskReward()``: +10 on acceptance, violations terminate).
        pmax: the maximal success probability if known (e.g. from
            ``ltlrl.product.max_satisfaction``); by default computed on ``product``.
        spec, map, semantics, backend: recorded in the result.
        progress: show a progress bar over finished runs.
        pmax_bounded, horizon: the maximal success probability within ``horizon`` steps (e.g.
            ``max_satisfaction(..., horizon=T).probability``), the reference of the "90% of
            Pmax" columns when given.
        eval_every: record the exact success probability (within the variant's horizon) of
            every run's current policy every ``eval_every`` iterations (0: only at the end).

    Hyperparameters given as ``"auto"`` are derived from the product
    (:func:`~ltlrl.learners.episode_settings.episode_settings`); the result's descriptions
    record the values used.

    Returns:
        :class:`ComparisonResult`.

    Raises:
        ValueError: bad input (before any run starts).
        ComparisonError: some runs raised; every other run finished first, and the error
            lists each failed run with its variant, run index and seed.
    """
    runs = check_count(runs, "runs")
    iterations = check_count(iterations, "iterations")
    variants = _check_variants(variants)
    reward = TaskReward() if reward is None else reward
    if not isinstance(reward, TaskReward):
        raise ValueError(f"Expected a TaskReward, got {type(reward).__name__}")
    model = _product_arrays(product)
    pmax = _check_pmax(model, pmax)
    eval_every = check_count(eval_every, "eval_every", minimum=0)
    jobs = [_variant_job(product, v, reward) for v in variants]
    seeds = np.random.SeedSequence(seed).spawn(runs)
    out = _run_all(model, jobs, seeds, seed, iterations=iterations, eval_every=eval_every,
                   executor=executor, progress=progress)
    results = {job.variant.name: _variant_result(job, [out[(i, j)] for j in range(runs)],
                                                 eval_every)
               for i, job in enumerate(jobs)}
    return ComparisonResult(spec=spec, map=map, pmax=float(pmax), runs=runs,
                            iterations=iterations, seed=seed, variants=results,
                            semantics=semantics, reward=reward.to_dict(),
                            pmax_bounded=None if pmax_bounded is None else float(pmax_bounded),
                            horizon=None if horizon is None else int(horizon), backend=backend)


def _check_variants(variants: Sequence[Variant]) -> list[Variant]:
    """``variants`` as a list: at least one, all :class:`Variant`, with distinct names."""
    variants = list(variants)
    if not variants:
        raise ValueError("Expected at least one Variant, got none")
    for v in variants:
        if not isinstance(v, Variant):
            raise ValueError(f"Expected Variant objects, got {type(v).__name__}")
    names = [v.name for v in variants]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"Expected distinct variant names, got duplicates {dup}")
    return variants


def _check_pmax(model: _ProductArrays, pmax: float | None) -> float:
    """The maximal success probability (``pmax`` if given, else by value iteration on
    ``model``), after checking that the task is undecided at the start and satisfiable."""
    fail = model.rejecting | model.violating
    start = int(model.initial)
    if model.accepting[start] or fail[start]:
        raise ValueError("Expected a task not yet decided at the start, got one that is "
                         + ("already satisfied" if model.accepting[start] else "already violated")
                         + " in the initial product state (every episode ends at once): "
                           "nothing to learn")
    if pmax is None:
        pmax = float(max_reachability_probability(model, model.accepting,
                                                  avoid=fail)[0][int(model.initial)])
    if pmax <= 0.0:
        raise ValueError("Expected a task that can be satisfied, got Pmax = 0 (no policy ever "
                         "reaches acceptance without a violation): nothing to learn")
    return pmax


def _variant_job(product: ProductLike, v: Variant, reward: TaskReward) -> _VariantJob:
    """Resolve a variant on ``product``: its reward (``reward`` unless its own, checked against
    the product before any work), hyperparameters (``"auto"`` derived), critic and potential
    (``(S,)`` arrays or ``None``; the critic times ``accept`` with ``scale_critic``)."""
    r = v.reward or reward
    r.arrays(product)  # validates the reward/product combination before any work
    hyper = v.resolved(product, r)
    gamma = float(hyper.get("gamma", DEFAULT_GAMMA))
    critic = _resolve(v.critic_init, product, gamma, "critic_init", v.name)
    if critic is not None and v.scale_critic:
        critic = critic * float(r.accept)
    pot = _resolve(v.potential, product, gamma, "potential", v.name)
    return _VariantJob(v, r, critic, pot, hyper)


def _run_all(model: _ProductArrays, jobs: Sequence[_VariantJob],
             seeds: Sequence[np.random.SeedSequence], seed: int | None, *, iterations: int,
             eval_every: int, executor: Executor | None,
             progress: bool) -> dict[tuple[int, int], dict[str, Any]]:
    """Run every variant with every seed on ``executor`` (default: a local pool, shut down at
    the end); the results of :func:`_run_one` by ``(variant index, run index)``. A failed run
    does not stop the others: once all finished, :class:`ComparisonError` lists the failures.
    On Ctrl-C the runs not started are cancelled (and the workers of a default pool
    terminated) before the ``KeyboardInterrupt`` goes on."""
    own = executor is None
    pool = default_executor(len(jobs) * len(seeds)) if own else executor
    futures: dict[Future, tuple[int, int]] = {}
    try:
        for i, job in enumerate(jobs):
            for j in range(len(seeds)):
                futures[pool.submit(_run_one, model, job.variant.learner, job.reward,
                                    job.critic, job.potential, dict(job.hyper), iterations,
                                    seeds[j], eval_every)] = (i, j)
        out, failed = _collect(futures, progress)
    except BaseException:  # Ctrl-C or an error here: no more runs (they are pure)
        if own:  # its workers ignore SIGINT: stop them rather than wait for them
            stop_pool_now(pool)
        else:
            for fut in futures:
                fut.cancel()
        raise
    if own:
        pool.shutdown()
    if failed:
        failures = [_run_failure(jobs[i].variant.name, j, seed, seeds[j], exc)
                    for (i, j), exc in sorted(failed, key=lambda f: f[0])]
        raise ComparisonError(failures, len(futures)) from failed[0][1]
    return out


def _collect(futures: Mapping[Future, tuple[int, int]], progress: bool
             ) -> tuple[dict[tuple[int, int], dict[str, Any]],
                        list[tuple[tuple[int, int], BaseException]]]:
    """The results of the finished futures by key, and the failures ``(key, exception)`` in
    the order they finished (a progress bar over finished runs)."""
    out: dict[tuple[int, int], dict[str, Any]] = {}
    failed: list[tuple[tuple[int, int], BaseException]] = []
    bar = tqdm(total=len(futures), desc="compare", disable=not progress)
    for fut in as_finished(futures):
        try:
            out[futures[fut]] = fut.result()
        except Exception as exc:  # reported with the run's variant and seed by _run_all
            failed.append((futures[fut], exc))
        bar.update(1)
    bar.close()
    return out, failed


def _run_failure(variant: str, run: int, seed: int | None, seq: np.random.SeedSequence,
                 exc: BaseException) -> RunFailure:
    """The :class:`RunFailure` of run ``run`` (seed ``seq``) of ``variant``."""
    return RunFailure(variant, run, seed, tuple(seq.spawn_key), type(exc).__name__, str(exc),
                      "".join(traceback.format_exception(exc)))


def _variant_result(job: _VariantJob, rs: Sequence[dict[str, Any]],
                    eval_every: int) -> VariantResult:
    """Stack the results of a variant's runs (``rs``, in run order) into a
    :class:`VariantResult`."""
    has_curve = bool(eval_every) and rs[0]["success_probability_curve"].size > 0
    desc = job.variant.describe()
    desc["hyperparameters"] = {k: (x if isinstance(x, (int, float, str)) else str(x))
                               for k, x in job.hyper.items()}
    vals = [x["final_value"] for x in rs]

    def each(key: str) -> np.ndarray:
        return np.array([x[key] for x in rs])

    def stacked(key: str) -> np.ndarray:
        return np.stack([x[key] for x in rs])

    return VariantResult(
        mean_return=stacked("mean_return"), success_rate=stacked("success_rate"),
        violation_rate=stacked("violation_rate"),
        first_success=[x["first_success"] for x in rs],
        final_success_probability=each("final_success_probability"),
        final_greedy_success_probability=each("final_greedy_success_probability"),
        final_value=None if any(x is None for x in vals) else np.stack(vals),
        steps=each("steps"), seconds=each("seconds"),
        description={**desc, "reward": job.reward.to_dict()},
        final_bounded_success_probability=each("final_bounded_success_probability"),
        success_probability_curve=stacked("success_probability_curve") if has_curve else None,
        curve_iterations=rs[0]["curve_iterations"] if has_curve else None,
        horizon=int(job.hyper.get("horizon", DEFAULT_HORIZON)))
