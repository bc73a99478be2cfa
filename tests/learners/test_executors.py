"""The one local process pool of compare() and sweep() (ltlrl.learners.executors)."""

from __future__ import annotations

import os
import signal

import pytest

from ltlrl.learners.executors import (
    as_finished,
    available_cpus,
    default_executor,
    local_process_pool,
)


def _sigint_handler() -> int:
    return int(signal.getsignal(signal.SIGINT))


def test_cpu_count_honours_the_affinity_mask_and_sweep_uses_the_same():
    from ltlrl.experiments import sweep as sweep_module

    if hasattr(os, "sched_getaffinity"):
        assert available_cpus() == len(os.sched_getaffinity(0))
    assert available_cpus() >= 1
    assert sweep_module.available_cpus() == available_cpus()


def test_default_pool_has_one_worker_per_cpu_at_most_one_per_job_and_ignores_sigint():
    with default_executor(1) as one:
        assert one._max_workers == 1
        assert one.submit(_sigint_handler).result() == int(signal.SIG_IGN)
    with default_executor(10_000) as many:
        assert many._max_workers == available_cpus()
    with pytest.raises(ValueError):
        local_process_pool(0)  # ProcessPoolExecutor's own check: max_workers must be > 0


_STOP_AFTER_CANCEL = """
import time
import numpy as np
from ltlrl.learners.executors import local_process_pool, stop_pool_now

def job(data):
    time.sleep(30)


pool = local_process_pool(2)
futures = [pool.submit(job, np.ones(300_000)) for _ in range(8)]  # 2.4 MB each
time.sleep(2.0)
for f in futures:
    f.cancel()  # what sweep() does on Ctrl-C before its executor scope stops the pool
stop_pool_now(pool)
print("stopped", flush=True)
"""


def test_stop_pool_now_after_cancelled_futures_lets_the_interpreter_exit():
    """Python 3.11's pool fails on futures cancelled from outside when its workers are
    terminated (InvalidStateError) and then hangs at exit on a large job still being sent
    to the dead worker; stop_pool_now must leave nothing that blocks the exit."""
    import subprocess
    import sys
    import time

    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", _STOP_AFTER_CANCEL], capture_output=True,
                          text=True, timeout=30, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "stopped", done.stderr
    assert "InvalidStateError" not in done.stderr
    assert time.perf_counter() - start < 20.0


def test_ctrl_c_is_handled_while_waiting_even_when_another_thread_receives_the_signal():
    """A SIGINT delivered to a thread other than the main one (as happens once a native
    library such as stormpy has started threads) only sets Python's flag: as_completed's lock
    wait would sleep through it until a job finishes; as_finished wakes and raises at once."""
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor

    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()  # created before the mask below: this thread can receive SIGINT
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    release = threading.Event()
    try:
        with ThreadPoolExecutor(1) as pool:
            future = pool.submit(release.wait, 30.0)
            start = time.perf_counter()
            try:
                with pytest.raises(KeyboardInterrupt):
                    for _ in as_finished([future]):
                        pass
            finally:
                release.set()
            assert time.perf_counter() - start < 5.0
            assert future.result() is True  # the job itself was left to finish
    finally:
        timer.cancel()
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
