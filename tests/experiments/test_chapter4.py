"""``reproduce_chapter4`` end to end on a tiny budget: every figure and number is written."""

from __future__ import annotations


import json

import pytest

from ltlrl.experiments.chapter4 import SETTINGS, reproduce_chapter4  # noqa: E402


def test_reproduce_chapter4_tiny(tmp_path):
    res = reproduce_chapter4(tmp_path, runs=2, iterations=3, seed=0, progress=False,
                             executor="serial")
    for name in ("fig4_3_mean_reward.png", "fig4_4_task1_values.png", "fig4_5_task2_values.png",
                 "fig4_4_task1_values_terminate.png", "fig4_5_task2_values_terminate.png",
                 "chapter4.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    for setting in SETTINGS:
        d = json.loads((tmp_path / setting / "results.json").read_text())
        assert set(d) == {"spec", "map", "pmax", "runs", "iterations", "variants"}
        assert set(d["variants"]) == {"shaped", "unshaped", "product"}
        assert (tmp_path / setting / "learning_curves.png").is_file()
    data = json.loads((tmp_path / "chapter4.json").read_text())
    assert data["runs"] == 2 and data["iterations"] == 3 and data["semantics"] == "finite"
    pen, term = data["settings"]["penalty"], data["settings"]["terminate"]
    assert pen["reward"]["penalty"] == -5.0 and pen["reward"]["violation"] == "penalty"
    assert term["reward"]["violation"] == "terminate"
    assert pen["pmax"] == pytest.approx(term["pmax"])  # same task, same strict satisfaction
    for st in (pen, term):
        for v in st["variants"].values():
            assert len(v["final_success_probability"]) == 2
        # Eq. 4.33 drops at every subgoal; the product critic only where a slip moves away
        td = st["initial_td_errors_at_progress"]
        assert td["thesis"]["fraction_negative_subgoal"] == 1.0
        assert td["product"]["fraction_negative_subgoal"] < 0.5
        assert td["thesis"]["min_subgoal_td_error"] < td["product"]["min_subgoal_td_error"]
    assert "Pmax" in res.summary()
    assert set(data["files"]) >= {"chapter4.json", "penalty/results.json"}
