"""The local process pool that :func:`ltlrl.learners.compare` and
:func:`ltlrl.experiments.sweep.sweep` start by default, and the CPU count that sizes it.

Dependency-free (standard library only), so that both stages share one pool: ``compare``
cannot import ``ltlrl.experiments`` (a higher stage), and ``ltlrl.experiments.sweep`` calls
these (its ``available_cpus`` is the one here; it imports this module when it needs it, so
that importing ``sweep`` does not import all of ``ltlrl.learners``).

- :func:`available_cpus`: the CPUs this process may run on (``os.process_cpu_count`` on
  Python >= 3.13, else the scheduler affinity), not the machine's ``os.cpu_count()``: in a
  container or under ``taskset`` the two differ;
- :func:`local_process_pool`: a ``ProcessPoolExecutor`` whose workers ignore ``SIGINT`` (after
  Ctrl-C only the parent stops the pool, so no worker prints a traceback of its own);
- :func:`default_executor`: that pool with one worker per usable CPU, at most one per job;
- :func:`stop_pool_now`: shut such a pool down without waiting (after Ctrl-C or an error):
  since its workers ignore ``SIGINT``, the parent has to stop them.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from typing import Any

__all__ = ["as_finished", "available_cpus", "default_executor", "local_process_pool",
           "stop_pool_now"]


def available_cpus() -> int:
    """Number of CPUs this process may run on (affinity-aware; at least 1)."""
    count = getattr(os, "process_cpu_count", None)  # Python >= 3.13
    if count is not None:
        n = count()
    elif hasattr(os, "sched_getaffinity"):
        n = len(os.sched_getaffinity(0))
    else:  # pragma: no cover - macOS / Windows
        n = os.cpu_count()
    return max(1, int(n or 1))


def local_process_pool(n: int, **kwargs: Any) -> ProcessPoolExecutor:
    """A process pool of ``n`` workers that ignore SIGINT (:func:`_worker_ignores_sigint`);
    ``kwargs`` go to ``ProcessPoolExecutor`` (e.g. ``mp_context``).

    Its call queue also ignores a broken pipe: after Ctrl-C the workers are terminated and
    the pool's feeder thread may still be
    sending the "stop" sentinels to them (:func:`stop_pool_now`); without this it would print
    a ``BrokenPipeError`` traceback while the interpreter exits (the pool is marked broken
    either way)."""
    pool = ProcessPoolExecutor(n, initializer=_worker_ignores_sigint, **kwargs)
    queue = getattr(pool, "_call_queue", None)
    if queue is not None and hasattr(queue, "_ignore_epipe"):
        queue._ignore_epipe = True  # read when its feeder thread starts (first submit)
    return pool


def default_executor(n_jobs: int) -> ProcessPoolExecutor:
    """The default executor for ``n_jobs`` independent jobs: :func:`local_process_pool` with
    one worker per usable CPU (:func:`available_cpus`), at most one per job, at least one."""
    return local_process_pool(max(1, min(int(n_jobs), available_cpus())))


def stop_pool_now(ex: Executor) -> None:
    """Shut a pool down without waiting for its running jobs (after Ctrl-C): pending jobs
    are cancelled and a process pool's workers are terminated.

    Futures the caller cancelled before are dropped from the pool's queue first: Python 3.11
    (fixed in 3.12) fails on them when it finds its workers dead (``InvalidStateError`` in
    the pool's manager thread, before it closes its call queue), and the interpreter then
    hangs at exit on a large job still being sent to a dead worker."""
    pending = getattr(ex, "_pending_work_items", None)
    if isinstance(pending, dict):  # a ProcessPoolExecutor's work items by id
        for work_id, item in list(pending.items()):
            if item.future.cancelled():
                pending.pop(work_id, None)
    processes = list((getattr(ex, "_processes", None) or {}).values())
    for proc in processes:  # first stop the workers (reaped, so no longer "alive"), ...
        try:
            proc.terminate()
            proc.join(timeout=5)
        except Exception:  # noqa: BLE001 - already gone  # pragma: no cover
            pass
    ex.shutdown(wait=False, cancel_futures=True)  # ... then the pool: nothing is sent to them


def _worker_ignores_sigint() -> None:
    """Process-pool initializer: Ctrl-C reaches the whole process group; only the parent
    handles it (it stops the pool), so the workers print no tracebacks of their own."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def as_finished(futures: Iterable[Future], *, poll: float = 0.25) -> Iterator[Future]:
    """Yield ``futures`` as they finish, like :func:`concurrent.futures.as_completed`, but
    waking every ``poll`` seconds, so that a Ctrl-C is handled at once.

    ``as_completed`` blocks the main thread in one lock wait; a SIGINT is turned into
    ``KeyboardInterrupt`` only when that wait is interrupted, which does not happen when the
    kernel delivers the signal to another thread of the process -- as it does once a native
    library (stormpy, loaded to read a PRISM model) has started threads of its own. Ctrl-C then
    waited for every submitted job."""
    pending = set(futures)
    while pending:
        done, pending = wait(pending, timeout=poll, return_when=FIRST_COMPLETED)
        yield from done
