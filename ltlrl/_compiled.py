"""Optional compiled kernels (numba; ``pip install 'ltlrl[fast]'``).

A few inner loops of the planners -- Gauss-Seidel Bellman sweeps, the product construction's
search -- run as compiled code when numba is installed; without it the same functions run on
the numpy paths they had before (same results: the compiled kernels only choose a starting
policy or build the same arrays, the exact solves decide). Nothing here is imported by
``import ltlrl``: numba (~0.4 s to import) is loaded the first time a kernel runs.

- :func:`available` -- numba importable and not switched off by ``LTLRL_NO_NUMBA=1``;
- :func:`use` -- whether a problem of a given size should take the compiled path: numba
  installed and at least :data:`MIN_ENTRIES` stored entries. Numba costs about 1.3 s once per
  process (``import numba`` ~0.5 s, then ~0.75 s of start-up at the first call of any cached
  kernel, measured on this project's machine) and ~12 s once per install (compiling into the
  cache), so small problems -- the PRISM examples, most tests, ``ltlrl plan`` on a small map
  -- stay on the numpy paths and never import it;
- :func:`kernel` -- a decorator: the function is compiled (``numba.njit(cache=True)``: compiled
  once per machine, loaded from ``__pycache__`` afterwards) on its first call. Callers check
  :func:`use` first; a kernel called without numba raises ``RuntimeError``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

__all__ = ["available", "use", "kernel", "MIN_ENTRIES"]

_STATE: dict[str, Any] = {}

#: Problems (matrices) with fewer stored entries than this run on the numpy paths: below it the
#: compiled kernels save less than numba's one-off start-up (a 100x100 grid's product has
#: ~480 000 entries, its reach-avoid quotient ~160 000: compiled; a 50x50 grid's quotient
#: ~40 000: numpy).
MIN_ENTRIES = 100_000


def available() -> bool:
    """True if numba can be imported and ``LTLRL_NO_NUMBA`` is unset (or ``0``)."""
    if "ok" not in _STATE:
        if os.environ.get("LTLRL_NO_NUMBA", "") not in ("", "0"):
            _STATE["ok"] = False
        else:
            try:
                import numba  # noqa: F401
            except ImportError:
                _STATE["ok"] = False
            else:
                _STATE["ok"] = True
    return bool(_STATE["ok"])


def use(entries: int) -> bool:
    """True if a problem with ``entries`` stored entries should take the compiled path:
    ``entries >= MIN_ENTRIES`` and :func:`available` (checked in that order, so a small
    problem never imports numba)."""
    return entries >= MIN_ENTRIES and available()


class _Kernel:
    """A function compiled by numba on its first call (see :func:`kernel`)."""

    def __init__(self, fn: Callable[..., Any]):
        self.py_func = fn
        self.__name__ = fn.__name__
        self.__doc__ = fn.__doc__
        self._compiled: Callable[..., Any] | None = None

    def __call__(self, *args: Any) -> Any:
        if self._compiled is None:
            if not available():
                raise RuntimeError(f"{self.__name__}: compiled kernels need numba "
                                   "(pip install 'ltlrl[fast]'); check "
                                   "ltlrl._compiled.available() first")
            import numba

            self._compiled = numba.njit(cache=True, nogil=True)(self.py_func)
        return self._compiled(*args)


def kernel(fn: Callable[..., Any]) -> _Kernel:
    """Decorator: compile ``fn`` with numba on its first call (plain numpy/loop code only)."""
    return _Kernel(fn)
