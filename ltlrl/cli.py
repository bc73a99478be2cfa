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


def _print_summary_and_files(report) -> None:
    """Print a library result's ``summary()`` and the files it wrote (``.files``)."""
    print(report.summary())
    for path in report.files:
        print(f"wrote {path}")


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
                                    "of an LTL task on a grid-world map or a model file")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--map", dest="map_file",
                       help="ASCII map file (one character per cell, first line = top row), or "
                            "'chapter4' for the built-in chapter-4 world")
    where.add_argument("--model", default=None,
                       help="model file: PRISM (.nm/.prism) or JANI (.jani) through stormpy, "
                            "explicit .tra (with its .lab) or Storm DRN (.drn); prints Pmax "
                            "and the policy as JSON (PRISM labels are atoms: --spec "
                            "'F \"elected\"')")
    p.add_argument("--constants", default=None,
                   help="values of undefined model constants, e.g. N=10,p=0.1 (with --model)")
    p.add_argument("--spec", default=None,
                   help="LTL task in Spot syntax (default: the chapter-4 task)")
    p.add_argument("--semantics", choices=["finite", "infinite"], default=None,
                   help="finite (default for maps: the task read over the episode) or "
                        "infinite words (default for --model, as Storm/PRISM check)")
    p.add_argument("--slip", type=float, default=0.1, help="slip probability (default 0.1)")
    p.add_argument("--out", default=None,
                   help="directory for plan.png and plan.json (default: nothing written)")
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto")
    p.set_defaults(run=_run_plan)


def _run_plan(args: argparse.Namespace) -> int:
    from ltlrl.envs import CHAPTER4_TASK
    from ltlrl.experiments.planning import load_map, plan

    if args.model is not None:
        return _run_plan_model(args)
    if args.constants is not None:
        raise CLIError("--constants needs --model (grid maps have no constants)")
    result = plan(load_map(args.map_file), args.spec or CHAPTER4_TASK,
                  semantics=args.semantics or "finite",
                  slip=args.slip, out=args.out, backend=args.backend)
    _print_summary_and_files(result)
    return 0


def _run_plan_model(args: argparse.Namespace) -> int:
    import json

    from ltlrl.experiments.model_planning import parse_constants, plan_model

    if args.spec is None:
        raise CLIError("--model needs --spec (an LTL task over the model's labels, e.g. "
                       "'F \"elected\"')")
    result = plan_model(args.model, args.spec, constants=parse_constants(args.constants),
                        semantics=args.semantics or "infinite", backend=args.backend,
                        out=args.out)
    print(json.dumps(result.to_json()))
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
    import warnings

    from ltlrl.experiments.runner import run_experiment
    from ltlrl.experiments.sweep import DaskConnectionError

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"ltlrl run: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():  # warnings (an atom no cell carries) as one line
            warnings.simplefilter("always", UserWarning)
            warnings.showwarning = show
            output = run_experiment(args.experiment, out=args.out, executor=args.executor,
                                    progress=not args.quiet, dry_run=args.dry_run)
    except DaskConnectionError as exc:
        raise CLIError(str(exc)) from None
    print(output.summary())
    return 0


# --------------------------------------------------------------------------- cluster
def _add_cluster(sub: argparse._SubParsersAction) -> None:
    from ltlrl.experiments.sweep import parse_executor_spec

    p = sub.add_parser("cluster", help="cluster demonstrations into behaviours with "
                                       "non-parametric BCIRL (thesis ch. 3)")
    p.add_argument("demos", help="demonstrations, JSON Lines: {\"states\": [...], "
                                 "\"actions\": [...]} per line, states of the map's grid")
    p.add_argument("--map", required=True, dest="map_file",
                   help="ASCII map file (one character per cell, first line = top row)")
    p.add_argument("--spec", default=None,
                   help="LTL task: cluster on the product MDP (automaton run along the "
                        "demonstrations)")
    p.add_argument("--semantics", choices=["finite", "infinite"], default="finite",
                   help="reading of --spec (default finite: the task over the episode)")
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto",
                   help="LTL translation backend for --spec")
    p.add_argument("--features", default="actions",
                   help="actions (default), states, state-actions, labels, or a .npy file "
                        "with an (S, A, d) or (S, d) array")
    p.add_argument("--alpha", type=float, default=3.0, help="CRP concentration (default 3)")
    p.add_argument("--gamma", type=float, default=0.9, help="discount factor (default 0.9)")
    p.add_argument("--slip", type=float, default=0.1, help="slip probability (default 0.1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="output folder for clusters.json, rewards.npz, "
                                               "policies.npz, responsibilities.png")
    p.add_argument("--proposal", choices=["prior", "split-merge"], default="split-merge",
                   help="how clusters are opened: split-merge (default: split, merge and "
                        "reassignment moves, needed with many features) or prior (Algorithm "
                        "4 as printed: a new cluster drawn from the prior each sweep)")
    p.add_argument("--restarts", type=int, default=1,
                   help="independent chains; the most likely clustering is kept (default 1)")
    p.add_argument("--executor", type=parse_executor_spec, default=None,
                   help="where the chains run with --restarts: local (default), local:N, "
                        "threads[:N], serial, or dask://HOST:PORT")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_run_cluster)


def _run_cluster(args: argparse.Namespace) -> int:
    from ltlrl.experiments.clustering import cluster_demonstrations

    report = cluster_demonstrations(args.demos, args.map_file, spec=args.spec,
                                    features=args.features, alpha=args.alpha, gamma=args.gamma,
                                    semantics=args.semantics, backend=args.backend,
                                    slip=args.slip, seed=args.seed, out=args.out,
                                    restarts=args.restarts, executor=args.executor,
                                    proposal=args.proposal,
                                    progress=not args.quiet)
    _print_summary_and_files(report)
    return 0


# --------------------------------------------------------------------------- reproduce
def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    from ltlrl.experiments.sweep import parse_executor_spec

    p = sub.add_parser("reproduce", help="reproduce the experiments of a thesis chapter "
                                         "(figures and JSON in an output folder)")
    p.add_argument("chapter", choices=["chapter3", "chapter4"])
    p.add_argument("--runs", type=int, default=None,
                   help="independent runs (default: the thesis's, 100 for chapter 3, 20 for "
                        "chapter 4)")
    p.add_argument("--out", default=None, help="output folder (default results/<chapter>)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--executor", type=parse_executor_spec, default=None,
                   help="where the runs execute: local (default), local:N, threads[:N], "
                        "serial, or dask://HOST:PORT")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    if args.runs is not None and args.runs < 1:
        raise CLIError(f"Expected --runs >= 1, got {args.runs}")
    out = args.out or f"results/{args.chapter}"
    kw = {} if args.runs is None else {"runs": args.runs}
    if args.chapter == "chapter3":
        from ltlrl.experiments.chapter3 import reproduce_chapter3, summary_lines

        result = reproduce_chapter3(out, seed=args.seed, executor=args.executor,
                                    progress=not args.quiet, **kw)
        for line in summary_lines(result):
            print(line)
    else:
        from ltlrl.experiments.chapter4 import reproduce_chapter4

        result = reproduce_chapter4(out, seed=args.seed, executor=args.executor,
                                    progress=not args.quiet, **kw)
        summary = getattr(result, "summary", None)
        if callable(summary):
            print(summary())
    print(f"wrote {out}")
    return 0


# --------------------------------------------------------------------------- compare
def _add_compare(sub: argparse._SubParsersAction) -> None:
    from ltlrl.experiments.comparison import DEFAULT_ITERATIONS, DEFAULT_VARIANTS, VARIANTS
    from ltlrl.experiments.sweep import parse_executor_spec

    p = sub.add_parser(
        "compare", help="shaped vs unshaped actor-critic on a grid-world LTL task (thesis "
                        "ch. 4): results.json and learning_curves.png")
    p.add_argument("--map", dest="map_file", default=None, metavar="FILE",
                   help="ASCII map file (one character per cell, first line = top row; "
                        "default: the chapter-4 world)")
    p.add_argument("--spec", default=None,
                   help="LTL task in Spot syntax, read over the episode (finite semantics; "
                        "default: the chapter-4 task)")
    p.add_argument("--runs", type=int, default=20, help="runs per variant (default 20)")
    p.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS,
                   help=f"iterations of 10 episodes per run (default {DEFAULT_ITERATIONS}: "
                        "2,000 episodes)")
    p.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    p.add_argument("--out", default="results/compare",
                   help="output folder (default results/compare)")
    p.add_argument("--variants", nargs="+", choices=list(VARIANTS),
                   default=list(DEFAULT_VARIANTS), metavar="VARIANT",
                   help=f"learner variants among {', '.join(VARIANTS)} (default: "
                        f"{' '.join(DEFAULT_VARIANTS)})")
    p.add_argument("--preset", choices=["ltlrl", "thesis"], default="ltlrl",
                   help="ltlrl (default: our learner, risk-aware critic, discount and horizon "
                        "derived from the map; docs/shaping_suite.md) or thesis (Sec. 4.4 and "
                        "Eq. 4.33 as printed, gamma 0.95, 100 steps; the chapter-4 settings)")
    p.add_argument("--violation", choices=["terminate", "penalty"], default="terminate",
                   help="a violation ends the episode (default) or costs --penalty (the "
                        "thesis's soft obstacles)")
    p.add_argument("--penalty", type=float, default=-5.0,
                   help="reward for entering a violating cell with --violation penalty "
                        "(default -5)")
    p.add_argument("--executor", type=parse_executor_spec, default=None,
                   help="where the runs execute: local (default), local:N, threads[:N], "
                        "serial, or dask://HOST:PORT")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    p.set_defaults(run=_run_compare)


def _run_compare(args: argparse.Namespace) -> int:
    import warnings

    from ltlrl.experiments.comparison import run_comparison

    for name in ("runs", "iterations"):
        if getattr(args, name) < 1:
            raise CLIError(f"Expected --{name} >= 1, got {getattr(args, name)}")
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"ltlrl compare: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():  # warnings (an atom no cell carries) as one line, at once
        warnings.simplefilter("always", UserWarning)
        warnings.showwarning = show
        result = run_comparison(args.map_file, args.spec, runs=args.runs,
                                iterations=args.iterations, seed=args.seed, out=args.out,
                                variants=args.variants, violation=args.violation,
                                penalty=args.penalty, progress=not args.quiet,
                                executor=args.executor, preset=args.preset)
    if not args.quiet:
        print(result.summary())
    return 0


COMMANDS = [_add_translate, _add_plan, _add_run, _add_cluster, _add_reproduce, _add_compare]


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
