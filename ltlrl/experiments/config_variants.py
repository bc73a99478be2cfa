"""The learner variants of an experiment file: the preset names, the hyperparameters each
registered learner takes (:data:`ltlrl.learners.registry.LEARNER_REGISTRY`), and the
completion of every variant (preset < ``[learner]`` < its own table, every default made
explicit)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ltlrl.experiments.config_validation import (_NAME_RE, ExperimentConfigError, _closest,
                                                 _type_name, _Validator)

__all__ = ["VARIANT_PRESETS", "parse_variants"]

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


def parse_variants(data: Mapping[str, Any], v: _Validator,
                   learner: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The ``variants`` of an experiment file (tables or preset names), each completed by
    :func:`_complete_variant` against the shared ``[learner]`` table."""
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
        v.fail(where, "critic_init", '"zero" for learner "reinforce" (it has no critic)',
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
