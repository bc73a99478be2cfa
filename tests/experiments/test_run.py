"""Tests of ``ltlrl run`` (ltlrl.experiments.runner and its CLI front end)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import ltlrl
from ltlrl.cli import main
from ltlrl.experiments.config import load_experiment
from ltlrl.experiments.runner import build_task, run_experiment, write_resolved_config

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_dry_run_writes_nothing_and_the_resolved_configuration_reloads_equal(tmp_path):
    out = tmp_path / "out"
    output = run_experiment(EXAMPLES / "chapter4.toml", out=out, dry_run=True,
                            executor="local:2")
    assert output.files == () and not out.exists()  # "check the file only"
    assert "Pmax = 0.9650" in output.summary() and "nothing written" in output.summary()
    files = write_resolved_config(load_experiment(EXAMPLES / "chapter4.toml"), out,
                                  executor="local:2")
    assert {p.name for p in files} == {"config.json", "config.toml", "VERSION"}
    assert (out / "VERSION").read_text().strip() == ltlrl.__version__
    data = json.loads((out / "config.json").read_text())
    assert data["environment"]["ltlrl_version"] == ltlrl.__version__
    assert data["environment"]["executor"] == "local:2"
    assert data["experiment"]["seed"] == 2026 and data["experiment"]["runs"] == 20
    original = load_experiment(EXAMPLES / "chapter4.toml")
    assert load_experiment(out / "config.toml") == original  # repeatable from the folder


def test_build_task_follows_the_reward_setting(tmp_path):
    from ltlrl.envs import CHAPTER4_TASK, chapter4_world
    from ltlrl.product import max_satisfaction

    config = load_experiment(EXAMPLES / "chapter4.toml")
    setup = build_task(config)
    assert (setup.mdp.n_states, setup.product.n_actions) == (150, 4)
    assert setup.product.violation == "sink" and setup.automaton.acceptance == "finite"
    exact = max_satisfaction(chapter4_world().to_mdp(), CHAPTER4_TASK, semantics="finite")
    assert setup.pmax == pytest.approx(exact.probability, abs=1e-12)
    soft = tmp_path / "soft.toml"
    soft.write_text((EXAMPLES / "chapter4.toml").read_text().replace(
        'violation = "terminate"', 'violation = "penalty"').replace(
        "penalty = 0.0", "penalty = -5.0"))
    assert build_task(load_experiment(soft)).product.violation == "stay"


def test_cli_dry_run_and_errors(tmp_path, capsys):
    assert main(["run", str(EXAMPLES / "chapter4.toml"), "--dry-run", "--out",
                 str(tmp_path / "o")]) == 0
    assert "nothing written" in capsys.readouterr().out and not (tmp_path / "o").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("variants = ['a']\n[task]\nsemantics = 'finte'\n")
    assert main(["run", str(bad), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.toml: [task] semantics: Expected" in err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "Expected an experiment TOML file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["run", str(bad), "--executor", "dask://nohost"])
    assert info.value.code == 2
    assert "Expected dask://HOST:PORT" in capsys.readouterr().err


TINY = """
runs = 2
iterations = 4
seed = 5
variants = ["shaped", "unshaped"]
[learner]
rollouts = 3
horizon = 40
"""


def test_tiny_run_writes_results_and_does_not_depend_on_the_executor(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    a = run_experiment(path, out=tmp_path / "a", executor="serial", progress=False)
    run_experiment(path, out=tmp_path / "b", executor="local:2", progress=False)
    names = {p.name for p in a.files}
    assert {"results.json", "details.json", "learning_curves.png", "summary.txt",
            "config.toml"} <= names
    ra = json.loads((tmp_path / "a" / "results.json").read_text())
    rb = json.loads((tmp_path / "b" / "results.json").read_text())
    # exactly the issue-4 schema
    assert set(ra) == {"spec", "map", "pmax", "runs", "iterations", "variants"}
    assert set(ra["variants"]["shaped"]) == {"mean_return", "success_rate", "first_success",
                                             "final_success_probability"}
    assert ra["runs"] == 2 and ra["iterations"] == 4
    assert 0.9 < ra["pmax"] <= 1.0  # the chapter-4 task over the episode
    assert ra == rb  # same seeds, same numbers, wherever the runs ran
    # the output folder alone repeats the run exactly
    run_experiment(tmp_path / "a" / "config.toml", out=tmp_path / "c", executor="serial",
                   progress=False)
    assert json.loads((tmp_path / "c" / "results.json").read_text()) == ra
    assert len(ra["variants"]["shaped"]["mean_return"]) == 2
    assert len(ra["variants"]["shaped"]["mean_return"][0]) == 4
    details = json.loads((tmp_path / "a" / "details.json").read_text())
    assert details["semantics"] == "finite"
    assert details["variants"]["shaped"]["description"]["critic_init"] == "thesis_critic"
    png = (tmp_path / "a" / "learning_curves.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_run_and_compare_are_the_same_machinery(tmp_path):
    """An experiment file with the default learner settings gives what ``ltlrl compare
    --preset thesis`` gives (experiment files spell out the thesis's actor-critic settings;
    the "ltlrl" preset of ``ltlrl compare`` derives its settings from the product)."""
    from ltlrl.experiments.comparison import run_comparison

    path = tmp_path / "same.toml"
    path.write_text("runs = 2\niterations = 3\nseed = 9\nvariants = ['shaped', 'unshaped']\n")
    run_experiment(path, out=tmp_path / "run", executor="serial", progress=False)
    run_comparison(runs=2, iterations=3, seed=9, out=tmp_path / "cmp", executor="serial",
                   progress=False, preset="thesis")
    assert (json.loads((tmp_path / "run" / "results.json").read_text())
            == json.loads((tmp_path / "cmp" / "results.json").read_text()))


def test_bad_hyperparameter_value_is_reported_before_any_run(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TINY.replace("rollouts = 3", "rollouts = 0"))
    with pytest.raises(ValueError, match=r"bad.toml: \[variants.shaped\]: .*rollouts"):
        run_experiment(path, out=tmp_path / "o", dry_run=True)
    assert not (tmp_path / "o").exists()


def test_cli_warns_in_one_line_about_an_atom_no_cell_carries(tmp_path, capsys):
    path = tmp_path / "r9.toml"
    path.write_text('variants = ["shaped"]\n[task]\nspec = "F r9 & G !o"\n')
    assert main(["run", str(path), "--dry-run", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert err == (f"ltlrl run: warning: {path}: [task] spec: atom(s) r9 label no cell of "
                   "the world (builtin:chapter4)\n")
