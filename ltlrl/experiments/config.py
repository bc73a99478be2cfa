"""Experiment files: a TOML description of a learning comparison, loaded and validated.

An experiment file names the world, the task, the reward, the learner variants with their
hyperparameters, and the budget (runs, iterations, seed).  ``ltlrl run EXPERIMENT.toml``
runs it (see :mod:`ltlrl.experiments.runner`) and writes the *resolved* configuration next
to the results, so that a run can be repeated exactly from its output folder alone.

Format (every key except ``variants`` is optional; ``examples/chapter4.toml`` is a complete
example)::

    name = "chapter4"          # label of the experiment (default: the file's stem); it
                               # names the output folder: letters, digits and _ . + -
    runs = 20                  # independent runs per variant
    iterations = 200           # learner iterations per run
    seed = 2026                # root seed; run seeds derive from it

    [world]                    # exactly one of builtin / map / ascii (default: chapter4)
    builtin = "chapter4"       # a built-in world, see BUILTIN_WORLDS
    # map = "maps/office.txt"  # an ASCII map file, relative to this TOML file
    # ascii = '''...'''        # an inline ASCII map
    slip = 0.1                 # slip probability of the grid
    # [world.legend]           # extra map characters: atom lists or "free"/"start"/"wall"
    # k = ["key"]

    [task]
    spec = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"   # default: the built-in world's task
    semantics = "finite"       # "finite" (LTLf, the task read over the episode) or "infinite"

    [reward]                   # ltlrl.learners.TaskReward
    accept = 10.0
    violation = "terminate"    # or "penalty" (soft obstacles; the product uses violation="stay")
    penalty = 0.0
    step = 0.0

    [learner]                  # hyperparameters shared by every variant
    gamma = 0.95

    [variants.shaped]          # one table per variant: its own hyperparameters, which
    critic_init = "thesis"     # override [learner]
    [variants.unshaped]
    critic_init = "zero"

``variants`` may also be a list of names (``variants = ["shaped", "unshaped"]``) that the
comparison machinery knows with its default settings.

Every problem is reported as an :class:`ExperimentConfigError` (a ``ValueError``) naming the
file, the key and what was expected, e.g.
``chapter4.toml: [task] semantics: Expected "finite" or "infinite", got "finte"``.
Loading never executes code and never unpickles anything (TOML via :mod:`tomllib`).

This module holds the schema (:class:`WorldConfig`, :class:`ExperimentConfig`) and the
loading; the typed checks are in :mod:`ltlrl.experiments.config_validation`, the learner
variants (presets, hyperparameters from the learner registry) in
:mod:`ltlrl.experiments.config_variants`, the TOML writer in
:mod:`ltlrl.experiments.toml_writer` (all public names are re-exported here).
"""

from __future__ import annotations

import copy
import re
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ltlrl.experiments.config_validation import (_NAME_RE, ExperimentConfigError, _type_name,
                                                 _Validator)
from ltlrl.experiments.config_variants import VARIANT_PRESETS, parse_variants
from ltlrl.experiments.comparison import DEFAULT_ITERATIONS as _COMPARISON_ITERATIONS
from ltlrl.experiments.toml_writer import dump_toml

__all__ = [
    "BUILTIN_WORLDS",
    "VARIANT_PRESETS",
    "ExperimentConfig",
    "ExperimentConfigError",
    "WorldConfig",
    "dump_toml",
    "load_experiment",
    "parse_experiment",
]

#: Built-in worlds: name -> (module, map constant, task constant).  Resolved lazily.
BUILTIN_WORLDS: dict[str, tuple[str, str, str]] = {
    "chapter4": ("ltlrl.envs.chapter4", "CHAPTER4_MAP", "CHAPTER4_TASK"),
}

_TOP_KEYS = {"name", "description", "runs", "iterations", "seed", "world", "task", "reward",
             "learner", "variants"}
_WORLD_KEYS = {"builtin", "map", "ascii", "slip", "legend"}
_TASK_KEYS = {"spec", "semantics"}
_REWARD_KEYS = {"accept", "violation", "penalty", "step"}
_SEMANTICS = ("finite", "infinite")
_VIOLATIONS = ("terminate", "penalty")

DEFAULT_RUNS = 20
DEFAULT_ITERATIONS = _COMPARISON_ITERATIONS  # one default, in ltlrl.experiments.comparison
DEFAULT_SEED = 0


# ----------------------------------------------------------------------------- data
@dataclass(frozen=True)
class WorldConfig:
    """The world of an experiment.

    ``source`` is ``"builtin:<name>"``, the resolved path of the map file, or ``"inline"``;
    ``ascii`` always holds the map text actually used (so the resolved configuration does not
    depend on the file still existing).
    """

    source: str = field(compare=False)
    ascii: str
    slip: float = 0.1
    legend: Mapping[str, Any] | None = None
    builtin: str | None = field(default=None, compare=False)

    def build(self):
        """The :class:`ltlrl.envs.GridWorld` of this configuration."""
        from ltlrl.envs import GridWorld

        legend = None if self.legend is None else {
            k: (v if isinstance(v, str) else tuple(v)) for k, v in self.legend.items()}
        return GridWorld.from_ascii(self.ascii, legend=legend, slip=self.slip)


@dataclass(frozen=True)
class ExperimentConfig:
    """A validated experiment (see the module docstring for the file format).

    ``variants`` maps each variant name to its hyperparameters with the ``[learner]``
    defaults already merged in (variant keys win); ``learner`` keeps the shared defaults as
    written.  ``path`` is the file it came from (``None`` for an in-memory dict).
    """

    name: str
    world: WorldConfig
    spec: str
    semantics: str
    reward: Mapping[str, Any]
    learner: Mapping[str, Any]
    variants: Mapping[str, Mapping[str, Any]]
    runs: int
    iterations: int
    seed: int
    description: str = ""
    path: Path | None = field(default=None, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The resolved configuration as plain JSON-able data.

        Loading it back with :func:`parse_experiment` gives an equal configuration: the map
        is inlined as ``world.ascii``, the run budget and the seed are explicit.
        """
        world: dict[str, Any] = {"ascii": self.world.ascii, "slip": self.world.slip}
        if self.world.legend:
            world["legend"] = {k: (v if isinstance(v, str) else list(v))
                               for k, v in self.world.legend.items()}
        out: dict[str, Any] = {
            "name": self.name,
            "runs": self.runs,
            "iterations": self.iterations,
            "seed": self.seed,
            "world": world,
            "task": {"spec": self.spec, "semantics": self.semantics},
            "reward": dict(self.reward),
            "learner": dict(self.learner),
            "variants": {name: dict(params) for name, params in self.variants.items()},
        }
        if self.description:
            out["description"] = self.description
        out["source"] = {"world": self.world.source,
                         "file": None if self.path is None else str(self.path)}
        return copy.deepcopy(out)

    def to_toml(self) -> str:
        """The resolved configuration as a TOML experiment file (loadable by ``ltlrl run``)."""
        data = self.to_dict()
        source = data.pop("source")
        header = [f"# Resolved experiment {self.name!r}"]
        if source["file"]:
            header.append(f"# from {source['file']}")
        header.append(f"# world: {source['world']}")
        return "\n".join(header) + "\n\n" + dump_toml(data)


# ----------------------------------------------------------------------------- loading
def load_experiment(path: str | Path) -> ExperimentConfig:
    """Read and validate an experiment TOML file (relative map paths are resolved against
    the file's folder)."""
    path = Path(path)
    if not path.is_file():
        what = ("a folder" if path.is_dir() else "not a regular file" if path.exists()
                else "no such file")
        raise FileNotFoundError(f"Expected an experiment TOML file, got {str(path)!r} "
                                f"({what})")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentConfigError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ExperimentConfigError(f"{path}: Expected an experiment file, got TOML nested "
                                    f"too deeply to read (arrays or tables inside each other "
                                    f"thousands of levels deep)") from None
    except UnicodeDecodeError as exc:
        raise ExperimentConfigError(f"{path}: Expected UTF-8 text, got {exc.reason} at byte "
                                    f"{exc.start}") from None
    return parse_experiment(data, path=path)


def parse_experiment(data: Mapping[str, Any], *, path: str | Path | None = None,
                     base_dir: str | Path | None = None) -> ExperimentConfig:
    """Validate an experiment given as a dict (the parsed TOML).

    ``path`` names the file in error messages; relative map paths are resolved against
    ``base_dir`` (default: the folder of ``path``, else the current directory).
    """
    path = None if path is None else Path(path)
    where = str(path) if path is not None else "<experiment>"
    base = Path(base_dir) if base_dir is not None else (
        path.parent if path is not None else Path.cwd())
    v = _Validator(where)
    if not isinstance(data, Mapping):
        raise ExperimentConfigError(f"{where}: Expected a table of settings, got "
                                    f"{type(data).__name__}")
    v.unknown_keys(data, _TOP_KEYS, "")

    name = _experiment_name(data, path, v)
    description = v.string(data, "description", "", default="")
    runs = v.integer(data, "runs", "", default=DEFAULT_RUNS, minimum=1)
    iterations = v.integer(data, "iterations", "", default=DEFAULT_ITERATIONS, minimum=1)
    seed = v.integer(data, "seed", "", default=DEFAULT_SEED, minimum=0)

    world_data = v.table(data, "world", "")
    world = _parse_world(world_data, v, base)

    task = v.table(data, "task", "")
    v.unknown_keys(task, _TASK_KEYS, "task")
    default_spec = _builtin_task(world.builtin) if world.builtin else None
    spec = v.string(task, "spec", "task", default=default_spec)
    if spec is None:
        raise ExperimentConfigError(
            f"{where}: [task] spec: Expected an LTL formula (required unless the world is "
            f"built-in), got nothing")
    _check_spec(spec, v)
    semantics = v.choice(task, "semantics", "task", _SEMANTICS, default="finite")

    reward_data = v.table(data, "reward", "")
    v.unknown_keys(reward_data, _REWARD_KEYS, "reward")
    reward = {
        "accept": v.number(reward_data, "accept", "reward", default=10.0),
        "violation": v.choice(reward_data, "violation", "reward", _VIOLATIONS,
                              default="terminate"),
        "penalty": v.number(reward_data, "penalty", "reward", default=0.0),
        "step": v.number(reward_data, "step", "reward", default=0.0),
    }

    learner = v.params(v.table(data, "learner", ""), "learner")
    variants = parse_variants(data, v, learner)

    config = ExperimentConfig(name=name, world=world, spec=spec, semantics=semantics,
                              reward=reward, learner=learner, variants=variants, runs=runs,
                              iterations=iterations, seed=seed, description=description,
                              path=path)
    _warn_unknown_atoms(config, v)
    return config


def _experiment_name(data: Mapping[str, Any], path: Path | None, v: _Validator) -> str:
    """The experiment's name: it names the output folder (``results/runs/<name>``), so it
    must be one plain folder name (no ``/``, ``..`` or absolute path that would write
    elsewhere). Without a ``name`` key: the file's stem, with other characters as ``_``."""
    if "name" in data:
        name = v.string(data, "name", "")
        if not _NAME_RE.match(name) or name in (".", ".."):
            v.fail("", "name", "a name of letters, digits and _ . + - starting with a letter "
                               "or digit (it names the output folder)", name)
        return name
    if path is None:
        return "experiment"
    stem = re.sub(r"[^A-Za-z0-9_.+-]", "_", path.stem).lstrip("_.+-")
    return stem or "experiment"


def _parse_world(data: Mapping[str, Any], v: _Validator, base: Path) -> WorldConfig:
    v.unknown_keys(data, _WORLD_KEYS, "world")
    given = [k for k in ("builtin", "map", "ascii") if k in data]
    if len(given) > 1:
        raise ExperimentConfigError(
            f"{v.where}: [world]: Expected exactly one of builtin, map or ascii, got "
            f"{', '.join(given)}")
    slip = v.number(data, "slip", "world", default=0.1)
    if not 0.0 <= slip <= 1.0:
        raise ExperimentConfigError(f"{v.where}: [world] slip: Expected a probability in "
                                    f"[0, 1], got {slip}")
    legend = _parse_legend(data.get("legend"), v)
    builtin: str | None = None
    if "map" in data:
        rel = v.string(data, "map", "world")
        map_path = (base / rel).resolve()
        if not map_path.is_file():
            what = "a folder" if map_path.is_dir() else (
                "not a regular file" if map_path.exists() else "which does not exist")
            raise ExperimentConfigError(
                f"{v.where}: [world] map: Expected an ASCII map file, got {rel!r} "
                f"(resolved to {map_path}, {what})")
        try:
            text = map_path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ExperimentConfigError(
                f"{v.where}: [world] map: Expected an ASCII map (UTF-8 text) in {map_path}, "
                f"got {exc.reason} at byte {exc.start}") from None
        source = str(map_path)
    elif "ascii" in data:
        text = v.string(data, "ascii", "world")
        source = "inline"
    else:
        builtin = v.choice(data, "builtin", "world", tuple(BUILTIN_WORLDS), default="chapter4")
        text = _builtin_map(builtin)
        source = f"builtin:{builtin}"
    world = WorldConfig(source=source, ascii=text, slip=slip, legend=legend, builtin=builtin)
    try:
        world.build()
    except ValueError as exc:
        what = {"map": f"map file {source}", "ascii": "ascii"}.get(
            next(iter(given), ""), f"builtin {builtin}")
        raise ExperimentConfigError(f"{v.where}: [world] {what}: {exc}") from None
    return world


def _parse_legend(raw: Any, v: _Validator) -> dict[str, Any] | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise ExperimentConfigError(f"{v.where}: [world] legend: Expected a table "
                                    f"{{character = [atoms] or \"free\"/\"start\"/\"wall\"}}, "
                                    f"got {_type_name(raw)}")
    legend: dict[str, Any] = {}
    for ch, val in raw.items():
        key = f"[world.legend] {ch!r}"
        if len(ch) != 1 or ch.isspace():
            raise ExperimentConfigError(f"{v.where}: {key}: Expected a single non-space "
                                        f"character as legend key, got {ch!r}")
        if isinstance(val, str):
            if val not in ("free", "start", "wall"):
                raise ExperimentConfigError(
                    f"{v.where}: {key}: Expected \"free\", \"start\", \"wall\" or a list of "
                    f"atom names, got {val!r}")
            legend[ch] = val
        elif isinstance(val, list) and all(isinstance(a, str) and a for a in val):
            legend[ch] = tuple(val)
        else:
            raise ExperimentConfigError(f"{v.where}: {key}: Expected a list of atom names, "
                                        f"got {val!r}")
    return legend


def _builtin_module(name: str):
    import importlib

    module, map_attr, task_attr = BUILTIN_WORLDS[name]
    return importlib.import_module(module), map_attr, task_attr


def _builtin_map(name: str) -> str:
    module, map_attr, _ = _builtin_module(name)
    return getattr(module, map_attr)


def _builtin_task(name: str) -> str:
    module, _, task_attr = _builtin_module(name)
    return getattr(module, task_attr)


def _check_spec(spec: str, v: _Validator) -> None:
    try:
        from ltlrl.ltl import parse
    except ImportError:  # pragma: no cover - the ltl stage is always present when released
        return
    try:
        parse(spec)
    except ValueError as exc:
        reason, position = getattr(exc, "reason", None), getattr(exc, "position", None)
        one_line = (f"{reason} at position {position} of the formula {spec!r}"
                    if reason is not None and position is not None else " ".join(str(exc).split()))
        raise ExperimentConfigError(f"{v.where}: [task] spec: {one_line}") from None


def _warn_unknown_atoms(config: ExperimentConfig, v: _Validator) -> None:
    try:
        from ltlrl.ltl import parse
        atoms = set(parse(config.spec).atoms)
    except (ImportError, ValueError, AttributeError):  # pragma: no cover
        return
    missing = sorted(atoms - set(config.world.build().atoms))
    if missing:
        warnings.warn(f"{v.where}: [task] spec: atom(s) {', '.join(missing)} label no cell of "
                      f"the world ({config.world.source})", UserWarning, stacklevel=3)
