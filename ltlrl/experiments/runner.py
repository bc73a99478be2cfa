"""``ltlrl run EXPERIMENT.toml``: run an experiment file and write a self-contained folder.

The output folder holds everything needed to repeat the run exactly:

- ``config.json`` -- the resolved configuration (:meth:`ExperimentConfig.to_dict`: the map
  inlined, every default made explicit), plus the ltlrl version, Python/numpy versions, the
  executor and the time;
- ``config.toml`` -- the same configuration as an experiment file:
  ``ltlrl run OUT/config.toml`` repeats the run;
- ``VERSION`` -- the ltlrl version, on one line;
- ``results.json`` (exactly the issue-4 schema, as ``ltlrl compare`` writes it),
  ``details.json`` (the full comparison result: rewards, hyperparameters, timings),
  ``learning_curves.png`` (mean and 10-90% band over runs, as thesis Fig. 4.3) and
  ``summary.txt``.  The world, the product, Pmax and the variants' critic functions are
  those of :mod:`ltlrl.experiments.comparison` (``ltlrl compare``), and the runs go
  through :func:`ltlrl.learners.compare`.

Every stochastic part derives from ``config.seed``; a run does not depend on the executor.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ltlrl.experiments.config import ExperimentConfig, ExperimentConfigError, load_experiment

__all__ = ["RunOutput", "build_task", "make_variants", "run_experiment",
           "write_resolved_config"]


@dataclass(frozen=True)
class RunOutput:
    """What :func:`run_experiment` wrote: the folder, the files, and the comparison result
    (``None`` for a dry run)."""

    out: Path
    files: tuple[Path, ...]
    result: Any = None

    def summary(self) -> str:
        lines = [] if self.result is None else [self.result.summary()]
        lines.append(f"output folder: {self.out}")
        lines += [f"wrote {f}" for f in self.files]
        return "\n".join(lines)


def _environment(executor: Any) -> dict[str, Any]:
    import numpy
    import scipy

    import ltlrl

    return {
        "ltlrl_version": ltlrl.__version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "platform": platform.platform(),
        "executor": executor if isinstance(executor, str) or executor is None
        else type(executor).__name__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def write_resolved_config(config: ExperimentConfig, out: str | Path, *,
                          executor: Any = None) -> tuple[Path, ...]:
    """Write ``config.json``, ``config.toml`` and ``VERSION`` into ``out`` (created)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env = _environment(executor)
    data = {"experiment": config.to_dict(), "environment": env}
    files = (out / "config.json", out / "config.toml", out / "VERSION")
    files[0].write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    files[1].write_text(f"# ltlrl {env['ltlrl_version']}, {env['created']}\n"
                        + config.to_toml(), encoding="utf-8")
    files[2].write_text(env["ltlrl_version"] + "\n", encoding="utf-8")
    return files


def build_task(config: ExperimentConfig):
    """The world, automaton, product and Pmax of an experiment
    (:func:`ltlrl.experiments.comparison.build_task`, the same as ``ltlrl compare``).

    The product is composed with ``violation="stay"`` when the reward lets the agent cross
    violations (``[reward] violation = "penalty"``, the thesis's soft obstacles), otherwise
    with ``"sink"``; Pmax comes from :func:`ltlrl.product.max_satisfaction` with the
    experiment's semantics.  Returns a ``TaskSetup`` (``grid, mdp, automaton, product, pmax,
    spec, map_text, unknown_atoms``).
    """
    from ltlrl.experiments.comparison import build_task as _build_task

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # unknown atoms: warned when loading
        return _build_task(config.world.build(), config.spec,
                           violation=config.reward["violation"], semantics=config.semantics)


def _comparison():
    """The comparison entry point, or an ImportError saying what is missing."""
    try:
        from ltlrl.learners import compare
    except ImportError as exc:  # pragma: no cover - present since issue 4
        raise ImportError(
            "ltlrl run needs ltlrl.learners.compare (issue 4), which this installation does "
            "not provide; use --dry-run to check the experiment file and write the resolved "
            "configuration") from exc
    return compare


def make_variants(config: ExperimentConfig, product: Any) -> list:
    """The :class:`ltlrl.learners.Variant` objects of an experiment, each checked by building
    its learner once on ``product`` (so that a bad hyperparameter value is reported with the
    file and the variant before any run starts)."""
    from ltlrl.experiments.comparison import product_critic, thesis_critic
    from ltlrl.learners import QLearning, TaskReward, Variant, reinforce
    from ltlrl.learners.actor_critic import ActorCritic

    # The same critic functions as ``ltlrl compare``: a variant of an experiment file and the
    # variant of the same name of ``ltlrl compare`` give the same runs from the same seeds.
    values = {"zero": None, "thesis": thesis_critic, "product": product_critic}

    where = str(config.path) if config.path is not None else "<experiment>"
    reward = TaskReward(**config.reward)
    variants = []
    for name, params in config.variants.items():
        params = dict(params)
        learner = params.pop("learner")
        critic = params.pop("critic_init")
        potential = params.pop("potential")
        try:
            variant = Variant(name=name, learner=learner, critic_init=values[critic],
                              potential=values[potential], reward=reward,
                              hyperparameters=params)
            if learner == "actor_critic":
                ActorCritic(product, reward, seed=0, **params)
            elif learner == "q_learning":
                QLearning(product, reward, seed=0, **params)
            else:
                reinforce(product, reward, iterations=0, seed=0, progress=False, **params)
        except (ValueError, TypeError) as exc:
            raise ExperimentConfigError(f"{where}: [variants.{name}]: {exc}") from None
        variants.append(variant)
    return variants


def run_experiment(experiment: ExperimentConfig | str | Path, *, out: str | Path | None = None,
                   executor: Any = None, progress: bool = True,
                   dry_run: bool = False) -> RunOutput:
    """Run an experiment (an :class:`ExperimentConfig` or the path of its TOML file).

    ``out`` defaults to ``results/<name>``.  ``executor`` is any specification accepted by
    :func:`ltlrl.experiments.sweep.resolve_executor` (default: a local process pool).  With
    ``dry_run`` only the resolved configuration is written (after the world, the task, the
    product and every variant's learner have been built, so that every error shows up
    before any learning).  Writes ``results.json`` (the issue-4 schema of
    :meth:`ltlrl.learners.ComparisonResult.to_dict`), ``learning_curves.png`` (thesis
    Fig. 4.3) and ``summary.txt`` besides the configuration files.
    """
    config = experiment if isinstance(experiment, ExperimentConfig) else load_experiment(
        experiment)
    out = Path(out) if out is not None else Path("results") / config.name
    compare = _comparison()
    setup = build_task(config)
    variants = make_variants(config, setup.product)
    files = write_resolved_config(config, out, executor=executor)
    if dry_run:
        return RunOutput(out, files, None)
    from ltlrl.experiments.sweep import executor_scope
    from ltlrl.learners import TaskReward

    with executor_scope(executor, n_jobs=config.runs * len(variants)) as ex:
        result = compare(setup.product, variants, runs=config.runs,
                         iterations=config.iterations, seed=config.seed, executor=ex,
                         reward=TaskReward(**config.reward), pmax=setup.pmax,
                         spec=config.spec, map=setup.map_text, semantics=config.semantics,
                         progress=progress)
    written = _save_result(result, out, title=f"{config.name}: {config.spec} "
                                              f"({config.semantics} semantics)")
    return RunOutput(out, files + written, result)


def _save_result(result: Any, out: Path, *, title: str) -> tuple[Path, ...]:
    """``results.json`` (exactly the issue-4 schema, as ``ltlrl compare``), ``details.json``
    (the full comparison result), ``learning_curves.png`` and ``summary.txt``."""
    from ltlrl.experiments.comparison import results_schema

    results = out / "results.json"
    results.write_text(json.dumps(results_schema(result), indent=1) + "\n", encoding="utf-8")
    summary = out / "summary.txt"
    summary.write_text(result.summary() + "\n", encoding="utf-8")
    return (results, result.save_json(out / "details.json"),
            result.plot(out / "learning_curves.png", title=title), summary)
