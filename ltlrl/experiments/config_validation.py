"""Checks of an experiment file's values: typed getters that raise
:class:`ExperimentConfigError` naming the file, the key and what was expected."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

__all__ = ["ExperimentConfigError"]


class ExperimentConfigError(ValueError):
    """A problem in an experiment file; the message names the file and the key."""


#: A name that may name a folder or a file: letters, digits and ``_ . + -``.
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")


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
