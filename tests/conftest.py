"""Root test configuration."""

from __future__ import annotations

import importlib

import pytest

# ----------------------------------------------------------------------------- optional tools
# ``@pytest.mark.requires_spot`` / ``@pytest.mark.requires_storm`` (registered in
# pyproject.toml): the test is skipped, with the reason, when ``import spot`` /
# ``import stormpy`` fails. The import is tried for every marked test (a cached module makes it
# cheap), so a Spot that is blocked on purpose (an import hook that raises ImportError) is
# seen as missing too.
_OPTIONAL_TOOLS = {
    "requires_spot": ("spot", "needs Spot (the LTL-to-automaton library: conda install -c "
                              "conda-forge spot)"),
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
