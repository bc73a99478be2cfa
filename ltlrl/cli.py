"""The ``ltlrl`` command line.

The CLI only parses arguments and calls library functions. Every sub-command has one
``_add_<name>`` function that declares its arguments and one ``_run_<name>`` function that
calls the library.

Exit codes and messages (never a traceback unless ``--debug`` is given):

- 0: success;
- 2: bad user input -- a malformed formula, a bad map, an unknown atom, a missing or
  unwritable file or folder, a bad experiment file, a model the algorithms cannot solve:
  one message on stderr, ``ltlrl COMMAND: error: ...`` (the library's ``ValueError``,
  ``OSError``, ``ImportError`` and named errors);
- 1: an internal error (a bug in ltlrl): one line naming the exception and asking for a
  report; ``ltlrl --debug COMMAND ...`` (or ``COMMAND ... --debug``) prints the traceback;
- 130: interrupted (Ctrl-C): one line; result files are written atomically, so an
  interrupted command leaves no truncated file;
- 141: the reader of the output went away (``ltlrl translate ... | head -1``), as for a
  program killed by ``SIGPIPE``; nothing is printed.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

EXIT_USAGE = 2
EXIT_INTERNAL = 1
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
REPORT_HINT = "this is a bug in ltlrl: please report it with the command line that caused it"


class CLIError(Exception):
    """A user-facing error: printed on stderr without a traceback, exit code 2."""


_BACKEND_HELP = ("LTL-to-automaton translator: spot (needs the spot package), builtin, or "
                 "auto (default: spot when installed, else builtin)")
_EXECUTOR_HELP = ("where the runs execute: local (default, one process per CPU, at most one "
                  "per job), local:N, threads[:N], serial, or dask://HOST:PORT")
#: The executor specifications every --executor flag accepts (ltlrl.experiments.sweep).
_EXECUTORS = "local (default), local:N, threads[:N], serial, or dask://HOST:PORT"


def _add_executor(p: argparse.ArgumentParser, help: str) -> None:
    """``--executor`` (checked by :func:`parse_executor_spec`, passed on as a string)."""
    from ltlrl.experiments.sweep import parse_executor_spec

    p.add_argument("--executor", type=parse_executor_spec, default=None, help=help)


def _add_quiet(p: argparse.ArgumentParser, help: str = "no progress bars") -> None:
    p.add_argument("--quiet", action="store_true", help=help)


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
    p.add_argument("--semantics", choices=["infinite", "finite"], default="infinite",
                   help="infinite (default: LTL over infinite words, a Buchi or parity "
                        "automaton) or finite (LTLf, a DFA read over an episode)")
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto",
                   help=_BACKEND_HELP)
    p.add_argument("--format", choices=["text", "hoa", "dot"], default="text",
                   help="text (default: a readable listing), hoa (Hanoi Omega-Automata "
                        "format) or dot (Graphviz)")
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
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto",
                   help=_BACKEND_HELP)
    p.set_defaults(run=_run_plan)


def _run_plan(args: argparse.Namespace) -> int:
    from ltlrl.envs import CHAPTER4_TASK
    from ltlrl.experiments.planning import load_map, plan

    if args.model is not None:
        return _run_plan_model(args)
    if args.constants is not None:
        raise CLIError("--constants needs --model (grid maps have no constants)")
    # only a missing --spec means the chapter-4 task: --spec "" is an (empty) formula
    spec = CHAPTER4_TASK if args.spec is None else args.spec
    result = plan(load_map(args.map_file), spec, semantics=args.semantics or "finite",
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
    p = sub.add_parser("run", help="run an experiment file (TOML: world, task, learner "
                                   "variants, runs, iterations, seed)")
    p.add_argument("experiment", help="experiment TOML file, e.g. examples/chapter4.toml")
    _add_executor(p, _EXECUTOR_HELP)
    p.add_argument("--out", default=None,
                   help="output folder (default: results/runs/<experiment name>)")
    p.add_argument("--dry-run", action="store_true",
                   help="check the file only: build the world, the product and every "
                        "variant's learner, print what a run would do, write nothing")
    _add_quiet(p)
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
    p = sub.add_parser("cluster", help="cluster demonstrations into behaviours with "
                                       "non-parametric BCIRL (thesis ch. 3)")
    p.add_argument("demos", help="demonstrations, JSON Lines: {\"states\": [...], "
                                 "\"actions\": [...]} per line, states of the map's grid")
    p.add_argument("--map", required=True, dest="map_file",
                   help="ASCII map file (one character per cell, first line = top row)")
    p.add_argument("--spec", default=None,
                   help="LTL task: cluster on the product MDP (automaton run along the "
                        "demonstrations), with every feature replicated per automaton "
                        "state: d features and n_q automaton states give d*n_q, column "
                        "q*d+i being feature i in the product states of automaton state q "
                        "(a reward per stage of the task; listed in clusters.json, "
                        "docs/task_clustering.md)")
    p.add_argument("--semantics", choices=["finite", "infinite"], default="finite",
                   help="reading of --spec (default finite: the task over the episode)")
    p.add_argument("--backend", choices=["spot", "builtin", "auto"], default="auto",
                   help="LTL translation backend for --spec")
    p.add_argument("--features", default="actions",
                   help="actions (default), states, state-actions, labels, or a .npy file "
                        "with an (S, A, d) or (S, d) array")
    p.add_argument("--alpha", type=float, default=3.0, help="CRP concentration (default 3)")
    p.add_argument("--gamma", type=float, default=0.9,
                   help="discount factor in (0, 1) (default 0.9)")
    p.add_argument("--slip", type=float, default=0.1, help="slip probability (default 0.1)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the sampler (default 0)")
    p.add_argument("--out", default=None, help="output folder for clusters.json, rewards.npz, "
                                               "policies.npz, responsibilities.png")
    p.add_argument("--proposal", choices=["prior", "split-merge"], default="split-merge",
                   help="how clusters are opened: split-merge (default: split, merge and "
                        "reassignment moves, needed with many features) or prior (Algorithm "
                        "4 as printed: a new cluster drawn from the prior each sweep)")
    p.add_argument("--restarts", type=int, default=1,
                   help="independent chains; the most likely clustering is kept (default 1)")
    _add_executor(p, f"where the chains run with --restarts: {_EXECUTORS}")
    _add_quiet(p, "no progress bars (by default one per sweep of the sampler)")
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
    p = sub.add_parser("reproduce", help="reproduce the experiments of a thesis chapter, or "
                                         "the task-constrained clustering study (figures "
                                         "and JSON in an output folder)")
    p.add_argument("chapter", choices=["chapter3", "chapter4", "clustering"],
                   help="chapter3, chapter4, or clustering (plain against task-constrained "
                        "behaviour clustering, docs/task_clustering.md)")
    p.add_argument("--runs", type=int, default=None,
                   help="independent runs (default: the thesis's, 100 for chapter 3, 20 for "
                        "chapter 4; 20 data sets per setting for clustering)")
    p.add_argument("--out", default=None,
                   help="output folder (default results/<chapter>)")
    p.add_argument("--seed", type=int, default=0,
                   help="root seed; every run derives its own from it (default 0)")
    _add_executor(p, f"where the runs execute: {_EXECUTORS}")
    _add_quiet(p)
    p.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    if args.runs is not None and args.runs < 1:
        raise CLIError(f"Expected --runs >= 1, got {args.runs}")
    from ltlrl.experiments.files import check_output_folder

    out = args.out if args.out is not None else f"results/{args.chapter}"
    check_output_folder(out)
    kw = {} if args.runs is None else {"runs": args.runs}
    if args.chapter == "chapter3":
        from ltlrl.experiments.chapter3 import reproduce_chapter3, summary_lines

        result = reproduce_chapter3(out, seed=args.seed, executor=args.executor,
                                    progress=not args.quiet, **kw)
        for line in summary_lines(result):
            print(line)
    elif args.chapter == "clustering":
        from ltlrl.experiments.task_clustering import reproduce_task_clustering, summary_lines

        result = reproduce_task_clustering(out, seed=args.seed, executor=args.executor,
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

    from ltlrl.experiments.env_comparison import ENV_VARIANTS

    p = sub.add_parser(
        "compare", help="shaped vs unshaped actor-critic on a grid-world LTL task (thesis "
                        "ch. 4), or with --env on any gymnasium environment: results.json "
                        "and learning_curves.png")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--map", dest="map_file", default=None, metavar="FILE",
                       help="ASCII map file (one character per cell, first line = top row; "
                            "default: the chapter-4 world)")
    where.add_argument("--env", dest="env_id", default=None, metavar="ID",
                       help="a gymnasium environment id (e.g. ltlrl/PointRobot-v0, "
                            "FrozenLake-v1): learn from env.step (docs/env_learning.md)")
    _add_compare_env_options(p)
    p.add_argument("--spec", default=None,
                   help="LTL task in Spot syntax, read over the episode (finite semantics; "
                        "default: the chapter-4 task)")
    p.add_argument("--runs", type=int, default=None,
                   help="runs per variant (default 20; 5 with --env)")
    p.add_argument("--iterations", type=int, default=None,
                   help=f"iterations of 10 episodes per run (default {DEFAULT_ITERATIONS}: "
                        "2,000 episodes; 50 with --env)")
    p.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    p.add_argument("--out", default="results/compare",
                   help="output folder (default results/compare)")
    p.add_argument("--variants", nargs="+", choices=list(dict.fromkeys(VARIANTS
                                                                         + ENV_VARIANTS)),
                   default=list(DEFAULT_VARIANTS), metavar="VARIANT",
                   help=f"learner variants among {', '.join(VARIANTS)}; with --env among "
                        f"{', '.join(ENV_VARIANTS)} (default: {' '.join(DEFAULT_VARIANTS)})")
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
    _add_executor(p, f"where the runs execute: {_EXECUTORS}")
    _add_quiet(p, "no progress bar; print only the one-line result")
    p.set_defaults(run=_run_compare)


def _add_compare_env_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("with --env (ltlrl.experiments.env_comparison)")
    g.add_argument("--labeller", default=None, metavar="MODULE:FUNCTION",
                   help="labeller obs -> atom names (default: the environment's label method; "
                        "required for other environments)")
    g.add_argument("--distance", default=None, metavar="MODULE:FUNCTION",
                   help="distance(obs, atom) -> float >= 0 for the shaped variant (default: "
                        "the environment's distance method)")
    g.add_argument("--env-kwargs", default=None, metavar="JSON",
                   help='keyword arguments of gym.make, e.g. \'{"map_name": "8x8"}\'')
    g.add_argument("--atoms", default=None, metavar="A,B,...",
                   help="atoms the labeller may return (default: the task's atoms for a "
                        "--labeller); any other atom is an error")
    g.add_argument("--max-steps", type=int, default=None,
                   help="cap on env steps per run (default: none)")
    g.add_argument("--max-episode-steps", type=int, default=None,
                   help="step limit of an episode (default: the environment's)")
    g.add_argument("--features", choices=["auto", "rbf", "tiles"], default="auto",
                   help="features of Box observations: tiles (tile coding; auto, the default) "
                        "or rbf")
    g.add_argument("--n-envs", type=int, default=16, help="batched env copies (default 16)")
    g.add_argument("--eval-episodes", type=int, default=100,
                   help="episodes to estimate each greedy policy's success rate (default 100)")


def _run_compare_env(args: argparse.Namespace) -> int:
    import json

    from ltlrl.experiments.env_comparison import (DEFAULT_ENV_ITERATIONS, ENV_VARIANTS,
                                                  run_env_comparison)
    from ltlrl.experiments.files import check_output_folder

    if args.preset != "ltlrl" or args.violation != "terminate":
        raise CLIError("Expected no --preset / --violation with --env (the actor-critic of "
                       "learn_env; violations end the episode)")
    bad = [v for v in args.variants if v not in ENV_VARIANTS]
    if bad:
        raise CLIError(f"Expected --variants among {', '.join(ENV_VARIANTS)} with --env, got "
                       f"{', '.join(bad)}")
    runs = 5 if args.runs is None else args.runs
    iterations = DEFAULT_ENV_ITERATIONS if args.iterations is None else args.iterations
    for name, v in (("runs", runs), ("iterations", iterations), ("n-envs", args.n_envs),
                    ("eval-episodes", args.eval_episodes), ("max-steps", args.max_steps),
                    ("max-episode-steps", args.max_episode_steps)):
        if v is not None and v < 1:
            raise CLIError(f"Expected --{name} >= 1, got {v}")
    kwargs = None
    if args.env_kwargs is not None:
        try:
            kwargs = json.loads(args.env_kwargs)
        except json.JSONDecodeError as exc:
            raise CLIError(f"Expected --env-kwargs a JSON object, got {args.env_kwargs!r} "
                           f"({exc.msg} at column {exc.colno})") from None
        if not isinstance(kwargs, dict):
            raise CLIError(f"Expected --env-kwargs a JSON object, got {args.env_kwargs!r}")
    atoms = None if args.atoms is None else [a.strip() for a in args.atoms.split(",")
                                             if a.strip()]
    check_output_folder(args.out)  # before the training, not after it
    run = run_env_comparison(args.env_id, args.spec, labeller=args.labeller,
                             distance=args.distance, env_kwargs=kwargs, atoms=atoms, runs=runs,
                             iterations=iterations, max_steps=args.max_steps,
                             max_episode_steps=args.max_episode_steps, variants=args.variants,
                             seed=args.seed, out=args.out, n_envs=args.n_envs,
                             features=args.features, eval_episodes=args.eval_episodes,
                             executor=args.executor, progress=not args.quiet)
    print(_one_line_result(run, args.out) if args.quiet else run.summary())
    return 0


def _run_compare(args: argparse.Namespace) -> int:
    import warnings

    from ltlrl.experiments.comparison import DEFAULT_ITERATIONS, VARIANTS, run_comparison
    from ltlrl.experiments.files import check_output_folder

    if getattr(args, "env_id", None) is not None:
        return _run_compare_env(args)
    env_only = [f"--{n.replace('_', '-')}" for n in ("labeller", "distance", "env_kwargs",
                                                      "atoms", "max_steps",
                                                      "max_episode_steps")
                if getattr(args, n, None) is not None]
    if env_only:
        raise CLIError(f"Expected {', '.join(env_only)} only with --env ID")
    args.runs = 20 if args.runs is None else args.runs
    args.iterations = DEFAULT_ITERATIONS if args.iterations is None else args.iterations
    bad = [v for v in args.variants if v not in VARIANTS]
    if bad:
        raise CLIError(f"Expected --variants among {', '.join(VARIANTS)} with a map, got "
                       f"{', '.join(bad)}")
    for name in ("runs", "iterations"):
        if getattr(args, name) < 1:
            raise CLIError(f"Expected --{name} >= 1, got {getattr(args, name)}")
    check_output_folder(args.out)  # before the training, not after it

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
    if args.quiet:
        print(_one_line_result(result, args.out))
    else:
        print(result.summary())
    return 0


def _one_line_result(run, out) -> str:
    """``compare --quiet``: each variant's mean exact success probability and the folder."""
    res = getattr(run, "result", run)
    parts = []
    for name, v in getattr(res, "variants", {}).items():
        p = getattr(v, "final_success_probability", None)
        if p is not None and len(p):
            parts.append(f"{name} {float(sum(p) / len(p)):.4f}")
    pmax = getattr(res, "pmax", None)
    head = f"Pmax {pmax:.4f}; " if isinstance(pmax, float) else ""
    return (f"{head}mean final success probability: {', '.join(parts)}; "
            f"results in {out}")


COMMANDS = [_add_translate, _add_plan, _add_run, _add_cluster, _add_reproduce, _add_compare]


_DEBUG_HELP = "on an error, print the full traceback"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ltlrl`` command, with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="ltlrl",
        description="LTL tasks, product MDPs, shaped actor-critic and behaviour-clustering IRL.")
    parser.add_argument("--debug", action="store_true", help=_DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    for p in sub.choices.values():  # --debug also after the command (SUPPRESS: no override)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help=_DEBUG_HELP)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean bad input: one message, exit 2.

    ``ValueError`` covers the library's input errors (``LTLSyntaxError``,
    ``UnsupportedFormulaError``, ``ExperimentConfigError``, ``ExecutorSpecError``,
    ``DaskConnectionError``, invalid MDPs, maps and demonstrations); ``OSError`` missing,
    unreadable and unwritable files and folders; ``ImportError`` a missing optional backend
    (``BackendNotAvailableError``, ``DaskNotAvailableError``, with the install command);
    ``ConvergenceError`` a model an iterative method could not solve with the given
    settings.
    """
    from ltlrl.learners.dp import ConvergenceError

    return (CLIError, ValueError, OSError, ImportError, ConvergenceError)


def _is_user_error(exc: BaseException) -> bool:
    """A user error (:func:`_user_errors`), or a ``SweepError`` whose failed jobs all raised
    user errors (their class names are all a user error's or a subclass's)."""
    from ltlrl.experiments.sweep import SweepError

    kinds = _user_errors()
    if isinstance(exc, SweepError):
        names: set[str] = set()
        stack = list(kinds)
        while stack:
            cls = stack.pop()
            if cls.__name__ not in names:
                names.add(cls.__name__)
                stack.extend(cls.__subclasses__())
        return all(f.error_type in names for f in exc.failures)
    return isinstance(exc, kinds)


def _message(exc: BaseException) -> str:
    """The text of a user error, on as few lines as it needs."""
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        # "[Errno 2] No such file or directory: 'x'" -> "x: no such file or directory"
        text = f"{exc.filename}: {exc.strerror[:1].lower()}{exc.strerror[1:]}"
        if exc.filename2 is not None:
            text += f" ({exc.filename2})"
        return text
    if isinstance(exc, OSError) and exc.strerror:  # "[Errno 28] No space left on device"
        return exc.strerror
    text = str(exc).strip()
    return text or type(exc).__name__


def _quiet_broken_pipe() -> int:
    """The reader of stdout went away: silence the rest of the output, exit as SIGPIPE."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout without a file descriptor
        pass
    return EXIT_BROKEN_PIPE


def _live_progress_bars() -> bool:
    """Whether a tqdm bar is still open (its line has no newline yet)."""
    tqdm_module = sys.modules.get("tqdm.std")
    instances = getattr(getattr(tqdm_module, "tqdm", None), "_instances", None)
    return bool(instances)


def _exit_now_if_pool_threads_run(code: int) -> None:
    """After Ctrl-C with ``--executor threads``: the pool's threads cannot be stopped and the
    interpreter would wait for their jobs at exit, so leave at once (result files are
    written atomically, so nothing half-written stays behind)."""
    import os
    import threading

    busy = [t for t in threading.enumerate()
            if t.is_alive() and not t.daemon and t.name.startswith("ThreadPoolExecutor-")]
    if busy:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ltlrl`` console script; returns the exit code (module docstring:
    0 success, 2 bad input, 1 internal error, 130 interrupted, 141 broken pipe)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = bool(getattr(args, "debug", False))
    prefix = f"ltlrl {args.command}"
    try:
        code = int(args.run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except KeyboardInterrupt:
        if debug:
            import traceback

            traceback.print_exc()
        newline = "\n" if sys.stderr.isatty() or _live_progress_bars() else ""  # off the
        # "^C" or the progress bar's line
        print(f"{newline}{prefix}: interrupted", file=sys.stderr)
        _exit_now_if_pool_threads_run(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - every error becomes one message
        if debug:
            import traceback

            traceback.print_exc()
        if _is_user_error(exc):
            print(f"{prefix}: error: {_message(exc)}", file=sys.stderr)
            return EXIT_USAGE
        if isinstance(exc, MemoryError):
            print(f"{prefix}: error: out of memory (the problem is too large for this "
                  f"machine)", file=sys.stderr)
            return EXIT_INTERNAL
        first = (str(exc).strip().splitlines() or [""])[0]
        print(f"{prefix}: internal error: {type(exc).__name__}"
              + (f": {first}" if first else "")
              + f" ({REPORT_HINT}; rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
