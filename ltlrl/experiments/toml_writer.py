"""A small TOML writer for resolved experiment configurations (:mod:`tomllib` only reads)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

__all__ = ["dump_toml"]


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
