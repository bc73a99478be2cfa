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
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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

#: Variant names that need no table (``variants = ["shaped", "unshaped"]``), and the defaults
#: a ``[variants.<name>]`` table of that name starts from.
VARIANT_PRESETS: dict[str, dict[str, Any]] = {
    "shaped": {"learner": "actor_critic", "critic_init": "thesis"},
    "unshaped": {"learner": "actor_critic", "critic_init": "zero"},
    "product": {"learner": "actor_critic", "critic_init": "product"},
    "potential": {"learner": "actor_critic", "critic_init": "zero", "potential": "thesis"},
    "q-learning": {"learner": "q_learning", "critic_init": "zero"},
}
_STATE_VALUES = ("zero", "thesis", "product")  # critic_init / potential (shaping.critic_init)

_TOP_KEYS = {"name", "description", "runs", "iterations", "seed", "world", "task", "reward",
             "learner", "variants"}
_WORLD_KEYS = {"builtin", "map", "ascii", "slip", "legend"}
_TASK_KEYS = {"spec", "semantics"}
_REWARD_KEYS = {"accept", "violation", "penalty", "step"}
_SEMANTICS = ("finite", "infinite")
_VIOLATIONS = ("terminate", "penalty")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")

DEFAULT_RUNS = 20
DEFAULT_ITERATIONS = 200
DEFAULT_SEED = 0


class ExperimentConfigError(ValueError):
    """A problem in an experiment file; the message names the file and the key."""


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
    variants = _parse_variants(data, v, learner)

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


def _parse_variants(data: Mapping[str, Any], v: _Validator,
                    learner: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    if "variants" not in data:
        raise ExperimentConfigError(
            f"{v.where}: variants: Expected at least one learner variant, e.g. "
            f"[variants.shaped] with critic_init = \"thesis\", got none")
    raw = data["variants"]
    if isinstance(raw, list):
        if not raw or not all(isinstance(n, str) for n in raw):
            raise ExperimentConfigError(f"{v.where}: variants: Expected a non-empty list of "
                                        f"variant names or [variants.NAME] tables, got {raw!r}")
        raw = {n: {} for n in raw}
    elif not isinstance(raw, Mapping) or not raw:
        raise ExperimentConfigError(f"{v.where}: variants: Expected [variants.NAME] tables or "
                                    f"a list of names, got {_type_name(raw)} {raw!r}")
    _check_shared_learner_keys(learner, v)
    variants: dict[str, dict[str, Any]] = {}
    for name, params in raw.items():
        if not _NAME_RE.match(name):
            raise ExperimentConfigError(
                f"{v.where}: [variants.{name}]: Expected a variant name of letters, digits "
                f"and _ . + - (it names files and plot legends), got {name!r}")
        if not isinstance(params, Mapping):
            raise ExperimentConfigError(f"{v.where}: [variants] {name}: Expected a table of "
                                        f"hyperparameters, got {_type_name(params)}")
        own = v.params(params, f"variants.{name}")
        if not own and name not in VARIANT_PRESETS:
            raise ExperimentConfigError(
                f"{v.where}: variants: Expected a [variants.{name}] table or one of the preset "
                f"names {', '.join(VARIANT_PRESETS)}, got {name!r} without settings")
        variants[name] = _complete_variant(name, own, learner, v)
    return variants


def _hyperparameters() -> dict[str, set[str]]:
    """The hyperparameter names each registered learner accepts
    (:data:`ltlrl.learners.registry.LEARNER_REGISTRY`)."""
    from ltlrl.learners.registry import LEARNER_REGISTRY

    return {name: set(spec.hyperparameters) for name, spec in LEARNER_REGISTRY.items()}


def _check_shared_learner_keys(learner: Mapping[str, Any], v: _Validator) -> None:
    hyper = _hyperparameters()
    known = {"learner", "critic_init", "potential"}.union(*hyper.values())
    unknown = sorted(set(learner) - known)
    if unknown:
        close = _closest(unknown[0], known)
        raise ExperimentConfigError(
            f"{v.where}: [learner] {unknown[0]}: Expected a hyperparameter of some learner "
            f"({', '.join(sorted(known))}), got {', '.join(map(repr, unknown))}"
            + (f" (did you mean {close!r}?)" if close else ""))


def _learner_defaults(learner: str) -> tuple[set[str], dict[str, Any]]:
    """The hyperparameters ``learner`` takes and their default values (from the registry's
    signature of the learner, so that the resolved configuration spells out every value)."""
    from ltlrl.learners.registry import learner_spec

    spec = learner_spec(learner)
    return set(spec.hyperparameters), spec.defaults()


def _complete_variant(name: str, own: Mapping[str, Any], learner_defaults: Mapping[str, Any],
                      v: _Validator) -> dict[str, Any]:
    """One variant: preset < ``[learner]`` < its own table; every default made explicit.

    Keys of ``[learner]`` that this variant's learner does not take (e.g. ``epsilon`` for an
    actor-critic) are left out for it; unknown keys in its own table are an error.
    """
    from ltlrl.learners.registry import learner_names, learner_spec

    LEARNERS = learner_names()
    section = f"variants.{name}"
    preset = VARIANT_PRESETS.get(name, {})
    learner = own.get("learner", learner_defaults.get("learner", preset.get("learner",
                                                                             "actor_critic")))
    if learner not in LEARNERS:
        where = section if "learner" in own else "learner"
        v.fail(where, "learner", " or ".join(f'"{x}"' for x in LEARNERS), learner)
    allowed, defaults = _learner_defaults(learner)
    out: dict[str, Any] = {"learner": learner}
    for key in ("critic_init", "potential"):
        value = own.get(key, learner_defaults.get(key, preset.get(key, "zero")))
        if value not in _STATE_VALUES:
            where = section if key in own else "learner"
            v.fail(where, key, " or ".join(f'"{x}"' for x in _STATE_VALUES), value)
        out[key] = value
    if learner in LEARNERS and not learner_spec(learner).takes_critic \
            and out["critic_init"] != "zero":
        where = section if "critic_init" in own else "learner"
        v.fail(where, "critic_init", f'"zero" for learner "{learner}" (it has no critic)',
               out["critic_init"])
    structural = {"learner", "critic_init", "potential"}
    unknown = sorted(set(own) - structural - allowed)
    if unknown:
        raise ExperimentConfigError(
            f"{v.where}: [{section}] {unknown[0]}: Expected a hyperparameter of {learner} "
            f"({', '.join(sorted(allowed))}), got {', '.join(map(repr, unknown))}")
    hyper = dict(defaults)
    hyper.update({k: x for k, x in learner_defaults.items() if k in allowed})
    hyper.update({k: x for k, x in own.items() if k in allowed})
    out.update(sorted(hyper.items()))
    return out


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


# ----------------------------------------------------------------------------- validation
def _type_name(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return {bool: "a boolean", int: "an integer", float: "a float", str: "a string"}.get(
        type(value), type(value).__name__)


class _Validator:
    """Typed getters that raise :class:`ExperimentConfigError` naming file and key."""

    def __init__(self, where: str):
        self.where = where

    def _key(self, section: str, key: str) -> str:
        return f"[{section}] {key}" if section else key

    def fail(self, section: str, key: str, expected: str, got: Any) -> None:
        raise ExperimentConfigError(f"{self.where}: {self._key(section, key)}: Expected "
                                    f"{expected}, got {_type_name(got)} {got!r}")

    def unknown_keys(self, data: Mapping[str, Any], allowed: set[str], section: str) -> None:
        extra = sorted(set(data) - allowed)
        if extra:
            close = {k: _closest(k, allowed) for k in extra}
            hint = "; ".join(f"did you mean {close[k]!r} for {k!r}?" for k in extra if close[k])
            where = f"[{section}]" if section else "the top level"
            raise ExperimentConfigError(
                f"{self.where}: Unknown key(s) {', '.join(map(repr, extra))} in {where}; "
                f"expected some of {', '.join(sorted(allowed))}" + (f" ({hint})" if hint else ""))

    def table(self, data: Mapping[str, Any], key: str, section: str) -> Mapping[str, Any]:
        value = data.get(key, {})
        if not isinstance(value, Mapping):
            self.fail(section, key, f"a table [{key}]", value)
        return value

    def string(self, data, key, section, *, default: Any = ...) -> Any:
        if key not in data:
            if default is ...:
                self.fail(section, key, "a string", None)
            return default
        value = data[key]
        if not isinstance(value, str) or not value.strip():
            self.fail(section, key, "a non-empty string", value)
        return value

    def integer(self, data, key, section, *, default: int, minimum: int) -> int:
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            self.fail(section, key, f"an integer >= {minimum}", value)
        return value

    def number(self, data, key, section, *, default: float) -> float:
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
                value):
            self.fail(section, key, "a finite number", value)
        return float(value)

    def choice(self, data, key, section, options: tuple[str, ...], *, default: str) -> str:
        value = data.get(key, default)
        if value not in options:
            self.fail(section, key, " or ".join(f'"{o}"' for o in options), value)
        return value

    def params(self, data: Mapping[str, Any], section: str) -> dict[str, Any]:
        """Hyperparameters: identifiers mapped to strings, numbers, booleans or flat arrays."""
        out: dict[str, Any] = {}
        for key, value in data.items():
            if not key.isidentifier():
                raise ExperimentConfigError(f"{self.where}: [{section}] {key!r}: Expected a "
                                            f"hyperparameter name (an identifier), got {key!r}")
            ok = isinstance(value, (str, int, float, bool)) or (
                isinstance(value, list)
                and all(isinstance(x, (str, int, float, bool)) for x in value))
            if not ok:
                self.fail(section, key, "a string, number, boolean or flat array", value)
            if isinstance(value, float) and not math.isfinite(value):
                self.fail(section, key, "a finite number", value)
            out[key] = value
        return out


def _closest(word: str, options: set[str]) -> str | None:
    import difflib

    match = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.75)
    return match[0] if match else None


# ----------------------------------------------------------------------------- TOML output
def dump_toml(data: Mapping[str, Any]) -> str:
    """Serialise nested dicts of strings, numbers, booleans and arrays as TOML.

    Enough for experiment configurations (``None`` values are left out; TOML has no null).
    Multi-line strings are written as literal ``'''`` blocks when possible, so maps stay
    readable.  ``tomllib.loads(dump_toml(d))`` gives ``d`` back (without the ``None``s).
    """
    lines: list[str] = []
    _dump_table(data, [], lines)
    return "\n".join(lines).strip("\n") + "\n"


def _dump_table(data: Mapping[str, Any], prefix: list[str], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in data.items() if v is not None and not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in data.items() if isinstance(v, Mapping)]
    if prefix and (scalars or not tables):
        lines.append("")
        lines.append("[" + ".".join(_key(p) for p in prefix) + "]")
    for k, v in scalars:
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in tables:
        _dump_table(v, prefix + [str(k)], lines)


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _basic_string(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        if "\n" in v and "'''" not in v and not re.search(r"[\x00-\x08\x0b-\x1f\x7f]", v):
            # A newline right after ''' is trimmed by TOML, so the text comes back unchanged.
            return "'''\n" + v + "'''"
        return _basic_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"Expected a TOML-representable value, got {type(v).__name__} {v!r}")


def _basic_string(s: str) -> str:
    """A TOML basic string (JSON escapes are TOML escapes; DEL must be escaped too)."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")
