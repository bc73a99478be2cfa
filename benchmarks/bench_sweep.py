"""Scaling of ``ltlrl.experiments.sweep`` on a local Dask cluster: 1 worker against 2.

A sweep of 40 independent jobs, each a value iteration on its own random sparse MDP
(drawn from the job's seed; about 0.4-0.9 s of single-core numpy/scipy work), runs on a
``dask.distributed.LocalCluster(processes=True, threads_per_worker=1)`` with 1 worker and
on one with 2 workers.  Both clusters are started first (start-up is not timed) and the
40-job sweep runs on them in the order 1, 2, 2, 1 workers, so that load changes on a shared
machine hit both sides alike; the timed part is one ``sweep(...)`` call from submission to
the last result.  All four sweeps are checked to give bit-identical results.

Dask's nanny starts workers with ``MALLOC_TRIM_THRESHOLD_=65536``, which turns off glibc's
dynamic mmap threshold: every numpy temporary above 128 kB is then mmapped and unmapped
again, and this job costs about twice the CPU time it costs in a plain process.
``--malloc-trim both`` measures with and without that setting.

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


def _own_session() -> str:
    """Run in a worker: make it the leader of a new session, hence its own scheduling group.

    Linux with ``sched_autogroup_enabled = 1`` shares the CPU fairly between *sessions*, not
    processes: on a machine shared with other users' sessions, two workers started from one
    session get together the share one worker would get, and a 1-vs-2-worker comparison
    measures nothing.  Each worker in a session of its own competes as a worker on its own
    machine (or started by its own ``dask worker`` command) would.
    """
    try:
        os.setsid()
    except OSError:
        pass  # already a session leader
    try:
        with open("/proc/self/autogroup") as f:
            return f.read().strip()
    except OSError:
        return "no autogroup"


def _cluster(n_workers: int, malloc_trim: bool, own_session: bool):
    import dask
    from dask.distributed import Client, LocalCluster

    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
    if not malloc_trim:
        environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        cluster = LocalCluster(n_workers=n_workers, processes=True, threads_per_worker=1,
                               dashboard_address=":0")
    client = Client(cluster)
    if own_session:
        groups = sorted(client.run(_own_session).values())
        print(f"   {n_workers}-worker cluster, worker scheduling groups: {', '.join(groups)}",
              flush=True)
    return cluster, client


def _timed(client, configs: list[dict]) -> tuple[float, float, list[dict]]:
    load = os.getloadavg()[0]
    start = time.perf_counter()
    results = sweep(value_iteration_job, configs, executor=client, progress=False)
    return time.perf_counter() - start, load, results


def measure(configs: list[dict], *, malloc_trim: bool, own_session: bool) -> dict:
    """Both clusters alive at once; sweeps in the order 1, 2, 2, 1 workers (ABBA), so that a
    load change on the shared machine during the measurement affects both sides alike."""
    c1, k1 = _cluster(1, malloc_trim, own_session)
    c2, k2 = _cluster(2, malloc_trim, own_session)
    try:
        for k in (k1, k2):  # warm-up: import numpy/scipy in every worker
            k.gather(k.map(value_iteration_job, [{**configs[0], "iterations": 1}] * 2,
                           pure=False))
        order = [(1, k1), (2, k2), (2, k2), (1, k1)]
        runs = [(n, *_timed(k, configs)) for n, k in order]
    finally:
        for k, c in ((k1, c1), (k2, c2)):
            k.close()
            c.close()
    ref = runs[0][3]
    for _, _, _, res in runs[1:]:
        for a, b in zip(ref, res):
            np.testing.assert_array_equal(a["values"], b["values"])
    t1 = [t for n, t, _, _ in runs if n == 1]
    t2 = [t for n, t, _, _ in runs if n == 2]
    cpu = np.array([r["cpu_seconds"] for _, _, _, res in runs for r in res])
    share = [sum(r["cpu_seconds"] for r in res) / t for _, t, _, res in runs]
    return {"runs": [(n, t, load, c) for (n, t, load, _), c in zip(runs, share)],
            "t1": sum(t1) / 2,
            "t2": sum(t2) / 2, "speedup": sum(t1) / sum(t2), "cpu": cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=40)
    parser.add_argument("--states", type=int, default=20_000)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--malloc-trim", choices=["dask", "off", "both"], default="dask",
                        help="keep Dask's MALLOC_TRIM_THRESHOLD_ worker setting (default), "
                             "drop it, or measure both")
    parser.add_argument("--same-session", action="store_true",
                        help="leave the workers in this session (see _own_session)")
    args = parser.parse_args()
    configs = [{"seed": s, "states": args.states, "iterations": args.iterations,
                "gamma": 0.95} for s in job_seeds(args.seed, args.jobs)]
    import logging

    import distributed  # noqa: F401 - loads Dask's distributed config defaults

    logging.getLogger("distributed").setLevel(logging.ERROR)

    print(f"machine: {platform.processor() or platform.machine()}, "
          f"{available_cpus()} usable CPUs, Python {platform.python_version()}, "
          f"dask {distributed.__version__}", flush=True)
    print(f"jobs: {args.jobs} x value iteration, {args.states} states x 4 actions, "
          f"{args.iterations} sweeps; workers in "
          f"{'this session' if args.same_session else 'a session each'}", flush=True)
    modes = [True, False] if args.malloc_trim == "both" else [args.malloc_trim == "dask"]
    for malloc_trim in modes:
        m = measure(configs, malloc_trim=malloc_trim, own_session=not args.same_session)
        label = ("Dask default worker env (MALLOC_TRIM_THRESHOLD_=65536)" if malloc_trim
                 else "without MALLOC_TRIM_THRESHOLD_ in the worker env")
        cpu = m["cpu"]
        print(f"-- {label}: CPU per job {cpu.mean():.2f} s "
              f"(min {cpu.min():.2f}, max {cpu.max():.2f})")
        for n, t, load, share in m["runs"]:
            print(f"   {n} worker{'s' if n > 1 else ' '}: {t:7.2f} s wall, job CPU / wall "
                  f"{share:.2f} cores (1-min load average at start {load:.2f})")
        print(f"   mean 1 worker {m['t1']:.2f} s, 2 workers {m['t2']:.2f} s: "
              f"speed-up {m['speedup']:.2f}x (ideal 2.00x); results bit-identical",
              flush=True)
    print("load average at the end (1/5/15 min): "
          + "/".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
