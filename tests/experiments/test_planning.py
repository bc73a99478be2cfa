"""Tests of ltlrl.experiments.planning and `ltlrl plan`: hand-derived values, outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ltlrl.cli import main
from ltlrl.envs import CHAPTER4_MAP, CHAPTER4_TASK, chapter4_world
from ltlrl.experiments.planning import plan

# start between an obstacle (left) and r1 (right), one row: moving right reaches r1 with
# 1 - slip + slip/4, slips into o with slip/4, stays with slip/2 (up/down leave the grid)
LINE = "#S1"


def _line_value(slip):
    return (1 - 3 * slip / 4) / (1 - slip / 2)


@pytest.mark.parametrize("slip", [0.0, 0.2, 0.6])
def test_hand_derived_finite(slip):
    res = plan(LINE, "F r1 & G !o", semantics="finite", slip=slip)
    assert res.semantics == "finite"
    assert res.probability == pytest.approx(_line_value(slip), abs=1e-9)
    q_after_start = res.satisfaction.product.automaton_state[res.satisfaction.product.initial]
    assert res.policy[q_after_start, res.grid.start] == 0  # go right


def test_hand_derived_infinite_is_zero_with_slip():
    # over infinite words G !o must hold forever; the agent keeps slipping back to S and,
    # from there, into o with probability slip/4 each time: probability 0
    assert plan(LINE, "F r1 & G !o", semantics="infinite", slip=0.2).probability == \
        pytest.approx(0.0, abs=1e-12)
    assert plan(LINE, "F r1 & G !o", semantics="infinite", slip=0.0).probability == \
        pytest.approx(1.0)


def test_chapter4_matches_phase_value_iteration():
    """The thesis task on the chapter-4 world against an independent value iteration over the
    two task phases (before/after r1 or r2) -- Pmax is high under finite semantics."""
    m = chapter4_world(slip=0.1).to_mdp()
    o, r12, r3 = m.holds("o"), m.holds("r1") | m.holds("r2"), m.holds("r3")
    T, S = m.transitions, m.n_states
    v0, v1 = np.zeros(S), np.zeros(S)
    for _ in range(4000):
        w1 = np.where(o, 0.0, np.where(r3, 1.0, v1))
        w0 = np.where(o, 0.0, np.where(r12, w1, v0))
        v1, v0 = (T @ w1).reshape(S, 4).max(1), (T @ w0).reshape(S, 4).max(1)
    res = plan(CHAPTER4_MAP, CHAPTER4_TASK, semantics="finite")
    assert res.probability == pytest.approx(v0[m.initial], abs=1e-8)
    assert res.probability > 0.9
    assert plan(CHAPTER4_MAP, CHAPTER4_TASK, semantics="infinite").probability < 1e-9


def test_outputs(tmp_path):
    res = plan(CHAPTER4_MAP, CHAPTER4_TASK, out=tmp_path)
    names = sorted(p.name for p in res.files)
    assert names == ["plan.json", "plan.png"]
    assert (tmp_path / "plan.png").read_bytes()[:4] == b"\x89PNG"
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["semantics"] == "finite" and doc["probability"] == pytest.approx(res.probability)
    assert doc["product_states"] == res.satisfaction.product.n_states
    first = doc["per_automaton_state"][0]
    assert len(first["values"]) == 10 and len(first["values"][0]) == 15
    # the start cell (top-left) in the automaton state after reading its label
    q0 = int(res.satisfaction.product.automaton_state[res.satisfaction.product.initial])
    entry = next(e for e in doc["per_automaton_state"] if e["q"] == q0)
    assert entry["values"][0][0] == pytest.approx(res.probability)


def test_cli_plan(tmp_path, capsys):
    map_file = tmp_path / "line.txt"
    map_file.write_text(LINE + "\n")
    out = tmp_path / "out"
    code = main(["plan", "--map", str(map_file), "--spec", "F r1 & G !o", "--slip", "0.2",
                 "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert f"Pmax = {_line_value(0.2):.6f}" in text and "finite semantics" in text
    assert (out / "plan.png").exists() and (out / "plan.json").exists()
    code = main(["plan", "--map", str(map_file), "--spec", "F r1 & G !o", "--semantics",
                 "infinite"])
    assert code == 0 and "infinite semantics" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["plan", "--map", "MAPFILE", "--spec", "F r9"], "Unknown atom 'r9'"),
    (["plan", "--map", "MAPFILE", "--spec", "F (r1"], "position"),
    (["plan", "--map", "no/such/file.txt"], "no such file"),
    (["plan", "--map", "BADMAP"], "Unknown map character '!'"),
])
def test_cli_plan_errors(tmp_path, capsys, argv, message):
    good = tmp_path / "good.txt"
    good.write_text(LINE)
    bad = tmp_path / "bad.txt"
    bad.write_text("S!1")
    argv = [str(good) if a == "MAPFILE" else str(bad) if a == "BADMAP" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("ltlrl plan: error:") and message in err
    assert "Traceback" not in err


def _storm_pmax(mdp, formula, path):
    """Storm's Pmax from the initial state of ``mdp`` (built from the same arrays, DRN format)."""
    import stormpy

    T, S, A = mdp.transitions, mdp.n_states, mdp.n_actions
    lines = ["@type: MDP", "@parameters", "", "@reward_models", "", "@nr_states", str(S),
             "@nr_choices", str(S * A), "@model"]
    for s in range(S):
        lines.append(f"state {s} " + " ".join(sorted(mdp.labels[s])
                                             + (["init"] if s == mdp.initial else [])))
        for a in range(A):
            r = s * A + a
            lines.append(f"\taction {a}")
            lo, hi = T.indptr[r], T.indptr[r + 1]
            lines += [f"\t\t{int(j)} : {float(p)!r}"
                      for j, p in zip(T.indices[lo:hi], T.data[lo:hi])]
    path.write_text("\n".join(lines) + "\n")
    model = stormpy.build_model_from_drn(str(path))
    prop = stormpy.parse_properties(f"Pmax=? [ {formula} ]")[0]
    return stormpy.model_checking(model, prop).get_value(model.initial_states[0])


@pytest.mark.requires_storm
def test_chapter4_against_storm(tmp_path):
    """Finite semantics against Storm on the equivalent co-safe formula (issue 3)."""
    grid = chapter4_world(slip=0.1)
    phi = ('(!"o" U ("r1" & !"o" & (!"o" U ("r3" & !"o")))) | '
           '(!"o" U ("r2" & !"o" & (!"o" U ("r3" & !"o"))))')
    storm = _storm_pmax(grid.to_mdp(), phi, tmp_path / "c4.drn")
    assert plan(grid, CHAPTER4_TASK).probability == pytest.approx(storm, abs=1e-6)
