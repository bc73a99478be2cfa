"""``ltlrl run EXPERIMENT.toml``: run an experiment file and write a self-contained folder.

The output folder holds everything needed to repeat the run exactly:

- ``config.json`` -- the resolved configuration (:meth:`ExperimentConfig.to_dict`: the map
  inlined, every default made explicit), plus the ltlrl version, Python/numpy versions, the
  executor and the time;
- ``config.toml`` -- the same configuration as an experiment file:
  ``ltlrl run OUT/config.toml`` repeats the run;
- ``VERSION`` -- the ltlrl version, on one line;
- ``results.json`` (the issue-4 schema), ``learning_curves.png`` (mean and 10-90% band
  over runs, as thesis Fig. 4.3) and ``summary.txt`` -- from :func:`ltlrl.learners.compare`.

Every stochastic part derives from ``config.seed``; a run does not depend on the executor.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ltlrl.experiments.config import ExperimentConfig, ExperimentConfigError, load_experiment

__all__ = ["RunOutput", "build_product", "make_variants", "run_experiment",
           "write_resolved_config"]


@dataclass(frozen=True)
class RunOutput:
    """What :func:`run_experiment` wrote: the folder, the files, and the comparison result
    (``None`` for a dry run)."""

    out: Path
    files: tuple[Path, ...]
    result: Any = None

    def summary(self) -> str:
        lines = [f"output folder: {self.out}"]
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


def build_product(config: ExperimentConfig):
    """The labelled grid MDP, the automaton and the product MDP of an experiment.

    The product is composed with ``violation="stay"`` when the reward lets the agent cross
    violations (``[reward] violation = "penalty"``, the thesis's soft obstacles), otherwise
    with ``"sink"``.  Returns ``(grid, mdp, automaton, product)``.
    """
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    grid = config.world.build()
    mdp = grid.to_mdp()
    automaton = translate(config.spec, semantics=config.semantics)
    violation = "stay" if config.reward["violation"] == "penalty" else "sink"
    product = compose(mdp, automaton, violation=violation)
    return grid, mdp, automaton, product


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
    from ltlrl.learners import QLearning, TaskReward, Variant, reinforce
    from ltlrl.learners.actor_critic import ActorCritic

    where = str(config.path) if config.path is not None else "<experiment>"
    reward = TaskReward(**config.reward)
    variants = []
    for name, params in config.variants.items():
        params = dict(params)
        learner = params.pop("learner")
        critic = params.pop("critic_init")
        potential = params.pop("potential")
        try:
            variant = Variant(name=name, learner=learner, critic_init=critic,
                              potential=None if potential == "zero" else potential,
                              reward=reward, hyperparameters=params)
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
    _grid, _mdp, _automaton, product = build_product(config)
    variants = make_variants(config, product)
    files = write_resolved_config(config, out, executor=executor)
    if dry_run:
        return RunOutput(out, files, None)
    from ltlrl.experiments.sweep import executor_scope
    from ltlrl.learners import TaskReward

    with executor_scope(executor, n_jobs=config.runs * len(variants)) as ex:
        result = compare(product, variants, runs=config.runs, iterations=config.iterations,
                         seed=config.seed, executor=ex, reward=TaskReward(**config.reward),
                         spec=config.spec, map=config.world.ascii,
                         semantics=config.semantics, progress=progress)
    written = _save_result(result, out, title=f"{config.name}: {config.spec} "
                                              f"({config.semantics} semantics)")
    return RunOutput(out, files + written, result)


def _save_result(result: Any, out: Path, *, title: str) -> tuple[Path, ...]:
    """``results.json``, ``learning_curves.png`` and ``summary.txt`` of a comparison."""
    summary = out / "summary.txt"
    summary.write_text(result.summary() + "\n", encoding="utf-8")
    return (result.save_json(out / "results.json"),
            result.plot(out / "learning_curves.png", title=title), summary)
