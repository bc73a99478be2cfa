"""compare(): seeds, executors, JSON schema, plot."""

from __future__ import annotations

import importlib

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from ltlrl.learners import ComparisonResult, TaskReward, Variant, compare
from tests.learners.conftest import Chapter4DFA, thesis_critic
from tests.learners.test_learning import SMALL_MAP


@pytest.fixture(scope="module")
def product():
    envs = importlib.import_module("ltlrl.envs")
    compose = importlib.import_module("ltlrl.product.compose").compose
    return compose(envs.GridWorld.from_ascii(SMALL_MAP, slip=0.1).to_mdp(), Chapter4DFA())


def _variants():
    return [Variant("shaped", critic_init=thesis_critic, hyperparameters={"horizon": 50}),
            Variant("unshaped", hyperparameters={"horizon": 50}),
            Variant("q-learning", learner="q_learning", hyperparameters={"horizon": 50}),
            Variant("reinforce", learner="reinforce",
                    hyperparameters={"horizon": 50, "alpha": 3.0})]


def test_compare_schema_plot_and_reproducibility(product, tmp_path):
    with ThreadPoolExecutor(2) as ex:
        res = compare(product, _variants(), runs=3, iterations=30, seed=7, executor=ex,
                      spec="task", map="small", progress=False)
    path = res.save_json(tmp_path / "results.json")
    d = json.loads(path.read_text())
    assert set(d) >= {"spec", "map", "pmax", "runs", "iterations", "variants"}
    assert d["runs"] == 3 and d["iterations"] == 30 and 0.9 < d["pmax"] < 1.0
    for name in ("shaped", "unshaped", "q-learning", "reinforce"):
        v = d["variants"][name]
        assert len(v["mean_return"]) == 3 and len(v["mean_return"][0]) == 30
        assert len(v["success_rate"]) == 3 and len(v["first_success"]) == 3
        assert all(0.0 <= p <= d["pmax"] + 1e-9 for p in v["final_success_probability"])
    # final_success_probability is the exact value of the run's final policy
    assert d["variants"]["shaped"]["final_success_probability"] == pytest.approx(
        list(res.variants["shaped"].final_success_probability))
    png = res.plot(tmp_path / "learning_curves.png")
    assert png.stat().st_size > 10_000
    back = ComparisonResult.load_json(path)
    np.testing.assert_array_equal(back.variants["shaped"].mean_return,
                                  res.variants["shaped"].mean_return)
    # same seed -> same numbers, whatever the executor (here the default process pool)
    again = compare(product, _variants()[:1], runs=3, iterations=30, seed=7, progress=False)
    np.testing.assert_array_equal(again.variants["shaped"].mean_return,
                                  res.variants["shaped"].mean_return)
    np.testing.assert_allclose(again.variants["shaped"].final_success_probability,
                               res.variants["shaped"].final_success_probability)
    # runs are independent: different seeds give different curves
    curves = res.variants["shaped"].mean_return
    assert not np.array_equal(curves[0], curves[1])
    assert "shaped" in res.summary()


def test_compare_bad_input(product):
    with pytest.raises(ValueError, match="distinct variant names"):
        compare(product, [Variant("a"), Variant("a")], runs=1, iterations=1, seed=0)
    with pytest.raises(ValueError, match="learner in"):
        Variant("x", learner="sarsa")
    with pytest.raises(ValueError, match="hyperparameters of actor_critic"):
        Variant("x", hyperparameters={"epsilon": 0.1})
    with pytest.raises(ValueError, match=r"critic_init of variant 'bad'.*shape \(126,\)"):
        compare(product, [Variant("bad", critic_init=np.zeros(3))], runs=1, iterations=1,
                seed=0)
    with pytest.raises(ValueError, match="violation='stay'"):
        compare(product, [Variant("p", reward=TaskReward(violation="penalty", penalty=-5))],
                runs=1, iterations=1, seed=0)


def test_success_probabilities_agree_with_the_product_stage():
    """pmax and a policy's success probability on the real chapter-4 pipeline (translate +
    compose, finite semantics) agree with ltlrl.product's max_satisfaction/evaluate_policy."""
    ltl = importlib.import_module("ltlrl.ltl")
    envs = importlib.import_module("ltlrl.envs")
    prod_mod = importlib.import_module("ltlrl.product")
    from ltlrl.learners import max_reachability_probability, reachability_probability
    mdp = envs.chapter4_world().to_mdp()
    product = prod_mod.compose(mdp, ltl.translate(envs.CHAPTER4_TASK, semantics="finite"))
    fail = product.rejecting | product.violating
    pmax, pol = max_reachability_probability(product, product.accepting, avoid=fail)
    sat = prod_mod.max_satisfaction(mdp, envs.CHAPTER4_TASK, semantics="finite")
    assert pmax[product.initial] == pytest.approx(sat.probability, abs=1e-9)
    rng = np.random.default_rng(0)
    for policy in (pol, rng.integers(0, 4, size=product.n_states)):
        ours = reachability_probability(product, policy, product.accepting, avoid=fail)
        theirs = prod_mod.evaluate_policy(product, policy, semantics="finite")
        np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_compare_through_a_dask_executor(product):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2,
                            dashboard_address=None) as client:
        res = compare(product, _variants()[:2], runs=2, iterations=5, seed=3,
                      executor=client.get_executor(), progress=False)
    with ThreadPoolExecutor(2) as ex:
        ref = compare(product, _variants()[:2], runs=2, iterations=5, seed=3, executor=ex,
                      progress=False)
    for name in ("shaped", "unshaped"):
        np.testing.assert_array_equal(res.variants[name].mean_return,
                                      ref.variants[name].mean_return)


def test_a_failing_run_is_reported_with_its_variant_after_the_others_finish(product):
    good = Variant("good", critic_init=thesis_critic)
    bad = Variant("bad", hyperparameters={"alpha": -1.0})  # rejected inside each run
    with ThreadPoolExecutor(2) as pool:
        with pytest.raises(RuntimeError) as info:
            compare(product, [good, bad], runs=2, iterations=1, seed=0, executor=pool,
                    progress=False)
    message = str(info.value)
    assert message.startswith("2 of 4 runs failed")
    assert "variant 'bad' run 0" in message and "variant 'bad' run 1" in message
    assert "'good'" not in message and "alpha" in message


def _synthetic_result(curve, first, pmax=0.8, pmax_bounded=0.5):
    from ltlrl.learners.compare import ComparisonResult, VariantResult

    runs, n = np.asarray(curve).shape
    v = VariantResult(
        mean_return=np.zeros((runs, 40)), success_rate=np.zeros((runs, 40)),
        violation_rate=np.zeros((runs, 40)), first_success=first,
        final_success_probability=np.asarray(curve)[:, -1],
        final_greedy_success_probability=np.asarray(curve)[:, -1], final_value=None,
        steps=np.zeros(runs, dtype=int), seconds=np.zeros(runs),
        description={"hyperparameters": {"rollouts": 10}},
        final_bounded_success_probability=np.asarray(curve)[:, -1],
        success_probability_curve=np.asarray(curve, dtype=float),
        curve_iterations=np.arange(n) * 10, horizon=120)
    return ComparisonResult(spec="F a", map=None, pmax=pmax, runs=runs, iterations=40, seed=0,
                            variants={"x": v}, pmax_bounded=pmax_bounded, horizon=120,
                            backend="builtin")


def test_episodes_to_reach_summary_warning_plot_and_json_round_trip(tmp_path):
    """Episodes until the curve first reaches a level (10 episodes per iteration, a point
    every 10 iterations), the 90% column measured against the bounded Pmax, a warning for a
    variant that never succeeded, and a lossless JSON round trip of the new fields."""
    curve = [[0.0, 0.2, 0.46, 0.3, 0.49], [0.0, 0.0, 0.1, 0.2, 0.3]]
    r = _synthetic_result(curve, first=[3, None])
    v = r.variants["x"]
    assert v.episodes_to_reach(0.45) == [200, None]  # point 2 = iteration 20 = 200 episodes
    assert r.reference == 0.5
    text = r.summary()
    assert "within 120 steps 0.5000" in text and "1/2" in text  # 0.49 >= 0.45, 0.3 < 0.45
    assert "warning" not in text
    never = _synthetic_result(curve, first=[None, None])
    assert "warning: no run of 'x' ever reached the goal" in never.summary()
    png = r.plot(tmp_path / "c.png")
    assert png.stat().st_size > 10_000
    back = type(r).load_json(r.save_json(tmp_path / "r.json"))
    assert back.pmax_bounded == 0.5 and back.horizon == 120 and back.backend == "builtin"
    bv = back.variants["x"]
    np.testing.assert_array_equal(bv.success_probability_curve, v.success_probability_curve)
    np.testing.assert_array_equal(bv.curve_iterations, v.curve_iterations)
    assert bv.horizon == 120 and bv.episodes_to_reach(0.45) == [200, None]


def test_failed_runs_are_run_failures_with_variant_run_and_seed(product):
    """As sweep's JobFailure: each failed run says which variant, run and seed; the error is
    the RuntimeError above (same message), with the structured failures attached."""
    from ltlrl.learners.compare import ComparisonError, RunFailure

    good = Variant("good", critic_init=thesis_critic)
    bad = Variant("bad", learner="q_learning", hyperparameters={"epsilon": 2.0})
    with ThreadPoolExecutor(2) as pool, pytest.raises(ComparisonError) as info:
        compare(product, [bad, good], runs=3, iterations=1, seed=4, executor=pool,
                progress=False)
    failures = info.value.failures
    assert [(f.variant, f.run, f.seed, f.spawn_key) for f in failures] == [
        ("bad", 0, 4, (0,)), ("bad", 1, 4, (1,)), ("bad", 2, 4, (2,))]
    assert all(isinstance(f, RunFailure) and f.error_type == "ValueError"
               and "epsilon" in f.message and "Traceback" in f.traceback for f in failures)
    assert str(info.value).startswith("3 of 6 runs failed")
    assert failures[1].summary() in str(info.value)
    assert isinstance(info.value, RuntimeError)
    # it crosses a process pool intact (when compare() itself runs as a job)
    import pickle

    back = pickle.loads(pickle.dumps(info.value))
    assert str(back) == str(info.value) and back.failures == failures


def test_compare_rejects_what_is_not_a_variant_by_name(product):
    # (a string used to fail with AttributeError: 'str' object has no attribute 'name')
    with pytest.raises(ValueError, match="Expected Variant objects, got str"):
        compare(product, ["shaped"], runs=1, iterations=1, seed=0)


def test_ctrl_c_stops_the_default_pool_at_once(product):
    """Ctrl-C (a real SIGINT to this process) during a comparison on the default pool: the
    workers (which ignore SIGINT) are terminated and compare() raises KeyboardInterrupt at
    once, instead of waiting for every submitted run (here about a minute each)."""
    import multiprocessing
    import os
    import signal
    import threading
    import time

    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            compare(product, [Variant("long")], runs=2, iterations=20_000, seed=0,
                    progress=False)
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 12.0
    assert not multiprocessing.active_children()  # no worker left running
