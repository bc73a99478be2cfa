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


# --------------------------------------------------------------------------- plan
def _add_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="exact maximal satisfaction probability and optimal policy "
                                    "of an LTL task on a grid-world map")
    p.add_argument("--map", required=True, dest="map_file",
                   help="ASCII map file (one character per cell, first line = top row), or "
                        "'chapter4' for the built-in chapter-4 world")
    p.add_argument("--spec", default=None,
                   help="LTL task in Spot syntax (default: the chapter-4 task)")
    p.add_argument("--semantics", choices=["finite", "infinite"], default="finite",
                   help="finite (default for maps: the task read over the episode) or "
                        "infinite words")
    p.add_argument("--slip", type=float, default=0.1, help="slip probability (default 0.1)")
    p.add_argument("--out", default=None,
                   help="directory for plan.png and plan.json (default: nothing written)")
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto")
    p.set_defaults(run=_run_plan)


def _run_plan(args: argparse.Namespace) -> int:
    from ltlrl.envs import CHAPTER4_TASK
    from ltlrl.experiments.planning import load_map, plan

    result = plan(load_map(args.map_file), args.spec or CHAPTER4_TASK, semantics=args.semantics,
                  slip=args.slip, out=args.out, backend=args.backend)
    print(result.summary())
    for path in result.files:
        print(f"wrote {path}")
    return 0


# --------------------------------------------------------------------------- run
def _add_run(sub: argparse._SubParsersAction) -> None:
    from ltlrl.experiments.sweep import parse_executor_spec

    p = sub.add_parser("run", help="run an experiment file (TOML: world, task, learner "
                                   "variants, runs, iterations, seed)")
    p.add_argument("experiment", help="experiment TOML file, e.g. examples/chapter4.toml")
    p.add_argument("--executor", type=parse_executor_spec, default=None,
                   help="where the runs execute: local (default, one process per CPU), "
                        "local:N, threads[:N], serial, or dask://HOST:PORT")
    p.add_argument("--out", default=None,
                   help="output folder (default: results/<experiment name>)")
    p.add_argument("--dry-run", action="store_true",
                   help="check the file, build the product, write the resolved "
                        "configuration, and stop")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_run_run)


def _run_run(args: argparse.Namespace) -> int:
    from ltlrl.experiments.runner import run_experiment
    from ltlrl.experiments.sweep import DaskConnectionError

    try:
        output = run_experiment(args.experiment, out=args.out, executor=args.executor,
                                progress=not args.quiet, dry_run=args.dry_run)
    except DaskConnectionError as exc:
        raise CLIError(str(exc)) from None
    print(output.summary())
    return 0


COMMANDS = [_add_translate, _add_plan, _add_run]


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
