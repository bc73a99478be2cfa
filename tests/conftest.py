"""Root test configuration.

``LTLRL_BLOCK_SPOT=1`` makes ``import spot`` (and ``import spot.gen`` etc.) fail with
``ImportError`` for the whole session, as on a machine without Spot's wheels (macOS,
Windows, ARM): tests that need Spot skip (``requires_spot``, ``pytest.importorskip("spot")``),
everything else runs on the builtin backend. CI runs the default suite a second time that way
(``.ci/run``).
"""

from __future__ import annotations

import importlib
import os
import sys
from importlib.abc import MetaPathFinder

import pytest


class _BlockSpot(MetaPathFinder):
    """A ``sys.meta_path`` finder that refuses ``spot`` and its sub-modules."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname == "spot" or fullname.startswith("spot.") or fullname == "buddy":
            raise ModuleNotFoundError(f"No module named {fullname!r} (blocked: LTLRL_BLOCK_SPOT=1)")
        # anything else: None, the next finder decides


if os.environ.get("LTLRL_BLOCK_SPOT", "") not in ("", "0"):
    for _name in [m for m in sys.modules if m == "spot" or m.startswith("spot.")
                  or m == "buddy"]:
        del sys.modules[_name]
    sys.meta_path.insert(0, _BlockSpot())

# ----------------------------------------------------------------------------- optional tools
# ``@pytest.mark.requires_spot`` / ``@pytest.mark.requires_storm`` (registered in
# pyproject.toml): the test is skipped, with the reason, when ``import spot`` /
# ``import stormpy`` fails. The import is tried for every marked test (a cached module makes it
# cheap), so a Spot blocked on purpose (above) is seen as missing too.
_OPTIONAL_TOOLS = {
    "requires_spot": ("spot", "needs Spot (the LTL-to-automaton library: pip install "
                              "'ltlrl[spot]', Linux x86_64)"),
    "requires_storm": ("stormpy", "needs Storm's Python bindings (pip install stormpy)"),
}


def _import_error(module: str) -> str | None:
    try:
        importlib.import_module(module)
    except ImportError as exc:
        return str(exc) or type(exc).__name__
    return None


def pytest_runtest_setup(item: pytest.Item) -> None:
    for marker, (module, reason) in _OPTIONAL_TOOLS.items():
        if item.get_closest_marker(marker) is not None:
            error = _import_error(module)
            if error is not None:
                pytest.skip(f"{reason}; import {module} failed: {error}")
