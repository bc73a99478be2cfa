"""Sweeps of independent jobs on any ``concurrent.futures`` executor, local or Dask.

An experiment in this framework is many independent jobs: 20 runs x several variants for
chapter 4, 100 runs x two algorithms for chapter 3, grids of maps, specifications and
hyperparameters beyond that.  :func:`sweep` runs ``fn(config)`` for every config

* on a local process pool sized to the machine (the default),
* on any :class:`concurrent.futures.Executor` you pass in,
* or on a Dask cluster: ``executor="dask://HOST:PORT"`` or a ``dask.distributed.Client``
  (extra ``dask``: ``pip install "ltlrl[dask]"``).  Dask is imported only when asked for.

Contract of a job: ``fn(config)`` is a pure function of ``config`` (which carries its own
seed, see :func:`job_seeds`), so its result does not depend on where it ran.  ``fn`` and the
configs must be picklable: for process pools ``fn`` must be defined at module level; for a
remote Dask cluster the workers must have ``ltlrl`` (and the module defining ``fn``)
installed.

Results stream back as they finish (a tqdm bar, silenced by ``progress=False``) and are
returned **in config order**.  A job that raises does not stop the others.  A job that kills
its worker process (a segfault, ``os._exit``, the OOM killer) breaks a local process pool
and with it every unfinished job; those jobs are then re-run each in a process of its own,
so only the job that dies again is reported (Dask restarts dead workers by itself and
reports such a task as ``KilledWorker``).

Failure policy (the return shape)
---------------------------------
``sweep`` returns a list with one entry per config.  The entry of a failed job is a
:class:`JobFailure` (its index, config, exception type and message, the traceback text from
the worker, and the worker's host/pid) **in place of the result**; after the sweep a single
:class:`SweepWarning` lists the failed jobs with their configs.  Use :func:`failures` to
pick them out.  With ``raise_on_error=True`` the sweep still runs every job to the end and
then raises :class:`SweepError`, which holds all results (``.results``) and the failures
(``.failures``), so no finished work is lost either way.

Executor specifications (:func:`resolve_executor`, used by every ``--executor`` flag)
--------------------------------------------------------------------------------------
- ``None`` or ``"local"``: a process pool with one worker per usable CPU;
- ``"local:N"`` or ``N``: a process pool with ``N`` workers (at most one per job);
- ``"threads"`` / ``"threads:N"``: a thread pool (for functions that release the GIL);
- ``"serial"``: run in this process, one job after another (debugging);
- ``"dask://HOST:PORT"``: the Dask scheduler at ``tcp://HOST:PORT``; ``"tcp://..."`` and
  ``"tls://..."`` scheduler addresses are used as given;
- a ``dask.distributed.Client``: that client (ltlrl does not close it);
- a ``concurrent.futures.Executor``: that executor (ltlrl does not shut it down).

Dask workers are started by Dask's nanny with ``MALLOC_TRIM_THRESHOLD_=65536``, which makes
numpy-heavy jobs cost up to twice the CPU time (benchmarks/RESULTS.md); set
``distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_`` to ``None`` in the Dask
configuration of the workers to avoid it.
"""

from __future__ import annotations

import argparse
import os
import pickle
import socket
import sys
import traceback
import types
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import (
    Executor,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
)
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "DaskNotAvailableError",
    "ExecutorSpecError",
    "JobFailure",
    "SerialExecutor",
    "SweepError",
    "SweepWarning",
    "available_cpus",
    "executor_scope",
    "failures",
    "group_results",
    "job_seeds",
    "parse_executor_spec",
    "resolve_executor",
    "sweep",
]

DASK_INSTALL_HINT = 'pip install "ltlrl[dask]"'


# ----------------------------------------------------------------------------- errors
class ExecutorSpecError(ValueError, argparse.ArgumentTypeError):
    """An executor specification that is not understood ("Expected ..., got ...").

    It is a ``ValueError`` for library callers and an ``argparse.ArgumentTypeError`` so that
    :func:`parse_executor_spec` can be used directly as an argparse ``type=``.
    """


class DaskNotAvailableError(ImportError):
    """A Dask executor was asked for but ``dask.distributed`` is not installed."""


class DaskConnectionError(ConnectionError, ValueError):
    """The Dask scheduler named by an executor specification could not be reached.

    Also a ``ValueError`` (a wrong address is bad input), so CLIs report it in one line.
    """


class SweepWarning(UserWarning):
    """Some jobs of a sweep failed; the message lists them with their configs."""


@dataclass(frozen=True)
class JobFailure:
    """The entry of a failed job in the list returned by :func:`sweep`.

    Attributes
    ----------
    index: position of the job's config in ``configs``.
    config: the config the job was called with.
    error_type: the exception's class name, e.g. ``"ValueError"``.
    message: ``str(exception)``.
    traceback: the formatted traceback, as text, from the process that ran the job.
    where: ``"host:pid"`` of the process that ran the job (``""`` when the job never
        started, e.g. when its config could not be sent to a worker).
    """

    index: int
    config: Any
    error_type: str
    message: str
    traceback: str
    where: str = ""

    def __bool__(self) -> bool:  # a failure is falsy, so ``all(results)`` spots one
        return False

    def summary(self) -> str:
        """One line: which job, with which config, failed how."""
        return (f"job {self.index} (config {_short_repr(self.config)}) failed with "
                f"{self.error_type}: {self.message}")


class SweepError(RuntimeError):
    """Raised by ``sweep(..., raise_on_error=True)`` after every job has finished.

    ``results`` is the full list (results and :class:`JobFailure` entries, in config order);
    ``failures`` the failed entries.
    """

    def __init__(self, results: list[Any], failures: list[JobFailure]):
        self.results = results
        self.failures = failures
        super().__init__(_failure_report(failures, len(results)))


# ----------------------------------------------------------------------------- helpers
def available_cpus() -> int:
    """Number of CPUs this process may run on (affinity-aware; at least 1): the one count of
    :func:`ltlrl.learners.executors.available_cpus`, which also sizes ``compare``'s pool
    (imported here, not with this module: importing ``ltlrl.learners`` takes about a second)."""
    from ltlrl.learners.executors import available_cpus as count

    return count()


def job_seeds(seed: int | np.random.SeedSequence | None, n: int) -> list[int]:
    """``n`` independent integer seeds derived from ``seed`` (``SeedSequence.spawn``).

    Put one into each job's config: the job is then a pure function of its config, and the
    same ``seed`` gives the same sweep wherever it runs.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"Expected a non-negative number of seeds, got {n!r}")
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [int(child.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
            for child in root.spawn(int(n))]


def failures(results: Iterable[Any]) -> list[JobFailure]:
    """The :class:`JobFailure` entries of a list returned by :func:`sweep`."""
    return [r for r in results if isinstance(r, JobFailure)]


def group_results(configs: Sequence[Any], results: Sequence[Any], key: Callable[[Any], str],
                  *, groups: Iterable[str] = (),
                  describe: Callable[[Any], Any] | None = None,
                  ) -> tuple[dict[str, list[Any]], list[dict[str, Any]]]:
    """The results of a :func:`sweep` grouped by ``key(config)``, and its failures.

    Args:
        configs, results: the configs of a sweep and the list it returned (same order).
        key: the group of a config.
        groups: groups listed first (and kept when empty), in this order.
        describe: what a failure's entry shows of its config (default: the config itself).

    Returns:
        ``(by_group, failed)``: ``by_group[g]`` the results of the group in config order;
        ``failed`` one ``{"config": ..., "error": message}`` per :class:`JobFailure`.
    """
    by: dict[str, list[Any]] = {g: [] for g in groups}
    failed = []
    for c, r in zip(configs, results):
        if isinstance(r, JobFailure):
            failed.append({"config": c if describe is None else describe(c),
                           "error": str(r.message)})
        else:
            by.setdefault(key(c), []).append(r)
    return by, failed


def _short_repr(obj: Any, limit: int = 200) -> str:
    text = repr(obj)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _failure_report(failed: Sequence[JobFailure], total: int) -> str:
    lines = [f"{len(failed)} of {total} jobs failed:"]
    lines += [f"  {f.summary()}" for f in failed[:20]]
    if len(failed) > 20:
        lines.append(f"  ... and {len(failed) - 20} more")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the job wrapper
@dataclass(frozen=True)
class _Crashed:
    """What :class:`_Job` returns instead of raising (keeps the worker's traceback text)."""

    error_type: str
    message: str
    traceback: str
    where: str


class _Job:
    """Picklable wrapper that runs ``fn(config)`` and turns an exception into data."""

    __slots__ = ("fn",)

    def __init__(self, fn: Callable[[Any], Any]):
        self.fn = fn

    def __getstate__(self):
        return self.fn

    def __setstate__(self, fn):
        self.fn = fn

    def __call__(self, config: Any) -> Any:
        try:
            return self.fn(config)
        except Exception as exc:  # noqa: BLE001 - reported with the config, never lost
            return _Crashed(type(exc).__name__, str(exc), traceback.format_exc(),
                            f"{socket.gethostname()}:{os.getpid()}")


# ----------------------------------------------------------------------------- executors
class SerialExecutor(Executor):
    """Runs each job in the calling process when it is submitted (for debugging)."""

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn, /, *args, **kwargs) -> Future:
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: Future = Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001 - delivered through the future
            future.set_exception(exc)
        # KeyboardInterrupt / SystemExit propagate: Ctrl-C stops the sweep at once instead
        # of being stored in this job's future while the remaining jobs run
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True

    def __repr__(self) -> str:
        return "SerialExecutor()"


class _DaskExecutor(Executor):
    """A ``concurrent.futures`` view of a Dask client; closes the client if it owns it."""

    def __init__(self, client: Any, *, owns_client: bool):
        self.client = client
        self._owns_client = owns_client
        # pure=False: never deduplicate two jobs by hashing their arguments.
        self._inner = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._inner.shutdown(wait=wait and not cancel_futures)
        if self._owns_client:
            self.client.close()

    def __repr__(self) -> str:
        return f"DaskExecutor({self.client.scheduler.address!r})"


def _import_distributed(spec: object):
    try:
        import dask.distributed as distributed
    except ImportError as exc:
        raise DaskNotAvailableError(
            f"Executor {spec!r} needs Dask, which is not installed: {DASK_INSTALL_HINT}"
        ) from exc
    return distributed


def _is_dask_client(obj: object) -> bool:
    cls = type(obj)
    return cls.__name__ == "Client" and cls.__module__.startswith("distributed")


def _parse_count(text: str, spec: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ExecutorSpecError(
            f"Expected a positive worker count after ':' in executor {spec!r}, got {text!r}")
    return n


_SPEC_HELP = ('"local", "local:N", "threads", "threads:N", "serial", "dask://HOST:PORT" '
              'or a tcp:// / tls:// Dask scheduler address')


def parse_executor_spec(text: str) -> str:
    """Check the syntax of an executor specification string and return it normalised.

    Usable as an argparse ``type=`` (it raises :class:`ExecutorSpecError`, which argparse
    reports as a usage error).  Does not connect anywhere.
    """
    if not isinstance(text, str):
        raise ExecutorSpecError(f"Expected an executor specification string, got {text!r}")
    spec = text.strip()
    low = spec.lower()
    if low in ("local", "serial", "threads"):
        return low
    for kind in ("local", "threads"):
        if low.startswith(kind + ":"):
            return f"{kind}:{_parse_count(spec[len(kind) + 1:], spec)}"
    if low.isdigit():
        return f"local:{_parse_count(spec, spec)}"
    for scheme in ("dask://", "tcp://", "tls://"):
        if low.startswith(scheme):
            rest = spec[len(scheme):]
            host, sep, port = rest.rpartition(":")
            if not sep or not host or not port.isdigit():
                raise ExecutorSpecError(
                    f"Expected {scheme}HOST:PORT for a Dask scheduler, got {spec!r}")
            return spec
    raise ExecutorSpecError(f"Expected an executor: {_SPEC_HELP}; got {text!r}")


def resolve_executor(spec: Any = None, *, n_jobs: int | None = None) -> Executor:
    """Turn an executor specification into a :class:`concurrent.futures.Executor`.

    ``spec`` is one of the forms in the module docstring.  For ``None``, strings and ints a
    **new** executor is created and the caller owns it (``with resolve_executor(s) as ex:``
    shuts it down, and for ``dask://`` closes the client).  An ``Executor`` passed in is
    returned unchanged; a ``dask.distributed.Client`` is wrapped in an executor that leaves
    the client open.  Library functions that take ``executor=`` should use
    :func:`executor_scope`, which shuts down only what it created.

    ``n_jobs`` (optional) caps the size of a local pool or thread pool at the number of
    jobs (``"local:16"`` for 2 jobs starts 2 workers).

    Process-pool workers ignore ``SIGINT``: after Ctrl-C the parent stops the pool (see
    :func:`executor_scope`), and no worker prints a traceback of its own.
    """
    if isinstance(spec, Executor):
        return spec
    if _is_dask_client(spec):
        return _DaskExecutor(spec, owns_client=False)
    if spec is None:
        spec = "local"
    elif isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        if spec < 1:
            raise ExecutorSpecError(f"Expected a positive number of workers, got {spec}")
        spec = f"local:{int(spec)}"
    elif not isinstance(spec, str):
        raise ExecutorSpecError(
            f"Expected an executor ({_SPEC_HELP}, a concurrent.futures.Executor or a "
            f"dask.distributed.Client), got {type(spec).__name__} {spec!r}")
    norm = parse_executor_spec(spec)
    if norm == "serial":
        return SerialExecutor()
    kind, _, count = norm.partition(":")
    if kind in ("local", "threads"):
        n = int(count) if count else available_cpus()
        if n_jobs is not None:  # never more workers than jobs (local:16 for 2 jobs: 2)
            n = max(1, min(n, int(n_jobs)))
        if kind == "threads":
            return ThreadPoolExecutor(n)
        return _process_pool(n)
    # A Dask scheduler address.
    distributed = _import_distributed(spec)
    address = "tcp://" + norm[len("dask://"):] if norm.lower().startswith("dask://") else norm
    try:
        client = distributed.Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise DaskConnectionError(
            f"Could not reach the Dask scheduler at {address} (from executor {spec!r}): "
            f"{exc}") from exc
    except (TypeError, ValueError) as exc:  # e.g. tls:// without a TLS configuration
        hint = (" (a tls:// address needs Dask's TLS settings: distributed.comm.tls.ca-file, "
                ".client.cert and .client.key in the Dask configuration)"
                if address.lower().startswith("tls://") else "")
        raise DaskConnectionError(
            f"Could not connect to the Dask scheduler at {address} (from executor "
            f"{spec!r}): {exc}{hint}") from exc
    return _DaskExecutor(client, owns_client=True)


def _process_pool(n: int, **kwargs: Any) -> ProcessPoolExecutor:
    """The local process pool shared with ``compare``
    (:func:`ltlrl.learners.executors.local_process_pool`: workers ignore SIGINT; imported
    when a pool is made, as in :func:`available_cpus`)."""
    from ltlrl.learners.executors import local_process_pool

    return local_process_pool(n, **kwargs)


def _as_finished(futures: Iterable[Future]) -> Iterator[Future]:
    """``futures`` as they finish, waking often enough that Ctrl-C is handled at once
    (:func:`ltlrl.learners.executors.as_finished`, shared with ``compare``)."""
    from ltlrl.learners.executors import as_finished

    return as_finished(futures)


def _stop_pool_now(ex: Executor) -> None:
    """Shut a pool down without waiting for its running jobs (after Ctrl-C):
    :func:`ltlrl.learners.executors.stop_pool_now`, shared with ``compare``."""
    from ltlrl.learners.executors import stop_pool_now

    stop_pool_now(ex)


@contextmanager
def executor_scope(spec: Any = None, *, n_jobs: int | None = None) -> Iterator[Executor]:
    """Context manager: the executor for ``spec``, shut down on exit only if created here.

    On ``KeyboardInterrupt`` an executor created here is stopped at once: pending jobs are
    cancelled and process-pool workers terminated (their running jobs are lost; jobs are
    pure, so nothing else is)."""
    ex = resolve_executor(spec, n_jobs=n_jobs)
    created = ex is not spec and not (isinstance(ex, _DaskExecutor) and not ex._owns_client)
    try:
        yield ex
    except BaseException as exc:
        if created and isinstance(exc, KeyboardInterrupt):
            _stop_pool_now(ex)
        elif created:
            ex.shutdown(wait=False, cancel_futures=True)
        else:
            _cancel_quietly(ex)
        raise
    else:
        if created:
            ex.shutdown(wait=True)
        elif isinstance(ex, _DaskExecutor):
            ex._inner.shutdown(wait=True)


def _cancel_quietly(ex: Executor) -> None:
    if isinstance(ex, _DaskExecutor):
        ex._inner.shutdown(wait=False)


def _check_picklable(fn: Callable, ex: Executor) -> None:
    if not isinstance(ex, ProcessPoolExecutor):
        return  # threads/serial need nothing; Dask uses cloudpickle (lambdas are fine)
    try:
        pickle.dumps(fn)
    except Exception as exc:  # noqa: BLE001 - re-raised with a clear message
        name = getattr(fn, "__qualname__", repr(fn))
        raise TypeError(
            f"Expected a job function a process pool can pickle (defined at module level), "
            f"got {name!r} ({exc}); define it at module level, or use executor='threads' "
            f"or 'serial'") from exc


# ----------------------------------------------------------------------------- sweep
def sweep(
    fn: Callable[[Any], Any],
    configs: Iterable[Any],
    *,
    executor: Any = None,
    progress: bool = True,
    raise_on_error: bool = False,
    desc: str = "sweep",
) -> list[Any]:
    """Run ``fn(config)`` for every config, in parallel, and return the results in order.

    Parameters
    ----------
    fn: a pure function of its config (put the job's seed in the config, see
        :func:`job_seeds`); picklable for process pools and Dask.
    configs: the job configs, any picklable objects (dicts, dataclasses, ...).
    executor: where the jobs run; see :func:`resolve_executor` (default: a local process
        pool with one worker per usable CPU, at most one per job).
    progress: show a tqdm bar that advances as jobs finish (in any order).
    raise_on_error: if True, raise :class:`SweepError` after all jobs finished when any of
        them failed; otherwise failed jobs are :class:`JobFailure` entries in the returned
        list and a :class:`SweepWarning` names them with their configs.
    desc: label of the progress bar.

    Returns
    -------
    ``list`` of length ``len(configs)``: ``results[i]`` is ``fn(configs[i])`` or a
    :class:`JobFailure`.
    """
    if not callable(fn):
        raise TypeError(f"Expected a callable job function, got {type(fn).__name__} {fn!r}")
    configs = list(configs)
    results: list[Any] = [None] * len(configs)
    if not configs:
        return results
    from tqdm.auto import tqdm

    job = _Job(fn)
    failed: list[JobFailure] = []
    with executor_scope(executor, n_jobs=len(configs)) as ex:
        _check_picklable(fn, ex)
        futures: dict[Future, int] = {}
        try:
            for i, config in enumerate(configs):
                futures[ex.submit(job, config)] = i
            with tqdm(total=len(configs), desc=desc, disable=not progress, unit="job",
                      dynamic_ncols=True) as bar:
                for future in _as_finished(futures):
                    i = futures[future]
                    results[i] = _outcome(future, i, configs[i])
                    if isinstance(results[i], JobFailure):
                        failed.append(results[i])
                        bar.set_postfix(failed=len(failed))
                    bar.update(1)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        if isinstance(ex, ProcessPoolExecutor):
            failed = _rerun_after_broken_pool(job, configs, results, failed, ex)
    if failed:
        failed.sort(key=lambda f: f.index)
        if raise_on_error:
            raise SweepError(results, failed)
        warnings.warn(_failure_report(failed, len(configs)), SweepWarning, stacklevel=2)
    return results


_DIED = ("the process running this job died (killed by a signal or out of memory, "
         "os._exit, or a crash in C code)")


def _rerun_after_broken_pool(job: _Job, configs: list[Any], results: list[Any],
                             failed: list[JobFailure], ex: ProcessPoolExecutor
                             ) -> list[JobFailure]:
    """Re-run, each in a process of its own, the jobs lost when a process-pool worker died.

    When one worker of a ``ProcessPoolExecutor`` dies, every unfinished job of the pool fails
    with ``BrokenProcessPool``, so one crashing job would take all pending ones with it.
    Jobs are pure, so those jobs are run again, isolated (one fresh single-worker pool per
    job, as many at a time as the pool had workers): the others complete, and only a job
    that kills its own process again is reported, as the one that died.
    """
    from concurrent.futures.process import BrokenProcessPool

    lost = [f.index for f in failed if f.error_type == BrokenProcessPool.__name__]
    if not lost:
        return failed
    n = max(1, min(len(lost), int(getattr(ex, "_max_workers", 0) or available_cpus())))
    context = getattr(ex, "_mp_context", None)

    def isolated(i: int) -> Any:
        with _process_pool(1, mp_context=context) as pool:
            future = pool.submit(job, configs[i])
            try:
                future.result()
            except BrokenProcessPool as exc:
                tb = "".join(traceback.format_exception(exc))
                return JobFailure(i, configs[i], type(exc).__name__, _DIED, tb, "")
            except Exception:  # noqa: BLE001 - turned into a JobFailure by _outcome
                pass
            return _outcome(future, i, configs[i])

    with ThreadPoolExecutor(n) as threads:
        for i, outcome in zip(lost, threads.map(isolated, lost)):
            results[i] = outcome
    still = {i for i in lost if isinstance(results[i], JobFailure)}
    return [f for f in failed if f.index not in set(lost)] + [results[i] for i in sorted(still)]


def _outcome(future: Future, index: int, config: Any) -> Any:
    """The result of a finished job, or its :class:`JobFailure`."""
    try:
        value = future.result()
    except Exception as exc:  # noqa: BLE001 - the job never ran (pickling, dead worker)
        tb = "".join(traceback.format_exception(exc))
        return JobFailure(index, config, type(exc).__name__, str(exc), tb, "")
    if isinstance(value, _Crashed):
        return JobFailure(index, config, value.error_type, value.message, value.traceback,
                          value.where)
    return value


class _CallableModule(types.ModuleType):
    """Lets ``ltlrl.experiments.sweep(fn, configs, ...)`` call :func:`sweep` while
    ``ltlrl.experiments.sweep`` stays this module (``from ltlrl.experiments.sweep import
    job_seeds`` and ``import ltlrl.experiments.sweep as m`` keep working).

    A module-level ``__getattr__`` (PEP 562) cannot do this: it customises attribute
    lookup, not calls, and the import system binds ``ltlrl.experiments.sweep`` to the
    module object itself. Setting the module's ``__class__`` to a ``ModuleType`` subclass is
    the mechanism the Python reference gives for behaviour beyond attribute lookup
    ("Customizing module attribute access"); every other module attribute is unchanged.
    """

    def __call__(self, fn: Callable[[Any], Any], configs: Iterable[Any], **kwargs: Any
                 ) -> list[Any]:
        return sweep(fn, configs, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
