"""Scaling of ``ltlrl.experiments.sweep`` on a local Dask cluster: 1 worker against 2.

A sweep of 40 independent jobs, each a value iteration on its own random sparse MDP
(drawn from the job's seed; about 0.5-1 s of single-core numpy/scipy work), runs on a
``dask.distributed.LocalCluster(processes=True, threads_per_worker=1)`` with 1 worker and
then with 2 workers.  Cluster start-up is not timed (each cluster first runs a warm-up job);
the timed part is one ``sweep(...)`` call from submission to the last result.  The results
of the two sweeps are checked to be bit-identical.

Run by hand:  python benchmarks/bench_sweep.py [--jobs 40] [--states 20000]
and record the printed numbers (with ``uptime`` load) in benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import scipy.sparse as sp

from ltlrl.experiments.sweep import available_cpus, job_seeds, sweep


def value_iteration_job(config: dict) -> dict:
    """Value iteration (Bellman optimality, gamma-discounted) on a random sparse MDP."""
    start = time.process_time()
    rng = np.random.default_rng(config["seed"])
    n_states, n_actions, branching = config["states"], 4, 5
    rows = np.repeat(np.arange(n_states * n_actions), branching)
    cols = rng.integers(0, n_states, size=rows.size)
    probs = rng.random(rows.size).reshape(-1, branching)
    probs /= probs.sum(axis=1, keepdims=True)
    transitions = sp.csr_matrix((probs.ravel(), (rows, cols)),
                                shape=(n_states * n_actions, n_states))
    reward = rng.normal(size=(n_states, n_actions))
    v = np.zeros(n_states)
    for _ in range(config["iterations"]):
        v = (reward + config["gamma"] * (transitions @ v).reshape(n_states, n_actions)).max(1)
    return {"values": v, "cpu_seconds": time.process_time() - start}


def _timed_sweep(n_workers: int, configs: list[dict], *,
                 malloc_trim: bool) -> tuple[float, list[dict]]:
    import dask
    from dask.distributed import Client, LocalCluster

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    if not malloc_trim:
        environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}), LocalCluster(n_workers=n_workers, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.submit(value_iteration_job, {**configs[0], "iterations": 1}).result()  # warm-up
        start = time.perf_counter()
        results = sweep(value_iteration_job, configs, executor=client, progress=False)
        return time.perf_counter() - start, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=40)
    parser.add_argument("--states", type=int, default=20_000)
    parser.add_argument("--iterations", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--malloc-trim", choices=["dask", "off", "both"], default="both",
                        help="keep Dask's MALLOC_TRIM_THRESHOLD_ worker setting, drop it, "
                             "or measure both (default)")
    args = parser.parse_args()
    configs = [{"seed": s, "states": args.states, "iterations": args.iterations,
                "gamma": 0.95} for s in job_seeds(args.seed, args.jobs)]

    import distributed  # noqa: F401 - loads Dask's distributed config defaults

    print(f"machine: {platform.processor() or platform.machine()}, "
          f"{available_cpus()} usable CPUs, Python {platform.python_version()}, "
          f"dask {distributed.__version__}")
    print(f"jobs: {args.jobs} x value iteration, {args.states} states x 4 actions, "
          f"{args.iterations} sweeps")
    load_before = os.getloadavg()
    reference = None
    modes = [True, False] if args.malloc_trim == "both" else [args.malloc_trim == "dask"]
    for malloc_trim in modes:
        t1, r1 = _timed_sweep(1, configs, malloc_trim=malloc_trim)
        t2, r2 = _timed_sweep(2, configs, malloc_trim=malloc_trim)
        reference = reference or r1
        for a, b, c in zip(r1, r2, reference):
            np.testing.assert_array_equal(a["values"], b["values"])
            np.testing.assert_array_equal(a["values"], c["values"])
        cpu = np.array([r["cpu_seconds"] for r in r1 + r2])
        label = ("Dask default worker env (MALLOC_TRIM_THRESHOLD_=65536)" if malloc_trim
                 else "without MALLOC_TRIM_THRESHOLD_ in the worker env")
        print(f"-- {label}: CPU per job {cpu.mean():.2f} s "
              f"(min {cpu.min():.2f}, max {cpu.max():.2f})")
        print(f"   1 worker : {t1:6.2f} s wall")
        print(f"   2 workers: {t2:6.2f} s wall")
        print(f"   speed-up : {t1 / t2:.2f}x  (ideal 2.00x); results bit-identical")
    load_after = os.getloadavg()
    print(f"load average (1/5/15 min) before {load_before[0]:.2f}/{load_before[1]:.2f}/"
          f"{load_before[2]:.2f}, after {load_after[0]:.2f}/{load_after[1]:.2f}/"
          f"{load_after[2]:.2f}")


if __name__ == "__main__":
    main()
