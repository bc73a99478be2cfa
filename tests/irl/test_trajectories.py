"""Trajectory, JSON Lines I/O, input errors, and lifting onto a product MDP."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ltlrl import irl
from ltlrl.irl import Trajectory

from .conftest import action_features, grid


def test_trajectory_lengths_are_checked_and_named():
    with pytest.raises(ValueError, match=r"3 states and 3 actions"):
        Trajectory([0, 1, 2], [0, 1, 2])
    t = Trajectory([0, 1, 2], [0, 1])
    assert len(t) == 2
    assert t.states.tolist() == [0, 1, 2] and t.actions.tolist() == [0, 1]


def test_trajectory_is_frozen_and_read_only():
    t = Trajectory([0, 1], [3])
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.states = np.array([1, 2])
    with pytest.raises(ValueError):
        t.states[0] = 5
    assert t == Trajectory(np.array([0, 1]), np.array([3]))
    assert hash(t) == hash(Trajectory([0, 1], [3]))


def test_trajectory_rejects_non_integers():
    with pytest.raises(ValueError, match="integer"):
        Trajectory([0, 1.5], [0])
    with pytest.raises(ValueError, match="string"):
        Trajectory("01", [0])


def test_jsonl_round_trip(tmp_path):
    demos = [Trajectory([0, 1, 2], [0, 1]), Trajectory([5], []), Trajectory([3, 3], [2])]
    path = tmp_path / "demos.jsonl"
    irl.save_demonstrations(path, demos)
    lines = path.read_text().splitlines()
    assert len(lines) == 3
    assert json.loads(lines[0]) == {"states": [0, 1, 2], "actions": [0, 1]}
    assert irl.load_demonstrations(path) == demos


def test_load_errors_name_the_line(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text('{"states": [0, 1], "actions": [0]}\n{"states": [0, 1], "actions": []}\n')
    with pytest.raises(ValueError, match=r"bad.jsonl:2: .*2 states and 0 actions"):
        irl.load_demonstrations(path)
    path.write_text('{"states": [0, 1], "actions": [0]}\n\n{not json}\n')
    with pytest.raises(ValueError, match=r"bad.jsonl:3: expected a JSON object"):
        irl.load_demonstrations(path)
    path.write_text('{"states": [0]}\n')
    with pytest.raises(ValueError, match=r"bad.jsonl:1: expected an object with keys"):
        irl.load_demonstrations(path)
    path.write_text("")
    with pytest.raises(ValueError, match="empty"):
        irl.load_demonstrations(path)


def test_bad_demonstrations_name_index_and_step():
    mdp = grid(3, 3)
    F = action_features(mdp.n_states)
    good = Trajectory([0, 1, 2], [0, 0])
    with pytest.raises(ValueError, match=r"demonstration 1, step 2: expected a state in \[0, 9\), got 9"):
        irl.maxent_irl(mdp, F, [good, Trajectory([0, 1, 9], [0, 0])], gamma=0.9,
                       progress=False)
    with pytest.raises(ValueError, match=r"demonstration 0, step 1: expected an action in \[0, 4\), got 7"):
        irl.visitation_from_demonstrations(mdp, [Trajectory([0, 1, 2], [0, 7])], gamma=0.9)
    # 0 -> 4 is a diagonal move: probability 0 on a grid without slip
    with pytest.raises(ValueError, match=r"demonstration 2, step 0: .*probability 0"):
        irl.bcirl(mdp, F, [good, good, Trajectory([0, 4], [0])], gamma=0.9, n_clusters=2,
                  progress=False)
    with pytest.raises(ValueError, match="at least one demonstration"):
        irl.nonparametric_bcirl(mdp, F, [], gamma=0.9, progress=False)
    with pytest.raises(ValueError, match=r"features of shape \(9, 4, d\) or \(9, d\), got shape \(8, 4\)"):
        irl.maxent_irl(mdp, np.ones((8, 4)), [good], gamma=0.9, progress=False)
    with pytest.raises(ValueError, match="finite features"):
        irl.maxent_irl(mdp, np.full((9, 2), np.nan), [good], gamma=0.9, progress=False)


def test_lift_follows_the_composition_convention():
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    # 4 x 1 corridor: a at x=1, b at x=3
    mdp = grid(4, 1, labels={"a": [1], "b": [3]})
    aut = translate("F(a & F b)", semantics="finite")
    for violation in ("sink", "stay"):
        prod = compose(mdp, aut, violation=violation)
        demos = [Trajectory([0, 1, 2, 3, 3], [0, 0, 0, 0]), Trajectory([1, 0, 0], [2, 2]),
                 Trajectory([1, 2, 1, 2, 3], [0, 2, 0, 0])]
        lifted = irl.lift(demos, prod)
        for d, ld in zip(demos, lifted):
            assert ld.actions.tolist() == d.actions.tolist()
            assert prod.mdp_state[ld.states].tolist() == d.states.tolist()
            q = aut.step(aut.initial, mdp.labels[d.states[0]])
            expect = [q]
            for s in d.states[1:]:
                q = aut.step(q, mdp.labels[s])
                expect.append(q)
            assert prod.automaton_state[ld.states].tolist() == expect
        # the first demonstration satisfies the task, the second does not
        assert prod.accepting[lifted[0].states[-1]] and not prod.accepting[lifted[1].states[-1]]
        assert prod.accepting[lifted[2].states[-1]]
    with pytest.raises(ValueError, match=r"demonstration 0, step 1: .*probability 0"):
        irl.lift([Trajectory([0, 1, 3], [0, 0])], prod)
    with pytest.raises(ValueError, match=r"demonstration 0, step 0: expected an MDP state"):
        irl.lift([Trajectory([7], [])], prod)
    with pytest.raises(ValueError, match=r"demonstration 1, step 0: .*not reachable"):
        irl.lift([demos[0], Trajectory([3], [])], prod)
    with pytest.raises(ValueError, match="ProductMDP"):
        irl.lift(demos, mdp)
