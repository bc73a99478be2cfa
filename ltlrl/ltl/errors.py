"""Errors raised by :mod:`ltlrl.ltl`.

All of them say what was expected, what was found and where, so that the CLI can print them
as one message without a traceback.
"""

from __future__ import annotations

__all__ = ["LTLSyntaxError", "UnsupportedFormulaError", "BackendNotAvailableError", "SpotError",
           "LargeAutomatonWarning"]


#: characters shown on each side of the position in the message of a long text
_WINDOW = 70


def shorten(text: str, limit: int = 200) -> str:
    """``text`` for an error message: cut beyond ``limit`` characters, saying how long it
    was."""
    if len(text) <= limit:
        return text
    return f"{text[:limit - 40]} ... ({len(text)} characters)"


class LTLSyntaxError(ValueError):
    """A malformed LTL formula.

    Attributes
    ----------
    text:
        The text that was parsed.
    position:
        0-based character offset into ``text`` where the problem was detected.
    reason:
        The problem, worded "Expected X, got Y".

    ``str(error)`` shows the reason, the text and a caret under ``position``.
    """

    def __init__(self, reason: str, text: str, position: int) -> None:
        self.reason = reason
        self.text = text
        self.position = int(position)
        # Show the text on one line (tabs/newlines as spaces keep the caret aligned); of a
        # long text, the 140 characters around the position.
        shown = text.replace("\t", " ").replace("\n", " ").replace("\r", " ")
        column = self.position
        if len(shown) > _WINDOW * 2 + 20:
            start = max(0, self.position - _WINDOW)
            end = min(len(shown), self.position + _WINDOW)
            column = self.position - start + (3 if start else 0)
            shown = ("..." if start else "") + shown[start:end] + ("..." if end < len(shown)
                                                                   else "")
        caret = " " * column + "^"
        message = (f"{reason} at position {self.position} of the formula:\n"
                   f"  {shown}\n  {caret}")
        super().__init__(message)


class UnsupportedFormulaError(ValueError):
    """The builtin backend cannot translate this formula (use the Spot backend)."""


class BackendNotAvailableError(ImportError):
    """The requested translation backend (Spot) is not installed."""


class SpotError(ValueError):
    """Spot failed on a formula (for instance ``RuntimeError: Too many acceptance sets
    used. The limit is 32.``, or memory exhaustion). The message names the formula, the
    reading and Spot's own message; ``__cause__`` is Spot's exception."""


class LargeAutomatonWarning(UserWarning):
    """The automaton of a formula is predicted to be large (see
    :func:`ltlrl.ltl.translate.size_estimate`): the translation may take minutes and
    gigabytes."""
