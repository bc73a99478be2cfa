"""``ltlrl run EXPERIMENT.toml``: run an experiment file and write a self-contained folder.

The output folder (default ``results/runs/<name>``; checked before any work, see
:func:`ltlrl.experiments.files.check_output_folder`) holds everything needed to repeat the
run exactly:

- ``config.json`` -- the resolved configuration (:meth:`ExperimentConfig.to_dict`: the map
  inlined, every default made explicit), plus the ltlrl version, Python/numpy versions, the
  executor and the time;
- ``config.toml`` -- the same configuration as an experiment file:
  ``ltlrl run OUT/config.toml`` repeats the run;
- ``VERSION`` -- the ltlrl version, on one line;
- ``results.json`` (exactly the schema ``ltlrl compare`` writes),
  ``details.json`` (the full comparison result: rewards, hyperparameters, timings),
  ``learning_curves.png`` (mean and 10-90% band over runs, as thesis Fig. 4.3) and
  ``summary.txt``.  The world, the product, Pmax and the variants' critic functions are
  those of :mod:`ltlrl.experiments.comparison` (``ltlrl compare``), and the runs go
  through :func:`ltlrl.learners.compare`.

Every stochastic part derives from ``config.seed``; a run does not depend on the executor.
Files are written atomically (a temporary file moved into place), so an interrupted run
leaves no truncated JSON. A dry run (``ltlrl run --dry-run``) checks everything and writes
nothing. A run refuses an output folder that holds the experiment file it reads (``ltlrl run
results/runs/chapter4/config.toml`` would overwrite its own input): pass another ``--out``.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ltlrl.experiments.config import ExperimentConfig, ExperimentConfigError, load_experiment

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import ProductMDP

__all__ = ["RunOutput", "build_task", "make_variants", "run_experiment",
           "write_resolved_config", "default_output_folder", "OUTPUT_FILES"]

#: The files a run writes into its output folder.
OUTPUT_FILES = ("config.json", "config.toml", "VERSION", "results.json", "details.json",
                "learning_curves.png", "summary.txt")


@dataclass(frozen=True)
class RunOutput:
    """What :func:`run_experiment` wrote: the folder, the files, and the comparison result
    (``None`` for a dry run, which writes no file: ``files`` is empty and ``plan`` says what
    a run would do)."""

    out: Path
    files: tuple[Path, ...]
    result: Any = None
    plan: str = ""

    def summary(self) -> str:
        if self.result is None and not self.files:
            return (f"{self.plan}\n" if self.plan else "") + (
                f"dry run: the experiment file is valid; nothing written (a run would write "
                f"to {self.out})")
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
    """Write ``config.json``, ``config.toml`` and ``VERSION`` into ``out`` (created), each
    atomically."""
    from ltlrl.experiments.files import write_text_atomic

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    env = _environment(executor)
    data = {"experiment": config.to_dict(), "environment": env}
    files = (out / "config.json", out / "config.toml", out / "VERSION")
    write_text_atomic(files[0], json.dumps(data, indent=2) + "\n")
    write_text_atomic(files[1], f"# ltlrl {env['ltlrl_version']}, {env['created']}\n"
                      + config.to_toml())
    write_text_atomic(files[2], env["ltlrl_version"] + "\n")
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


def make_variants(config: ExperimentConfig, product: ProductMDP) -> list:
    """The :class:`ltlrl.learners.Variant` objects of an experiment, each checked by building
    its learner once on ``product`` (so that a bad hyperparameter value is reported with the
    file and the variant before any run starts)."""
    from ltlrl.experiments.comparison import product_critic, thesis_critic
    import numpy as np

    from ltlrl.learners import TaskReward, Variant
    from ltlrl.learners.registry import learner_spec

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
            agent = learner_spec(learner).build(product, reward, None, None,
                                                np.random.default_rng(0), params)
            agent.train(0, progress=False)  # validates every value before any run
        except (ValueError, TypeError) as exc:
            raise ExperimentConfigError(f"{where}: [variants.{name}]: {exc}") from None
        variants.append(variant)
    return variants


def default_output_folder(config: ExperimentConfig) -> Path:
    """``results/runs/<name>``: the output folder of a run without ``out``.

    (Not ``results/<name>``: ``ltlrl reproduce chapter4`` writes ``results/chapter4``, and the
    example experiment is named ``chapter4``.)"""
    return Path("results") / "runs" / config.name


def _check_not_own_input(config: ExperimentConfig, out: Path) -> None:
    """Refuse an output folder in which the run would overwrite the file it reads."""
    if config.path is None or config.path.name not in OUTPUT_FILES:
        return
    try:
        same = config.path.resolve().parent == out.resolve()
    except OSError:  # pragma: no cover - unresolvable paths cannot be the same
        return
    if same:
        raise ExperimentConfigError(
            f"{config.path}: Expected an output folder other than the one holding the "
            f"experiment file, got {str(out)!r} (the run would overwrite "
            f"{config.path.name} while reading it); pass another --out, e.g. "
            f"--out {out}-repeat")


def run_experiment(experiment: ExperimentConfig | str | Path, *, out: str | Path | None = None,
                   executor: Any = None, progress: bool = True,
                   dry_run: bool = False) -> RunOutput:
    """Run an experiment (an :class:`ExperimentConfig` or the path of its TOML file).

    ``out`` defaults to :func:`default_output_folder` (``results/runs/<name>``); it is
    checked before any work (an existing file, a path under a file, a folder without write
    permission, or the folder holding the experiment file itself are refused).
    ``executor`` is any specification accepted by
    :func:`ltlrl.experiments.sweep.resolve_executor` (default: a local process pool).  With
    ``dry_run`` nothing is written: the world, the task, the product and every variant's
    learner are built (so that every error shows up before any learning) and the returned
    :class:`RunOutput` has no files.  A run writes ``config.json`` / ``config.toml`` /
    ``VERSION``, ``results.json`` (the schema of
    :meth:`ltlrl.learners.ComparisonResult.to_dict`), ``details.json``,
    ``learning_curves.png`` (thesis Fig. 4.3) and ``summary.txt``, each atomically.
    """
    from ltlrl.experiments.files import check_output_folder

    config = experiment if isinstance(experiment, ExperimentConfig) else load_experiment(
        experiment)
    out = Path(out) if out is not None else default_output_folder(config)
    check_output_folder(out)
    _check_not_own_input(config, out)
    from ltlrl.learners import compare

    setup = build_task(config)
    variants = make_variants(config, setup.product)
    if dry_run:
        plan = (f"{config.name}: {config.spec!r} ({config.semantics} semantics), Pmax = "
                f"{setup.pmax:.4f}; variants {', '.join(config.variants)}; {config.runs} "
                f"run{'s' if config.runs != 1 else ''} x {config.iterations} "
                f"iteration{'s' if config.iterations != 1 else ''}, seed {config.seed}")
        return RunOutput(out, (), None, plan)
    files = write_resolved_config(config, out, executor=executor)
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
    """``results.json`` (exactly the schema of ``ltlrl compare``), ``details.json``
    (the full comparison result), ``learning_curves.png`` and ``summary.txt``."""
    from ltlrl.experiments.comparison import results_schema
    from ltlrl.experiments.files import atomic_path, write_text_atomic

    results = write_text_atomic(out / "results.json",
                                json.dumps(results_schema(result), indent=1) + "\n")
    with atomic_path(out / "details.json") as tmp:
        result.save_json(tmp)
    with atomic_path(out / "learning_curves.png") as tmp:
        result.plot(tmp, title=title)
    summary = write_text_atomic(out / "summary.txt", result.summary() + "\n")
    return (results, out / "details.json", out / "learning_curves.png", summary)
