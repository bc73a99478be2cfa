"""Session-wide test settings.

``LTLRL_BLOCK_SPOT=1`` makes ``import spot`` (and ``import spot.gen`` etc.) fail with
``ImportError`` for the whole session, as on a machine without Spot's wheels (macOS,
Windows, ARM): tests that need Spot skip (``pytest.importorskip("spot")``), everything
else runs on the builtin backend. The CI's Spot-free job:
``LTLRL_BLOCK_SPOT=1 python -m pytest -q tests/ltl tests/product``.
"""

from __future__ import annotations

import os
import sys
from importlib.abc import MetaPathFinder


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
