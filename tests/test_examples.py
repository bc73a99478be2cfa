"""The examples/ scripts run end to end with tiny budgets (docs/tutorial.md is built on them)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"ltlrl_example_{name[:2]}",
                                                  EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_01_ltl_task(tmp_path):
    out = _load("01_ltl_task").main(["--out", str(tmp_path)])
    assert out["verdicts"] == {"r1 then r3": True, "r1, obstacle, r3": False}
    assert out["finite"].acceptance == "finite"
    assert out["infinite"].acceptance in ("buchi", "parity")
    assert _is_png(out["png"]) and (tmp_path / "automaton_infinite.dot").read_text().strip()


def test_02_gridworld_pmax(tmp_path):
    out = _load("02_gridworld_pmax").main(["--out", str(tmp_path)])
    # Over the episode the key-then-door task is likely; over infinite words G !o fails
    # eventually on a slippery grid with obstacles next to the corridor.
    assert 0.9 < out["pmax"]["finite"] < 1.0
    assert out["pmax"]["infinite"] == pytest.approx(0.0, abs=1e-9)
    assert _is_png(out["png"])


def test_03_shaped_vs_unshaped(tmp_path):
    from ltlrl.envs import CHAPTER4_TASK, chapter4_world
    from ltlrl.product import max_satisfaction

    out = _load("03_shaped_vs_unshaped").main(
        ["--runs", "2", "--iterations", "3", "--rollouts", "2", "--executor", "serial",
         "--out", str(tmp_path), "--quiet"])
    result = out["result"]
    assert set(result.variants) == {"shaped", "unshaped"}
    assert result.variants["shaped"].mean_return.shape == (2, 3)
    exact = max_satisfaction(chapter4_world().to_mdp(), CHAPTER4_TASK, semantics="finite")
    assert result.pmax == pytest.approx(exact.probability, abs=1e-9)
    v0 = out["critic_init"]
    assert v0.shape == (out["product"].n_states,) and np.all((v0 >= 0) & (v0 <= 1))
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["variants"]["shaped"]["description"]["critic_init"] == "thesis"
    assert _is_png(tmp_path / "learning_curves.png") and _is_png(tmp_path / "critic_init.png")


def test_04_product_env_matches_the_exact_probability():
    out = _load("04_product_env").main(["--episodes", "300", "--seed", "1"])
    p, n = out["pmax"], out["episodes"]
    assert 0.5 < p < 1.0
    # the sampled success rate of the optimal policy is within 4.5 standard errors of Pmax
    # (the 200-step time limit can only lower it, by far less than that)
    assert abs(out["success_rate"] - p) < 4.5 * np.sqrt(p * (1 - p) / n)


def test_05_cluster_demonstrations():
    out = _load("05_cluster_demonstrations").main(
        ["--per-expert", "5", "--max-iter", "15", "--quiet"])
    assert 2 <= out["result"].n_clusters <= 6
    assert out["ari"] > 0.5  # a random partition scores about 0
