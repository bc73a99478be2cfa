"""``ltlrl compare --env ID``: shaped vs unshaped learning from ``env.step`` on a gymnasium env.

:func:`run_env_comparison` is the library function behind the command. It

1. makes the environment ``gym.make(ID, **env_kwargs)`` (``ltlrl.envs`` is imported first, so
   ``ltlrl/PointRobot-v0`` and ``ltlrl/GridWorld-v0`` are known), wraps it in a
   :class:`~ltlrl.product.ProductEnv` of the task (finite semantics: the episode succeeds when
   the automaton accepts) with a **labeller** and, for the shaped variant, a **distance**:

   - the environment's own ``label`` / ``distance`` methods when it has them (ltlrl's
     registered environments: the point robot has both; a ``GridWorldEnv`` has ``label`` and
     gets the Manhattan distance to the nearest cell of the atom);
   - otherwise ``labeller=`` / ``distance=``: a callable or a ``"module:function"`` string
     (``--labeller`` / ``--distance``): ``labeller(obs) -> iterable of atom names``,
     ``distance(obs, atom) -> float >= 0`` (0 where the atom holds; a function with the
     attribute ``batched = True`` is called on ``(N, ...)`` batches);
   - a labeller that is not the environment's own may return only the atoms of the task (or
     of ``atoms=``): any other atom is an error naming it (a misspelt atom would otherwise
     be silently false);

2. computes the **reference optimum** where a model exists: the exact Pmax (finite
   semantics), also within the episode's step limit, of ``env.unwrapped.to_mdp()`` (ltlrl
   grids), of the discretisation of the point robot (:func:`ltlrl.envs.discretise`: the
   reference a continuous policy is compared with), or of a toy-text ``env.unwrapped.P``
   (:meth:`~ltlrl.product.LabelledMDP.from_gymnasium`: FrozenLake, CliffWalking); for other
   environments it is unknown (``null`` in results.json; the summary's 90% column is then
   against 1.0);
3. trains the variants with :func:`ltlrl.learners.learn_env` (``runs`` seeds each, every run
   ``iterations`` history blocks of 10 episodes, optionally capped at ``max_steps`` env
   steps; 16 batched copies): ``"shaped"`` is the Sec. 4.4 actor-critic with the reward
   shaped by the :class:`~ltlrl.shaping.DistancePotential` (Eq. 4.33 on the distance),
   ``"unshaped"`` the same learner without it, ``"q-learning"`` (Discrete observations)
   epsilon-greedy Q-learning (visit-count step size, epsilon 1 -> 0: the settings measured
   in benchmarks/RESULTS.md); ``Box`` observations use linear function approximation
   (``features="tiles"``, the default, or ``"rbf"``);
4. evaluates each run's greedy policy on ``eval_episodes`` fresh episodes (an *estimate* of its
   success probability: there is no model to evaluate it exactly);
5. writes, as the map version does (:mod:`ltlrl.experiments.comparison`), through atomic
   writes into a folder checked before any work:

   - ``OUT/results.json``: the map version's keys, ``map`` replaced by ``env`` (the id) and
     ``env_kwargs`` (and the step-bounded optimum added)::

        {"spec", "env", "env_kwargs", "pmax", "pmax_bounded", "horizon", "runs", "iterations",
         "variants": {name: {"mean_return": [[per iteration] per run],
                             "success_rate": [[...] per run],
                             "first_success": [iteration or null per run],
                             "final_success_probability": [per run]}}}

     ``pmax`` is the reference optimum (as in the map version), ``pmax_bounded`` the same
     within the episode's step limit ``horizon`` (the summary's reference; ``null`` both
     when unknown);
     ``final_success_probability`` the greedy policy's estimated success rate;
     ``iterations`` is the number of blocks recorded (at most the requested ones: fewer when
     ``max_steps`` ended every run earlier; blocks a run did not reach are ``null``);
   - ``OUT/details.json``: :meth:`ltlrl.learners.compare.ComparisonResult.to_dict` (the map
     version's full schema: violation rates, steps, seconds, the hyperparameters under
     ``description``) plus ``env``, ``pmax_source`` and per variant ``steps_per_second`` and
     ``eval_episodes``;
   - ``OUT/learning_curves.png`` (:meth:`ComparisonResult.plot`).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ENV_VARIANTS", "DEFAULT_ENV_VARIANTS", "DEFAULT_ENV_ITERATIONS", "EnvSetup",
           "EnvComparisonRun", "resolve_callable", "build_env_task", "run_env_comparison",
           "env_results_schema"]

#: Variants of :func:`run_env_comparison` (and ``ltlrl compare --env --variants``).
ENV_VARIANTS = ("shaped", "unshaped", "q-learning", "q-learning-shaped")
DEFAULT_ENV_VARIANTS = ("shaped", "unshaped")
#: History blocks of 10 episodes per run: 500 episodes.
DEFAULT_ENV_ITERATIONS = 50
EPISODES_PER_ITERATION = 10
FEATURES = ("auto", "rbf", "tiles")


def resolve_callable(ref: Any, what: str) -> Callable:
    """A callable from ``ref``: a callable (returned as is) or ``"module:function"`` (dotted
    attribute paths allowed after the colon). Errors name ``what`` (``--labeller``...)."""
    if callable(ref):
        return ref
    if not isinstance(ref, str) or ref.count(":") != 1 or not all(ref.split(":")):
        raise ValueError(f"Expected {what} as module:function (e.g. mypackage.labels:label), "
                         f"got {ref!r}")
    mod_name, attr = ref.split(":")
    try:
        obj: Any = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ValueError(f"Expected {what} {ref!r} to name an importable module, but "
                         f"importing {mod_name!r} failed: {exc}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"Expected {what} {ref!r} to name a function, but module "
                             f"{mod_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"Expected {what} {ref!r} to be callable, got {type(obj).__name__}")
    return obj


class _GridDistance:
    """Manhattan distance on an ltlrl grid from the cell positions (picklable)."""

    batched = True

    def __init__(self, mdp: Any) -> None:
        self.pos = np.asarray(mdp.positions, dtype=np.float64)
        self.cells = {a: self.pos[[a in lab for lab in mdp.labels]] for a in mdp.atoms}

    def __call__(self, obs: Any, atom: str) -> np.ndarray:
        cells = self.cells.get(atom)
        o = np.asarray(obs, dtype=np.int64).reshape(-1)
        if cells is None or cells.shape[0] == 0:
            return np.full(o.shape, np.inf)  # never holds: rejected by DistancePotential
        return np.abs(self.pos[o][:, None, :] - cells[None]).sum(axis=2).min(axis=1)


def _make_base(env_id: str, env_kwargs: dict[str, Any]):
    import gymnasium as gym

    import ltlrl.envs  # noqa: F401  (registers ltlrl's environments)

    if not isinstance(env_id, str) or not env_id.strip():
        raise ValueError(f"Expected a gymnasium environment id, got {env_id!r}")
    try:
        return gym.make(env_id, **env_kwargs)
    except gym.error.Error as exc:
        raise ValueError(f"Expected a registered gymnasium environment id (e.g. "
                         f"ltlrl/PointRobot-v0, FrozenLake-v1), got {env_id!r}: {exc}") from None
    except TypeError as exc:
        raise ValueError(f"bad --env-kwargs for {env_id}: {exc}") from None


def _default_spec(base: Any) -> str | None:
    from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv

    if isinstance(base, PointRobotEnv):
        return CHAPTER4_TASK
    return None


class EnvFactory:
    """``() -> ProductEnv`` for a comparison's settings (picklable when its labeller and
    distance are given as ``"module:function"`` strings or module-level functions)."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], spec: str, labeller: Any,
                 atoms: Sequence[str] | None, max_episode_steps: int | None) -> None:
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs)
        self.spec = spec
        self.labeller = labeller
        self.atoms = None if atoms is None else tuple(atoms)
        self.max_episode_steps = max_episode_steps
        self._automaton = None

    def __call__(self):
        from ltlrl.product import ProductEnv

        kw = dict(self.env_kwargs)
        if self.max_episode_steps is not None:
            kw["max_episode_steps"] = self.max_episode_steps
        env = _make_base(self.env_id, kw)
        lab = None if self.labeller is None else resolve_callable(self.labeller, "--labeller")
        spec = self.spec if self._automaton is None else self._automaton
        prod = ProductEnv(env, spec, lab, semantics="finite", atoms=self.atoms)
        self._automaton = prod.automaton  # translate once per process
        return prod

    def __getstate__(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["_automaton"] = None
        return d


@dataclass(frozen=True, eq=False)
class EnvSetup:
    """What :func:`build_env_task` returns."""

    factory: EnvFactory
    automaton: Any
    spec: str
    env_id: str
    env_kwargs: dict[str, Any]
    distance: Any
    distance_batched: bool
    pmax: float | None
    pmax_bounded: float | None
    pmax_source: str | None
    horizon: int | None
    observation_space: Any


def _reference(base: Any, labeller: Callable, automaton: Any, horizon: int | None):
    """(pmax, pmax within horizon, source) of the environment's model, or Nones."""
    from gymnasium import spaces

    from ltlrl.envs import GridWorldEnv, PointRobotEnv, discretise
    from ltlrl.product import LabelledMDP, max_satisfaction

    u = base.unwrapped
    if isinstance(u, PointRobotEnv):
        mdp, source = discretise(u), "discretised cell MDP (ltlrl.envs.discretise)"
    elif isinstance(u, GridWorldEnv):
        mdp, source = u.to_mdp(), "exact (the grid's MDP)"
    elif (isinstance(u.observation_space, spaces.Discrete)
          and isinstance(getattr(u, "P", None), dict)):
        try:
            mdp = LabelledMDP.from_gymnasium(u, labeller)
        except ValueError:
            return None, None, None
        source = "exact (env.unwrapped.P)"
    else:
        return None, None, None
    atoms = set(mdp.atoms)
    missing = set(automaton.atoms) - atoms if hasattr(automaton, "atoms") else set()
    if missing:
        mdp = LabelledMDP.from_sparse(mdp.transitions, mdp.labels, mdp.initial,
                                      action_names=mdp.action_names, positions=mdp.positions,
                                      atoms=atoms | missing)
    pmax = float(max_satisfaction(mdp, automaton, semantics="finite").probability)
    bounded = pmax if horizon is None else float(max_satisfaction(
        mdp, automaton, semantics="finite", horizon=int(horizon)).probability)
    return pmax, bounded, source


def build_env_task(env_id: str, spec: str | None = None, *, labeller: Any = None,
                   distance: Any = None, env_kwargs: dict[str, Any] | None = None,
                   atoms: Sequence[str] | None = None, max_episode_steps: int | None = None,
                   need_distance: bool = True, gamma: float = 0.99) -> EnvSetup:
    """Environment, labeller, distance, automaton and reference optimum of a comparison (see
    the module docstring). Runs the labeller on the first observation and a few random steps
    and the distance on them, so that a bad labeller or distance is named before training.
    Errors are ``ValueError`` with one-line messages."""
    from gymnasium import spaces

    from ltlrl.ltl import parse

    env_kwargs = {} if env_kwargs is None else dict(env_kwargs)
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"Expected env_kwargs a dict, got {type(env_kwargs).__name__}")
    base = _make_base(env_id, env_kwargs)
    u = base.unwrapped
    spec = _default_spec(u) if spec is None else spec
    if spec is None:
        raise ValueError(f"Expected --spec (an LTL task) for {env_id}: it has no default task "
                         "(only ltlrl/PointRobot-v0 has one, the chapter-4 task)")
    try:
        formula = parse(spec)
    except ValueError as exc:
        raise ValueError(f"bad spec: {' '.join(str(exc).split())}") from None
    own_label = callable(getattr(u, "label", None))
    if labeller is None and not own_label:
        raise ValueError(f"Expected --labeller module:function (obs -> atom names) for "
                         f"{env_id}: the environment {type(u).__name__} has no label method "
                         "(ltlrl's registered environments bring theirs)")
    lab_fn = resolve_callable(labeller, "--labeller") if labeller is not None else u.label
    if atoms is None and labeller is not None:
        atoms = sorted(formula.atoms)
    elif atoms is None:
        atoms = getattr(u, "atoms", None)
        if atoms is not None:
            atoms = sorted(set(atoms) | set(formula.atoms))
    dist = None
    batched = False
    if distance is not None:
        dist = resolve_callable(distance, "--distance")
        batched = bool(getattr(dist, "batched", False))
    elif callable(getattr(u, "distance", None)):
        dist = u.distance
        batched = bool(getattr(dist, "batched", False))
    elif hasattr(u, "to_mdp") and getattr(u.to_mdp(), "positions", None) is not None:
        dist = _GridDistance(u.to_mdp())
        batched = True
    if dist is None and need_distance:
        raise ValueError(f"Expected --distance module:function (distance(obs, atom) -> float) "
                         f"for the shaped variant on {env_id}: the environment "
                         f"{type(u).__name__} has no distance method")
    horizon = max_episode_steps
    if horizon is None and base.spec is not None:
        horizon = base.spec.max_episode_steps
    factory = EnvFactory(env_id, env_kwargs, spec, labeller, atoms, max_episode_steps)
    prod = factory()
    automaton = prod.automaton
    # smoke test: the labeller on a reset and a few random steps, the distance on them
    obs_seen = []
    o, _ = prod.reset(seed=0)
    obs_seen.append(o[0])
    prod.action_space.seed(0)
    for _ in range(5):
        o, _, te, tr, _ = prod.step(prod.action_space.sample())
        obs_seen.append(o[0])
        if te or tr:
            break
    space = prod.observation_space.spaces[0]
    if isinstance(space, spaces.Discrete) and int(space.n) <= 100_000:
        obs_seen = list(range(int(space.start), int(space.start) + int(space.n)))
        for ob in obs_seen:  # every observation: an unknown atom anywhere is named now
            prod.label(ob)
    if dist is not None:
        from ltlrl.shaping import DistancePotential

        phi = DistancePotential(automaton, dist, gamma=gamma, batched=batched)
        for ob in obs_seen:
            for q in range(int(automaton.n_states)):
                phi(ob, q)
    pmax, bounded, source = _reference(base, lab_fn, automaton, horizon)
    prod.close()
    return EnvSetup(factory=factory, automaton=automaton, spec=str(spec), env_id=env_id,
                    env_kwargs=env_kwargs, distance=dist, distance_batched=batched, pmax=pmax,
                    pmax_bounded=bounded, pmax_source=source, horizon=horizon,
                    observation_space=prod.observation_space.spaces[0])


def _features(kind: str, space: Any, seed: int):
    """The feature map of a Box space (``None`` for Discrete): ``"rbf"``: RBFs with one centre
    per unit of each bounded axis plus one (8 to 32 per axis; 4 per axis beyond 3 axes);
    ``"tiles"`` / ``"auto"``: 8 tilings of one tile per unit (8 to 32 per axis; hashed into
    4096 features beyond 3 axes)."""
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        return None
    lo = np.asarray(space.low, dtype=np.float64).ravel()
    hi = np.asarray(space.high, dtype=np.float64).ravel()
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise ValueError(f"Expected a Box observation space with finite bounds for "
                         f"features={kind!r}, got {space}")
    per_unit = np.ceil(hi - lo).astype(int)
    if kind in ("tiles", "auto"):
        from ltlrl.learners.tiles import TileCoding

        tiles = np.clip(per_unit, 8, 32) if lo.size <= 3 else np.full(lo.size, 4)
        return TileCoding(lo, hi, tiles=tuple(int(k) for k in tiles), n_tilings=8, seed=seed,
                          size=None if lo.size <= 3 else 4096)
    from ltlrl.learners import RBFFeatures

    n = np.clip(per_unit + 1, 8, 32) if lo.size <= 3 else np.full(lo.size, 4)
    return RBFFeatures(lo, hi, tuple(int(k) for k in n))


def _variant_settings(name: str, gamma: float, alpha: float | None, beta: float | None,
                      epsilon: float | None, n_envs: int, features: str, box: bool,
                      horizon: int | None) -> dict[str, Any]:
    """The learner's keyword arguments of a variant and its recorded hyperparameters.

    Defaults (``None``), measured in benchmarks/RESULTS.md: the actor-critic alpha = beta =
    1.0 with tile coding (the point robot: 10/10 seeds), 0.5 with RBFs and tabular; Q-learning
    the visit-count step size ``1 / (1 + n) ** 0.6`` and epsilon 1 -> 0 over the budget
    (FrozenLake 8x8: 10/10 held-out seeds >= 90% of Pmax)."""
    q = name.startswith("q-learning")
    kind = ("tiles" if features == "auto" else features) if box else "tabular"
    if q:
        learner: dict[str, Any] = {
            "gamma": gamma, "alpha": 1.0 if alpha is None else alpha,
            "alpha_decay": 0.6 if alpha is None else 0.0,
            "epsilon": 1.0 if epsilon is None else epsilon,
            "epsilon_final": 0.0 if epsilon is None else None}
    else:
        lr = 1.0 if kind == "tiles" else 0.5
        learner = {"gamma": gamma, "alpha": lr if alpha is None else alpha,
                   "beta": lr if beta is None else beta}
    h = dict(learner, n_envs=n_envs, rollouts=EPISODES_PER_ITERATION, horizon=horizon,
             features=kind)
    return {"algorithm": "q_learning" if q else "actor_critic",
            "shaped": name in ("shaped", "q-learning-shaped"), "learner": learner,
            "hyperparameters": h}


def _env_job(cfg: dict[str, Any]) -> dict[str, Any]:
    """One run of one variant (a pure function of ``cfg``; module level for process pools)."""
    from ltlrl.learners import evaluate_env, learn_env
    from ltlrl.shaping import DistancePotential

    factory: EnvFactory = cfg["factory"]
    probe = factory()
    space = probe.observation_space.spaces[0]
    pot = None
    if cfg["shaped"]:
        dist = cfg["distance"]
        if isinstance(dist, str):
            dist = resolve_callable(dist, "--distance")
        pot = DistancePotential(probe.automaton, dist, gamma=cfg["gamma"],
                                batched=cfg["batched"])
    probe.close()
    feats = _features(cfg["features"], space, cfg["seed"])
    res = learn_env(factory, algorithm=cfg["algorithm"],
                    episodes=cfg["iterations"] * EPISODES_PER_ITERATION,
                    max_steps=cfg["max_steps"], n_envs=cfg["n_envs"], potential=pot,
                    features=feats, log_every=EPISODES_PER_ITERATION, seed=cfg["seed"],
                    **cfg["learner"])
    ev = factory()
    rate = evaluate_env(ev, res.policy, episodes=cfg["eval_episodes"], seed=cfg["eval_seed"])
    ev.close()
    h = res.history
    return {"mean_return": h.mean_return.tolist(), "success_rate": h.success_rate.tolist(),
            "violation_rate": h.violation_rate.tolist(), "first_success": h.first_success,
            "greedy_success": float(rate), "steps": int(res.steps),
            "seconds": float(res.seconds), "steps_per_second": float(res.steps_per_second)}


def _pad(rows: list[list[float]], n: int) -> np.ndarray:
    out = np.full((len(rows), n), np.nan)
    for i, r in enumerate(rows):
        k = min(len(r), n)
        out[i, :k] = r[:k]
    return out


def env_results_schema(run: EnvComparisonRun) -> dict[str, Any]:
    """The ``results.json`` dict of a run (see the module docstring)."""
    from ltlrl.experiments.comparison import results_schema

    d = results_schema(run.result)
    s = run.setup
    out = {"spec": d["spec"], "env": s.env_id, "env_kwargs": s.env_kwargs, "pmax": s.pmax,
           "pmax_bounded": s.pmax_bounded, "horizon": s.horizon}
    out.update({k: v for k, v in d.items() if k not in ("spec", "map", "pmax")})
    return out


@dataclass(frozen=True, eq=False)
class EnvComparisonRun:
    """The result of :func:`run_env_comparison`: a
    :class:`~ltlrl.learners.compare.ComparisonResult` (``final_success_probability`` = the
    greedy policies' estimated success rates), the setup, the written files, the wall time
    and per variant the learners' env steps per second."""

    result: Any
    setup: EnvSetup
    files: tuple[Path, ...]
    seconds: float
    steps_per_second: dict[str, list[float]]

    def summary(self) -> str:
        s = self.setup
        ref = (f"reference: {s.pmax_source}; Pmax {s.pmax:.4f}, within {s.horizon} steps "
               f"{s.pmax_bounded:.4f}" if s.pmax is not None else
               "reference: no model of the environment, Pmax unknown (the 90% column is "
               "against 1.0)")
        sps = "; ".join(f"{k} {np.mean(v):,.0f}" for k, v in self.steps_per_second.items())
        lines = [f"env: {s.env_id}  task: {s.spec}  (finite semantics: LTLf over the episode)",
                 ref, "P(final) = greedy policy's success rate over the evaluation episodes "
                 "(an estimate)"]
        for line in self.result.summary().splitlines():
            if line.startswith("warning: no run of"):  # the map version's advice: ours
                name = line.split("'")[1]
                line = (f"warning: no run of {name!r} ever reached the goal in "
                        f"{self.result.iterations} iterations; try more --iterations, a "
                        "longer --max-episode-steps, or the shaped variant (a distance "
                        "potential)")
            lines.append(line)
        lines += [f"env steps/s: {sps}",
                 f"wall time {self.seconds:.1f} s"]
        lines += [f"wrote {p}" for p in self.files]
        return "\n".join(lines)


def run_env_comparison(env_id: str, spec: str | None = None, *, labeller: Any = None,
                       distance: Any = None, env_kwargs: dict[str, Any] | None = None,
                       atoms: Sequence[str] | None = None, runs: int = 5,
                       iterations: int = DEFAULT_ENV_ITERATIONS, max_steps: int | None = None,
                       max_episode_steps: int | None = None,
                       variants: Sequence[str] = DEFAULT_ENV_VARIANTS, seed: int = 0,
                       out: str | Path | None = "results/compare", n_envs: int = 16,
                       gamma: float = 0.99, alpha: float | None = None,
                       beta: float | None = None, epsilon: float | None = None,
                       features: str = "auto", eval_episodes: int = 100,
                       executor: Any = None, progress: bool = True) -> EnvComparisonRun:
    """Shaped vs unshaped :func:`~ltlrl.learners.learn_env` on a gymnasium environment (the
    library function behind ``ltlrl compare --env``; see the module docstring).

    Args:
        env_id: a gymnasium id (``ltlrl/PointRobot-v0``, ``FrozenLake-v1``, ...).
        spec: LTL task (finite semantics); default only for the point robot (chapter 4).
        labeller, distance: callables or ``"module:function"``; default the env's own.
        env_kwargs: keyword arguments of ``gym.make``; max_episode_steps: its step limit.
        atoms: the atoms the labeller may return (default: the task's for a user labeller).
        runs: seeds per variant; iterations: history blocks of 10 episodes per run;
            max_steps: optional cap of env steps per run.
        variants: names among :data:`ENV_VARIANTS`.
        n_envs, gamma, alpha, beta, epsilon: :func:`learn_env`'s (``None``: the measured
            defaults of :func:`_variant_settings`: actor-critic alpha = beta = 1.0 with tiles,
            0.5 otherwise; Q-learning ``alpha_decay=0.6``, epsilon 1 -> 0); features:
            ``"auto"`` (= ``"tiles"``) or ``"rbf"`` for Box observations.
        eval_episodes: episodes to estimate each greedy policy's success rate.
        executor: see :func:`ltlrl.experiments.sweep.resolve_executor` (default local pool).
    """
    from ltlrl.experiments.comparison import check_variant_names, write_comparison_files
    from ltlrl.experiments.files import check_output_folder
    from ltlrl.experiments.sweep import job_seeds, sweep
    from ltlrl.learners.compare import ComparisonResult, VariantResult

    t0 = time.perf_counter()
    if out is not None:
        out = check_output_folder(out)  # before any work
    names = check_variant_names(variants, ENV_VARIANTS)
    if features not in FEATURES:
        raise ValueError(f"Expected features among {list(FEATURES)}, got {features!r}")
    for name, v in (("runs", runs), ("iterations", iterations), ("n_envs", n_envs),
                    ("eval_episodes", eval_episodes)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"Expected {name} a positive int, got {v!r}")
    shaped_needed = any(n in ("shaped", "q-learning-shaped") for n in names)
    setup = build_env_task(env_id, spec, labeller=labeller, distance=distance,
                           env_kwargs=env_kwargs, atoms=atoms,
                           max_episode_steps=max_episode_steps, need_distance=shaped_needed,
                           gamma=gamma)
    from gymnasium import spaces

    if not isinstance(setup.observation_space, spaces.Discrete):
        bad = [n for n in names if n.startswith("q-learning")]
        if bad:
            raise ValueError(f"Expected Discrete observations for {bad} (tabular), got "
                             f"{setup.observation_space}; use 'shaped' / 'unshaped'")
    if setup.pmax_bounded == 0.0:
        raise ValueError(f"bad task: {setup.spec!r} cannot be satisfied on {env_id} "
                         "(Pmax = 0): there is nothing to learn")
    dist_ref = distance if isinstance(distance, str) else setup.distance
    seeds = [s % (2**31) for s in job_seeds(seed, int(runs))]
    configs = []
    settings = {}
    for name in names:
        st = _variant_settings(name, float(gamma), alpha, beta, epsilon, int(n_envs),
                               features, isinstance(setup.observation_space, spaces.Box),
                               setup.horizon)
        settings[name] = st
        for r in range(int(runs)):
            configs.append({
                "factory": setup.factory, "algorithm": st["algorithm"], "shaped": st["shaped"],
                "distance": dist_ref if st["shaped"] else None,
                "batched": setup.distance_batched, "gamma": float(gamma),
                "learner": st["learner"], "n_envs": int(n_envs), "features": features,
                "iterations": int(iterations),
                "max_steps": max_steps, "eval_episodes": int(eval_episodes),
                "eval_seed": 10_000 + r, "seed": seeds[r]})
    results = sweep(_env_job, configs, executor=executor, progress=progress,
                    raise_on_error=True, desc="compare --env")
    # blocks recorded: at most `iterations`; fewer when max_steps ended every run earlier
    n_blocks = max(1, min(int(iterations), max(len(r["success_rate"]) for r in results)))
    variants_out: dict[str, Any] = {}
    sps: dict[str, list[float]] = {}
    for i, name in enumerate(names):
        rows = results[i * int(runs):(i + 1) * int(runs)]
        st = settings[name]
        desc = {"learner": "ltlrl.learners.learn_env", "algorithm": st["algorithm"],
                "potential": ("DistancePotential (Eq. 4.33 on the distance)" if st["shaped"]
                              else None),
                "hyperparameters": st["hyperparameters"], "eval_episodes": int(eval_episodes),
                "steps_per_second": [r["steps_per_second"] for r in rows]}
        greedy = np.array([r["greedy_success"] for r in rows])
        variants_out[name] = VariantResult(
            mean_return=_pad([r["mean_return"] for r in rows], n_blocks),
            success_rate=_pad([r["success_rate"] for r in rows], n_blocks),
            violation_rate=_pad([r["violation_rate"] for r in rows], n_blocks),
            first_success=[r["first_success"] for r in rows],
            final_success_probability=greedy, final_greedy_success_probability=greedy,
            final_value=None, steps=np.array([r["steps"] for r in rows]),
            seconds=np.array([r["seconds"] for r in rows]), description=desc,
            horizon=setup.horizon)
        sps[name] = desc["steps_per_second"]
    known = setup.pmax is not None
    result = ComparisonResult(
        spec=setup.spec, map=None, pmax=setup.pmax if known else 1.0, runs=int(runs),
        iterations=n_blocks, seed=int(seed), variants=variants_out,
        semantics="finite", reward={"accept": 1.0, "violation": "terminate"},
        pmax_bounded=setup.pmax_bounded if known else None,
        horizon=setup.horizon if known else None,
        backend=getattr(setup.automaton, "backend", None))
    run = EnvComparisonRun(result=result, setup=setup, files=(), seconds=0.0,
                           steps_per_second=sps)
    files: list[Path] = []
    if out is not None:
        details = result.to_dict()
        details.pop("map")
        details.update(env=setup.env_id, env_kwargs=setup.env_kwargs,
                       pmax=setup.pmax, pmax_bounded=setup.pmax_bounded,
                       pmax_source=setup.pmax_source, horizon=setup.horizon,
                       max_steps=max_steps)
        import warnings

        with warnings.catch_warnings():  # runs cut short by max_steps leave NaN blocks
            warnings.simplefilter("ignore", RuntimeWarning)
            files = write_comparison_files(out, env_results_schema(run), details, result,
                                           title=f"{setup.env_id}: {setup.spec}")
    return EnvComparisonRun(result=result, setup=setup, files=tuple(files),
                            seconds=time.perf_counter() - t0, steps_per_second=sps)
