"""Tests of ltlrl.experiments.sweep: local pools, Dask, failures, executor specifications."""

from __future__ import annotations

import os
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import scipy.sparse as sp

from ltlrl.experiments.sweep import (
    DaskNotAvailableError,
    ExecutorSpecError,
    JobFailure,
    SerialExecutor,
    SweepError,
    SweepWarning,
    executor_scope,
    failures,
    job_seeds,
    parse_executor_spec,
    resolve_executor,
    sweep,
)


# Module-level job functions, so that process pools and Dask workers can import them.
def value_iteration_job(config: dict) -> dict:
    """Value iteration on a random sparse MDP drawn from ``config["seed"]``.

    Real numeric work whose result depends on every random draw, so any difference in
    seeding or ordering between executors changes the returned values.
    """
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
    return {"seed": config["seed"], "pid": os.getpid(), "values": v, "policy": (reward + config["gamma"] * (
        transitions @ v).reshape(n_states, n_actions)).argmax(1)}


def sometimes_failing_job(config: dict) -> float:
    if config["fail"]:
        raise ValueError(f"bad parameter {config['x']}")
    return float(np.random.default_rng(config["x"]).normal(size=100).sum())


def _configs(n: int = 6) -> list[dict]:
    return [{"seed": s, "states": 300, "iterations": 60, "gamma": 0.9}
            for s in job_seeds(2026, n)]


def _assert_same(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra["seed"] == rb["seed"]
        np.testing.assert_array_equal(ra["values"], rb["values"])  # bit-identical
        np.testing.assert_array_equal(ra["policy"], rb["policy"])


@pytest.fixture(scope="module")
def process_pool_results() -> list[dict]:
    return sweep(value_iteration_job, _configs(), executor="local:2", progress=False)


def test_results_are_in_config_order_and_depend_on_the_seed(process_pool_results):
    configs = _configs()
    assert [r["seed"] for r in process_pool_results] == [c["seed"] for c in configs]
    # Different seeds give different MDPs, hence different values.
    assert not np.allclose(process_pool_results[0]["values"], process_pool_results[1]["values"])
    # Each result is what the function gives when called directly.
    direct = value_iteration_job(configs[3])
    np.testing.assert_array_equal(direct["values"], process_pool_results[3]["values"])


def test_serial_threads_and_process_pool_agree(process_pool_results):
    serial = sweep(value_iteration_job, _configs(), executor="serial", progress=False)
    assert {r["pid"] for r in serial} == {os.getpid()}
    assert os.getpid() not in {r["pid"] for r in process_pool_results}
    _assert_same(serial, process_pool_results)
    with ThreadPoolExecutor(2) as pool:  # a user's own executor is used and left running
        threads = sweep(value_iteration_job, _configs(), executor=pool, progress=False)
        assert pool.submit(int, "7").result() == 7
    _assert_same(threads, process_pool_results)


def test_dask_local_cluster_matches_process_pool(process_pool_results, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        on_client = sweep(value_iteration_job, _configs(), executor=client, progress=False)
        # The jobs really ran in the cluster's worker processes.
        worker_pids = set(client.run(os.getpid).values())
        assert len(worker_pids) == 2 and {r["pid"] for r in on_client} <= worker_pids
        # The same cluster addressed by its URL, as the --executor flag does.
        host_port = cluster.scheduler_address.removeprefix("tcp://")
        by_url = sweep(value_iteration_job, _configs(), executor=f"dask://{host_port}",
                       progress=False)
        # A failing job on Dask is reported with its config and the others complete.
        configs = [{"x": i, "fail": i == 2} for i in range(4)]
        with pytest.warns(SweepWarning, match="1 of 4 jobs failed"):
            mixed = sweep(sometimes_failing_job, configs, executor=client, progress=False)
        # A real learning experiment through the same cluster gives the numbers of a serial
        # run (the learners' jobs pickle and are seeded by their configs).
        from ltlrl.experiments.runner import run_experiment

        experiment = tmp_path / "tiny.toml"
        experiment.write_text("runs = 2\niterations = 2\nseed = 4\n"
                              "variants = ['shaped', 'unshaped']\n[learner]\nrollouts = 2\n")
        on_dask = run_experiment(experiment, out=tmp_path / "dask", executor=client,
                                 progress=False).result
        serial = run_experiment(experiment, out=tmp_path / "serial", executor="serial",
                                progress=False).result
        # The client we passed in is still usable.
        assert client.submit(sum, [1, 2]).result() == 3
    _assert_same(on_client, process_pool_results)
    _assert_same(by_url, process_pool_results)
    assert isinstance(mixed[2], JobFailure) and mixed[2].config == configs[2]
    assert "bad parameter 2" in mixed[2].traceback
    assert mixed[3] == sometimes_failing_job(configs[3])
    for name in ("shaped", "unshaped"):
        a, b = on_dask.variants[name], serial.variants[name]
        np.testing.assert_array_equal(a.mean_return, b.mean_return)
        np.testing.assert_array_equal(a.final_success_probability, b.final_success_probability)


@pytest.mark.parametrize("executor", ["local:2", "serial"])
def test_a_failing_job_is_reported_and_the_others_complete(executor):
    configs = [{"x": i, "fail": i in (1, 4)} for i in range(6)]
    with pytest.warns(SweepWarning) as record:
        results = sweep(sometimes_failing_job, configs, executor=executor, progress=False)
    message = str(record[0].message)
    assert "2 of 6 jobs failed" in message
    assert "job 1 (config {'x': 1, 'fail': True})" in message and "bad parameter 4" in message
    for i, (config, result) in enumerate(zip(configs, results)):
        if config["fail"]:
            assert isinstance(result, JobFailure) and not result
            assert (result.index, result.config, result.error_type) == (i, config, "ValueError")
            assert result.message == f"bad parameter {i}"
            assert "Traceback" in result.traceback and "sometimes_failing_job" in result.traceback
            assert result.where  # host:pid of the process that ran it
        else:
            assert result == sometimes_failing_job(config)
    assert [f.index for f in failures(results)] == [1, 4]


def test_raise_on_error_raises_after_every_job_finished():
    configs = [{"x": i, "fail": i == 0} for i in range(3)]
    with pytest.raises(SweepError, match="1 of 3 jobs failed") as info:
        sweep(sometimes_failing_job, configs, executor="serial", progress=False,
              raise_on_error=True)
    assert [type(r) for r in info.value.results] == [JobFailure, float, float]
    assert info.value.failures[0].config == configs[0]


def test_unpicklable_function_for_a_process_pool_is_a_clear_error():
    with pytest.raises(TypeError, match="module level"):
        sweep(lambda c: c, [1, 2], executor="local:2", progress=False)
    # Threads and serial need no pickling.
    assert sweep(lambda c: c * 2, [1, 2], executor="threads:2", progress=False) == [2, 4]


def test_empty_sweep_and_progress_bar(capsys):
    assert sweep(sometimes_failing_job, [], progress=False) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = sweep(sometimes_failing_job, [{"x": 0, "fail": False}], executor="serial",
                    progress=True, desc="demo")
    assert len(out) == 1
    assert "demo" in capsys.readouterr().err


def test_executor_specifications():
    assert parse_executor_spec(" Local:3 ") == "local:3"
    assert parse_executor_spec("4") == "local:4"
    assert parse_executor_spec("dask://scheduler:8786") == "dask://scheduler:8786"
    for bad, where in [("locl", "'locl'"), ("local:0", "'0'"), ("dask://host", "HOST:PORT"),
                       ("threads:x", "'x'")]:
        with pytest.raises(ExecutorSpecError, match=where):
            parse_executor_spec(bad)
    with pytest.raises(ExecutorSpecError, match="Expected an executor"):
        resolve_executor(3.5)
    assert isinstance(resolve_executor("serial"), SerialExecutor)
    with resolve_executor("local:1") as pool:
        assert pool._max_workers == 1
    with executor_scope(None, n_jobs=1) as pool:  # default pool never larger than the sweep
        assert pool._max_workers == 1
    mine = SerialExecutor()
    with executor_scope(mine) as ex:
        assert ex is mine
    assert mine.submit(int, "1").result() == 1  # not shut down by the scope


def test_missing_dask_gives_an_install_hint(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.startswith("dask"):
            raise ImportError("No module named 'dask'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(DaskNotAvailableError, match=r'pip install "ltlrl\[dask\]"'):
        resolve_executor("dask://localhost:8786")


def test_job_seeds_are_reproducible_and_distinct():
    assert job_seeds(7, 5) == job_seeds(7, 5)
    assert len(set(job_seeds(7, 50))) == 50
    assert job_seeds(7, 3) != job_seeds(8, 3)
    with pytest.raises(ValueError, match="Expected a non-negative"):
        job_seeds(1, -1)


def crashing_job(config: dict) -> int:
    if config["crash"]:
        os._exit(3)  # the worker process dies: a local process pool breaks
    return sum(np.random.default_rng(config["x"]).integers(0, 100, size=10).tolist())


def test_a_job_that_kills_its_worker_does_not_take_the_others_with_it():
    configs = [{"x": i, "crash": i == 1} for i in range(6)]
    with pytest.warns(SweepWarning, match="1 of 6 jobs failed"):
        results = sweep(crashing_job, configs, executor="local:2", progress=False)
    assert isinstance(results[1], JobFailure) and results[1].config == configs[1]
    assert results[1].error_type == "BrokenProcessPool" and "died" in results[1].message
    for i in (0, 2, 3, 4, 5):
        assert results[i] == crashing_job(configs[i])


def test_the_module_is_callable_as_in_the_issue():
    import ltlrl.experiments

    assert ltlrl.experiments.sweep(abs, [-3, 4], executor="serial", progress=False) == [3, 4]
    assert ltlrl.experiments.sweep.job_seeds(1, 2) == job_seeds(1, 2)
