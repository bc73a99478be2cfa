"""The one local process pool of compare() and sweep() (ltlrl.learners.executors)."""

from __future__ import annotations

import os
import signal

import pytest

from ltlrl.learners.executors import (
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
