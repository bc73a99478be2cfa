"""Library side of the CLI commands (``ltlrl.cli`` only parses arguments and calls these)."""

from __future__ import annotations

__all__ = ["THESIS_TASK", "translate_command"]

from ltlrl.envs.maps import CHAPTER4_TASK

#: The chapter-4 task: visit r1 or r2, then r3, never touching an obstacle o.
THESIS_TASK = CHAPTER4_TASK


def translate_command(spec: str | None, *, semantics: str = "infinite", backend: str = "auto",
                      fmt: str = "text") -> str:
    """``ltlrl translate``: the automaton of ``spec`` (default: :data:`THESIS_TASK`) as
    ``fmt`` = ``"text"`` (listing, with the reading it uses), ``"hoa"`` or ``"dot"``.

    Errors (``LTLSyntaxError`` with the caret message, ``UnsupportedFormulaError``,
    ``BackendNotAvailableError``) propagate to the CLI, which prints them and exits 2.
    """
    from ltlrl.ltl import translate

    if fmt not in ("text", "hoa", "dot"):
        raise ValueError(f"Expected format 'text', 'hoa' or 'dot', got {fmt!r}")
    aut = translate(THESIS_TASK if spec is None else spec, semantics=semantics,
                    backend=backend)
    if fmt == "hoa":
        return aut.to_hoa().rstrip("\n")
    if fmt == "dot":
        return aut.to_dot().rstrip("\n")
    reading = ("LTL over infinite words" if semantics == "infinite"
               else "LTLf: finite traces, accepting = the trace so far satisfies the formula")
    backend_used = aut.backend or backend
    return f"semantics:  {semantics} ({reading})\nbackend:    {backend_used}\n" + aut.to_text()
