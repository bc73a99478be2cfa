"""The ``ltlrl`` command line.

The CLI only parses arguments and calls library functions. Every sub-command has one
``_add_<name>`` function that declares its arguments and one ``_run_<name>`` function that
calls the library. Bad user input (a malformed formula, a bad map, an unknown atom) is one
line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

EXIT_USAGE = 2


class CLIError(Exception):
    """A user-facing error: printed on stderr without a traceback, exit code 2."""


# --------------------------------------------------------------------------- translate
def _add_translate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("translate", help="translate an LTL formula into a deterministic automaton")
    p.add_argument("spec", nargs="?", default=None,
                   help="LTL formula in Spot syntax (default: the chapter-4 task)")
    p.add_argument("--semantics", choices=["infinite", "finite"], default="infinite")
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto")
    p.add_argument("--format", choices=["text", "hoa", "dot"], default="text")
    p.set_defaults(run=_run_translate)


def _run_translate(args: argparse.Namespace) -> int:
    from ltlrl.experiments.commands import translate_command

    print(translate_command(args.spec, semantics=args.semantics, backend=args.backend,
                            fmt=args.format))
    return 0


COMMANDS = [_add_translate]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ltlrl`` command, with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="ltlrl",
        description="LTL tasks, product MDPs, shaped actor-critic and behaviour-clustering IRL.")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ltlrl`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (CLIError, ValueError, FileNotFoundError, ImportError) as exc:
        # LTLSyntaxError, UnsupportedFormulaError and invalid-MDP errors are ValueErrors whose
        # message says what and where; BackendNotAvailableError is an ImportError.
        print(f"ltlrl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
