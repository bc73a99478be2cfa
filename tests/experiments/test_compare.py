"""``ltlrl compare`` and :func:`ltlrl.experiments.comparison.run_comparison` (tiny budgets),
plus the chapter-4 learning claim through the automatic decomposition."""

from __future__ import annotations


import json

import numpy as np
import pytest

from ltlrl.cli import main  # noqa: E402
from ltlrl.experiments.comparison import (VARIANTS, build_task, make_variants,  # noqa: E402
                                          run_comparison)

SCHEMA = {"spec", "map", "pmax", "runs", "iterations", "variants"}
RUN_KEYS = {"mean_return", "success_rate", "first_success", "final_success_probability"}
SMALL_MAP = "S..#.\n..#1.\n....3\n"


def test_results_json_has_exactly_the_issue_schema(tmp_path):
    run = run_comparison(runs=2, iterations=3, seed=1, out=tmp_path, executor="serial",
                         progress=False)
    d = json.loads((tmp_path / "results.json").read_text())
    assert set(d) == SCHEMA
    assert d["runs"] == 2 and d["iterations"] == 3
    assert set(d["variants"]) == {"shaped", "unshaped"}
    for v in d["variants"].values():
        assert set(v) == RUN_KEYS
        assert np.array(v["mean_return"]).shape == (2, 3)
        assert np.array(v["success_rate"]).shape == (2, 3)
        assert len(v["first_success"]) == 2 and len(v["final_success_probability"]) == 2
        assert all(0.0 <= p <= 1.0 for p in v["final_success_probability"])
    # Pmax from max_satisfaction with the same (finite) semantics
    from ltlrl.envs import CHAPTER4_TASK, chapter4_world
    from ltlrl.product import max_satisfaction

    ref = max_satisfaction(chapter4_world().to_mdp(), CHAPTER4_TASK, semantics="finite")
    assert d["pmax"] == pytest.approx(ref.probability, abs=1e-9)
    assert 0.9 < d["pmax"] < 1.0
    assert d["map"].splitlines()[0].startswith("S")
    assert (tmp_path / "learning_curves.png").stat().st_size > 0
    assert (tmp_path / "details.json").is_file()
    assert "shaped" in run.summary()


def test_same_seed_same_result(tmp_path):
    a = run_comparison(runs=2, iterations=4, seed=3, out=None, executor="serial",
                       progress=False).result
    b = run_comparison(runs=2, iterations=4, seed=3, out=None, executor="serial",
                       progress=False).result
    for name in a.variants:
        np.testing.assert_array_equal(a.variants[name].mean_return, b.variants[name].mean_return)
        np.testing.assert_array_equal(a.variants[name].final_success_probability,
                                      b.variants[name].final_success_probability)


def test_potential_shaping_is_the_critic_initialisation():
    """Eq. 4.1 shaping by phi from a zero critic is the critic started at phi (Sec. 4.2): with
    the same seed the critics differ by exactly phi and the policies agree (until round-off,
    amplified by the large policy steps, separates them after a dozen iterations)."""
    from ltlrl.experiments.comparison import thesis_critic
    from ltlrl.learners import ActorCritic, TaskReward

    p = build_task().product
    phi = thesis_critic(p, 0.95)
    a = ActorCritic(p, TaskReward(), critic_init=phi, seed=0)
    b = ActorCritic(p, TaskReward(), potential=phi, seed=0)
    for _ in range(6):
        ra, rb = a.iterate(), b.iterate()
        assert ra == rb
        np.testing.assert_allclose(a.value, b.value + b.potential, atol=1e-12)
        np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
    assert np.abs(a.theta).max() > 0.1  # the runs did learn something


def test_chapter4_learning_claim_with_automatic_decomposition():
    """Shaped (Eq. 4.33 from the automatic decomposition) reaches 90% of Pmax within 2,000
    episodes in at least 3 of 4 runs; unshaped never gets above 0.5 (it finds no reward)."""
    r = run_comparison(runs=4, iterations=200, seed=0, out=None, progress=False,
                       preset="thesis").result
    shaped = r.variants["shaped"].final_success_probability
    unshaped = r.variants["unshaped"].final_success_probability
    assert np.sum(shaped >= 0.9 * r.pmax) >= 3, (shaped, r.pmax)
    assert unshaped.max() < 0.5, unshaped


def test_chapter4_learning_claim_in_the_thesis_penalty_setting():
    """The thesis's soft obstacles (-5, the agent may cross): with the default actor-critic
    (sequential critic update, alpha 3, beta 0.05) the shaped runs reach 90% of Pmax within
    2,000 episodes in at least 4 of 5 runs (60 of 60 on the seed sets 0, 1000 and 2000 of
    benchmarks/bench_chapter4_penalty.py; the former defaults alpha 10, beta 0.5 with the mean
    critic update reach it in about half of the runs, and in 0 of these 5); unshaped never
    gets close."""
    r = run_comparison(runs=5, iterations=200, seed=11, out=None, progress=False,
                       violation="penalty", penalty=-5.0, preset="thesis").result
    shaped = r.variants["shaped"].final_success_probability
    unshaped = r.variants["unshaped"].final_success_probability
    assert np.sum(shaped >= 0.9 * r.pmax) >= 4, (shaped, r.pmax)
    assert unshaped.max() < 0.5, unshaped


@pytest.mark.parametrize("violation", ["terminate", "penalty"])
def test_default_shaped_learner_on_the_chapter4_world(violation):
    """The default (preset "ltlrl") shaped learner: every run within 90% of the step-bounded
    Pmax after 2,000 episodes in both reward settings, and the exact success-probability
    curve reaches it within 500 episodes (measured: 100); the record says which translator
    served and which derived settings were used."""
    r = run_comparison(runs=4, iterations=200, seed=3, out=None, progress=False,
                       variants=["shaped"], violation=violation).result
    v = r.variants["shaped"]
    assert r.pmax_bounded is not None and r.horizon == v.horizon >= 100
    assert r.pmax_bounded <= r.pmax + 1e-12
    assert np.all(v.final_bounded_success_probability >= 0.9 * r.pmax_bounded), (
        v.final_bounded_success_probability, r.pmax_bounded)
    eps = v.episodes_to_reach(0.9 * r.pmax_bounded)
    assert all(e is not None and e <= 500 for e in eps), eps
    assert v.success_probability_curve.shape == (4, 21)
    assert r.backend in ("spot", "builtin")
    hyper = v.description["hyperparameters"]
    assert 0.95 <= hyper["gamma"] < 1 and hyper["critic"] == "action"


def test_variants_and_errors():
    assert [v.name for v in make_variants(VARIANTS)] == list(VARIANTS)
    assert [v.name for v in make_variants(VARIANTS, preset="thesis")] == list(VARIANTS)
    with pytest.raises(ValueError, match="preset"):
        make_variants(["shaped"], preset="magic")
    with pytest.raises(ValueError, match="Expected variants among"):
        make_variants(["shaped", "magic"])
    with pytest.raises(ValueError, match="more than once"):
        make_variants(["shaped", "shaped"])
    with pytest.raises(ValueError, match="bad spec"):
        build_task(None, "F (r1")
    with pytest.raises(ValueError, match="bad map"):
        build_task("S..\n..\n", "F r1")
    with pytest.warns(UserWarning, match="r7"):
        setup = build_task(SMALL_MAP, "F r1 & F r7")
    assert setup.unknown_atoms == ("r7",) and setup.pmax == 0.0


def test_cli_compare_end_to_end(tmp_path, capsys):
    mp = tmp_path / "map.txt"
    mp.write_text(SMALL_MAP)
    out = tmp_path / "out"
    code = main(["compare", "--map", str(mp), "--spec", "F(r1 & F r3) & G !o", "--runs", "1",
                 "--iterations", "2", "--out", str(out), "--variants", "shaped", "product",
                 "--violation", "penalty", "--penalty", "-2"])
    assert code == 0
    d = json.loads((out / "results.json").read_text())
    assert set(d) == SCHEMA and set(d["variants"]) == {"shaped", "product"}
    details = json.loads((out / "details.json").read_text())
    assert details["reward"]["penalty"] == -2.0 and details["reward"]["violation"] == "penalty"
    assert (out / "learning_curves.png").is_file()
    assert "pmax" in capsys.readouterr().out


def test_cli_compare_executor_does_not_change_the_results(tmp_path):
    mp = tmp_path / "map.txt"
    mp.write_text(SMALL_MAP)
    results = {}
    for executor in ("serial", "local:2"):
        out = tmp_path / executor.replace(":", "_")
        code = main(["compare", "--map", str(mp), "--spec", "F(r1 & F r3) & G !o", "--runs",
                     "2", "--iterations", "3", "--out", str(out), "--executor", executor,
                     "--quiet"])
        assert code == 0
        results[executor] = json.loads((out / "results.json").read_text())
    assert results["serial"] == results["local:2"]


@pytest.mark.parametrize("argv, needle", [
    (["--spec", "F (r1 &"], "bad spec"),
    (["--spec", "G"], "bad spec"),
    (["--map", "no/such/map.txt"], "no such file"),
])
def test_cli_compare_bad_input_is_one_line_exit_2(argv, needle, capsys, tmp_path):
    code = main(["compare", "--quiet", "--out", str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err


def test_cli_compare_bad_map_and_unknown_atom(tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("S..\n.\n")
    assert main(["compare", "--quiet", "--map", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad map" in err and len(err.strip().splitlines()) == 1
    mp = tmp_path / "map.txt"
    mp.write_text(SMALL_MAP)
    code = main(["compare", "--quiet", "--map", str(mp), "--spec", "F r1 & F r8", "--runs", "1",
                 "--iterations", "1", "--out", str(tmp_path / "o"), "--variants", "unshaped"])
    assert code == 2  # r8 never holds: Pmax = 0, nothing to learn -- said before any training
    err = capsys.readouterr().err
    assert "warning" in err and "r8" in err and "cannot be satisfied" in err
    for spec in ("true", "false", "F r1 & G !r1"):  # decided at the start / unsatisfiable
        assert main(["compare", "--quiet", "--map", str(mp), "--spec", spec, "--runs", "1",
                     "--iterations", "1", "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert "bad task" in err and len(err.strip().splitlines()) <= 2, err
    code = main(["compare", "--quiet", "--map", str(mp), "--spec", "F r1", "--runs", "1",
                 "--iterations", "1", "--out", str(tmp_path / "o"), "--variants", "unshaped"])
    assert code == 0
    assert main(["compare", "--quiet", "--runs", "0"]) == 2


def test_results_json_is_the_issue4_subset_of_the_one_schema(tmp_path):
    """One schema: results.json holds exactly the issue-4 keys, each equal to the same key of
    details.json (= ComparisonResult.save_json), and load_json reads both files."""
    from ltlrl.learners.compare import ComparisonResult

    run_comparison(runs=1, iterations=2, seed=0, out=tmp_path, progress=False,
                   variants=["shaped"], executor="serial")
    r = json.loads((tmp_path / "results.json").read_text())
    d = json.loads((tmp_path / "details.json").read_text())
    assert set(r) == {"spec", "map", "pmax", "runs", "iterations", "variants"} <= set(d)
    for k in set(r) - {"variants"}:
        assert r[k] == d[k]
    for name, v in r["variants"].items():
        assert set(v) == {"mean_return", "success_rate", "first_success",
                          "final_success_probability"}
        assert all(v[k] == d["variants"][name][k] for k in v)
    a = ComparisonResult.load_json(tmp_path / "results.json")
    b = ComparisonResult.load_json(tmp_path / "details.json")
    np.testing.assert_array_equal(a.variants["shaped"].final_success_probability,
                                  b.variants["shaped"].final_success_probability)
