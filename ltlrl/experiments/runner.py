"""``ltlrl run EXPERIMENT.toml``: run an experiment file and write a self-contained folder.

The output folder holds everything needed to repeat the run exactly:

- ``config.json`` -- the resolved configuration (:meth:`ExperimentConfig.to_dict`: the map
  inlined, every default made explicit), plus the ltlrl version, Python/numpy versions, the
  executor and the time;
- ``config.toml`` -- the same configuration as an experiment file:
  ``ltlrl run OUT/config.toml`` repeats the run;
- ``VERSION`` -- the ltlrl version, on one line;
- ``results.json`` and the figures (``learning_curves.png``, ...) -- written by the
  comparison machinery (:func:`ltlrl.learners.compare`, see issue 4).

Every stochastic part derives from ``config.seed``; a run does not depend on the executor.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ltlrl.experiments.config import ExperimentConfig, load_experiment

__all__ = ["RunOutput", "build_product", "run_experiment", "write_resolved_config"]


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
    except ImportError as exc:
        raise ImportError(
            "ltlrl run needs ltlrl.learners.compare (issue 4), which this installation does "
            "not provide yet; use --dry-run to check the experiment file and write the "
            "resolved configuration") from exc
    return compare


def run_experiment(experiment: ExperimentConfig | str | Path, *, out: str | Path | None = None,
                   executor: Any = None, progress: bool = True,
                   dry_run: bool = False) -> RunOutput:
    """Run an experiment (an :class:`ExperimentConfig` or the path of its TOML file).

    ``out`` defaults to ``results/<name>``.  ``executor`` is any specification accepted by
    :func:`ltlrl.experiments.sweep.resolve_executor` (default: a local process pool).  With
    ``dry_run`` only the resolved configuration is written (after the world, the task and
    the product have been built, so that every error shows up before any learning).
    """
    config = experiment if isinstance(experiment, ExperimentConfig) else load_experiment(
        experiment)
    out = Path(out) if out is not None else Path("results") / config.name
    compare = None if dry_run else _comparison()
    _grid, _mdp, _automaton, product = build_product(config)
    files = write_resolved_config(config, out, executor=executor)
    if dry_run:
        return RunOutput(out, files, None)
    from ltlrl.experiments.sweep import executor_scope

    with executor_scope(executor) as ex:
        result = compare(product, _variants_for_compare(config), runs=config.runs,
                         iterations=config.iterations, seed=config.seed, executor=ex)
    written = _save_result(result, out)
    return RunOutput(out, files + written, result)


def _variants_for_compare(config: ExperimentConfig) -> Mapping[str, Any]:
    """The variants in the form ``compare`` takes: ``{name: {hyperparameter: value}}`` with
    the reward settings of the experiment (the comparison machinery validates the keys)."""
    return {name: {**params, "reward": dict(config.reward)}
            for name, params in config.variants.items()}


def _save_result(result: Any, out: Path) -> tuple[Path, ...]:
    save = getattr(result, "save", None)
    if save is None:
        raise TypeError(f"Expected a comparison result with .save(folder), got "
                        f"{type(result).__name__}")
    written = save(out)
    if written is None:
        return tuple(sorted(p for p in out.iterdir() if p.name not in (
            "config.json", "config.toml", "VERSION")))
    return tuple(Path(p) for p in written)
