"""``ltlrl compare --env ID`` and :func:`ltlrl.experiments.env_comparison.run_env_comparison`
(tiny budgets, serial executor)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from ltlrl.cli import main
from ltlrl.experiments.env_comparison import resolve_callable, run_env_comparison

SMALL = "S...#\n.##.#\n....1\n"
RUN_KEYS = {"mean_return", "success_rate", "first_success", "final_success_probability"}
LABELS = "tests.experiments.env_labels"


def _cli(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_grid_env_end_to_end(tmp_path, capsys):
    """Shaped learns the tiny deterministic grid in 10 iterations, unshaped hardly ever
    succeeds, from the CLI; the written JSON holds the real values."""
    out = tmp_path / "grid"
    code, text, err = _cli(["compare", "--env", "ltlrl/GridWorld-v0", "--env-kwargs",
                            json.dumps({"map": SMALL, "slip": 0.0}), "--spec", "F r1 & G !o",
                            "--max-episode-steps", "30", "--runs", "2", "--iterations", "10",
                            "--eval-episodes", "20", "--executor", "serial", "--out", str(out),
                            "--quiet"], capsys)
    assert code == 0, err
    d = json.loads((out / "results.json").read_text())
    assert set(d) == {"spec", "env", "env_kwargs", "pmax", "pmax_bounded", "horizon", "runs",
                      "iterations", "variants"}
    assert d["env"] == "ltlrl/GridWorld-v0" and d["spec"] == "F r1 & G !o"
    assert d["env_kwargs"] == {"map": SMALL, "slip": 0.0}
    # deterministic grid, r1 reachable in 6 moves: Pmax 1 (also within 30 steps)
    assert d["pmax"] == pytest.approx(1.0) and d["pmax_bounded"] == pytest.approx(1.0)
    assert d["horizon"] == 30 and d["runs"] == 2 and d["iterations"] == 10
    assert set(d["variants"]) == {"shaped", "unshaped"}
    for v in d["variants"].values():
        assert set(v) == RUN_KEYS
        assert np.array(v["success_rate"]).shape == (2, 10)
        # accept reward 1, violations end the episode with 0: return = success indicator
        np.testing.assert_array_equal(v["mean_return"], v["success_rate"])
    assert d["variants"]["shaped"]["final_success_probability"] == [1.0, 1.0]
    # training episodes that succeeded: shaped about 25%, unshaped a few at most (seed 0:
    # 2.9 / 2.3 vs 0.2 / 0.0 blocks' worth)
    shaped = np.sum(d["variants"]["shaped"]["success_rate"], axis=1)
    unshaped = np.sum(d["variants"]["unshaped"]["success_rate"], axis=1)
    assert shaped.min() > 2.0
    assert unshaped.max() < 0.5
    det = json.loads((out / "details.json").read_text())
    assert det["pmax_source"].startswith("exact") and det["env"] == "ltlrl/GridWorld-v0"
    sh = det["variants"]["shaped"]
    assert sh["description"]["algorithm"] == "actor_critic"
    assert sh["description"]["hyperparameters"]["gamma"] == 0.99
    # every run stops after exactly 10 x 10 episodes of at most 30 steps
    assert all(0 < s <= 100 * 30 for s in sh["steps"])
    assert (out / "learning_curves.png").stat().st_size > 1000
    assert "shaped" in text and str(out) in text


def test_frozenlake_with_user_labeller_matches_the_exact_pmax(tmp_path):
    from ltlrl.product import LabelledMDP, max_satisfaction

    from tests.experiments.env_labels import frozenlake_label

    run = run_env_comparison("FrozenLake-v1", "F goal & G !hole",
                             labeller=f"{LABELS}:frozenlake_label",
                             distance=f"{LABELS}:frozenlake_distance",
                             env_kwargs={"map_name": "8x8"}, max_episode_steps=200,
                             variants=("shaped", "q-learning"), runs=1, iterations=2,
                             eval_episodes=5, executor="serial", progress=False, out=tmp_path)
    env = gym.make("FrozenLake-v1", map_name="8x8")
    mdp = LabelledMDP.from_gymnasium(env, frozenlake_label)
    ref = max_satisfaction(mdp, "F goal & G !hole", semantics="finite", horizon=200)
    d = json.loads((tmp_path / "results.json").read_text())
    assert d["pmax_bounded"] == pytest.approx(ref.probability, abs=1e-9)
    assert d["pmax_bounded"] == pytest.approx(0.9132, abs=1e-4)  # RESULTS.md's value
    assert d["horizon"] == 200
    assert set(d["variants"]) == {"shaped", "q-learning"}
    assert "reference: exact" in run.summary()
    det = json.loads((tmp_path / "details.json").read_text())
    q = det["variants"]["q-learning"]["description"]["hyperparameters"]
    assert (q["alpha"], q["alpha_decay"], q["epsilon"], q["epsilon_final"]) == (1.0, 0.6, 1.0,
                                                                                0.0)
    assert q["features"] == "tabular"


def test_same_seed_same_result():
    kw = dict(env_kwargs={"map": SMALL, "slip": 0.1}, max_episode_steps=30, runs=1,
              iterations=3, eval_episodes=5, executor="serial", progress=False, out=None)
    a = run_env_comparison("ltlrl/GridWorld-v0", "F r1 & G !o", seed=4, **kw).result
    b = run_env_comparison("ltlrl/GridWorld-v0", "F r1 & G !o", seed=4, **kw).result
    for name in a.variants:
        np.testing.assert_array_equal(a.variants[name].success_rate,
                                      b.variants[name].success_rate)
        np.testing.assert_array_equal(a.variants[name].steps, b.variants[name].steps)


def test_point_robot_brings_task_labeller_distance_and_reference(tmp_path):
    run = run_env_comparison("ltlrl/PointRobot-v0", runs=1, iterations=1, max_steps=400,
                             eval_episodes=1, executor="serial", progress=False,
                             variants=("shaped",), out=tmp_path, features="tiles")
    s = run.setup
    assert s.spec == "(F(r1 & F r3) | F(r2 & F r3)) & G !o"
    assert s.distance_batched and s.pmax_source.startswith("discretised")
    assert s.pmax_bounded == pytest.approx(1.0, abs=1e-5)
    d = json.loads((tmp_path / "details.json").read_text())
    assert d["variants"]["shaped"]["steps"][0] <= 400 + 16  # one batch step past the cap
    hp = d["variants"]["shaped"]["description"]["hyperparameters"]
    assert hp["features"] == "tiles" and hp["alpha"] == hp["beta"] == 1.0


@pytest.mark.parametrize("argv, match", [
    (["--env", "NoSuchEnv-v0", "--spec", "F a"], "registered gymnasium environment id"),
    (["--env", "FrozenLake-v1", "--spec", "F goal"], "Expected --labeller module:function"),
    (["--env", "FrozenLake-v1", "--spec", "F goal", "--labeller", f"{LABELS}:frozenlake_label"],
     r"Expected --distance module:function \(distance\(obs, atom\) -> float\) for the shaped"),
    (["--env", "FrozenLake-v1", "--spec", "F goal", "--labeller", "nomodule_xyz:f"],
     "importing 'nomodule_xyz' failed"),
    (["--env", "FrozenLake-v1", "--spec", "F goal", "--labeller", "justaname"],
     "as module:function"),
    (["--env", "FrozenLake-v1", "--spec", "F goal & G !hole", "--env-kwargs",
      '{"map_name": "8x8"}', "--labeller", f"{LABELS}:misspelt_label", "--variants",
      "unshaped"], r"unknown \['gaol'\] for observation 63"),
    (["--env", "FrozenLake-v1", "--spec", "F goal & G !hole", "--labeller",
      f"{LABELS}:frozenlake_label", "--distance", f"{LABELS}:nan_distance"],
     r"Expected distance\(obs, 'goal'\) a finite number >= 0, got nan"),
    (["--env", "ltlrl/PointRobot-v0", "--variants", "q-learning"],
     "Expected Discrete observations"),
    (["--env", "ltlrl/PointRobot-v0", "--variants", "thesis"], "Expected --variants among"),
    (["--env", "ltlrl/PointRobot-v0", "--env-kwargs", "[1]"], "a JSON object"),
    (["--env", "ltlrl/PointRobot-v0", "--env-kwargs", '{"sped": 2}'], "bad --env-kwargs"),
    (["--env", "ltlrl/GridWorld-v0"], "Expected --spec"),
    (["--labeller", f"{LABELS}:frozenlake_label"], "only with --env"),
])
def test_bad_input_is_named(argv, match, tmp_path, capsys):
    code, _, err = _cli(["compare", *argv, "--runs", "1", "--iterations", "1", "--executor",
                         "serial", "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert err.startswith("ltlrl compare: error: ")
    import re

    assert re.search(match, err), err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "results.json").exists()


def test_resolve_callable():
    assert resolve_callable("numpy:sqrt", "--labeller") is np.sqrt
    assert resolve_callable("os.path:join", "--x").__name__ == "join"
    f = resolve_callable(len, "--x")
    assert f is len
    with pytest.raises(ValueError, match="to be callable"):
        resolve_callable("numpy:pi", "--distance")


def test_max_steps_cap_trims_the_blocks(tmp_path):
    """--iterations 500 with --max-steps 600 on the tiny grid: each run stops at ~600 steps
    (<= 30 steps per episode: >= 20 episodes, 2+ blocks), results.json keeps only the blocks
    some run reached, padded with null for the others."""
    run = run_env_comparison("ltlrl/GridWorld-v0", "F r1 & G !o",
                             env_kwargs={"map": SMALL, "slip": 0.1}, max_episode_steps=30,
                             runs=2, iterations=500, max_steps=600, eval_episodes=2,
                             executor="serial", progress=False, out=tmp_path,
                             variants=("unshaped",))
    d = json.loads((tmp_path / "results.json").read_text())
    rows = d["variants"]["unshaped"]["success_rate"]
    assert 2 <= d["iterations"] < 500 and all(len(r) == d["iterations"] for r in rows)
    assert all(x is not None for x in rows[0][:2])
    lengths = [sum(x is not None for x in r) for r in rows]
    assert max(lengths) == d["iterations"]
    assert all(600 <= s < 600 + 16 for s in run.result.variants["unshaped"].steps)
