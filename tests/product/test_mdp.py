"""Tests of LabelledMDP: construction, validation errors, gymnasium import."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sp

from ltlrl.product import LabelledMDP


def _chain() -> np.ndarray:
    """3 states, 2 actions: action 0 goes to state 0, action 1 to 1 or 2 with 1/2 each."""
    P = np.zeros((3, 2, 3))
    P[:, 0, 0] = 1.0
    P[:, 1, 1] = 0.5
    P[:, 1, 2] = 0.5
    return P


def test_from_dense_layout_and_attributes():
    P = _chain()
    m = LabelledMDP.from_dense(P, [[], {"a"}, ("a", "b")], 2, state_names=["x", "y", "z"],
                               action_names=["stay", "go"])
    assert (m.n_states, m.n_actions, m.initial) == (3, 2, 2)
    assert isinstance(m.transitions, sp.csr_matrix)
    assert m.transitions.shape == (6, 3)
    # row s*A + a is P(.|s,a)
    np.testing.assert_allclose(m.transitions[2 * 2 + 1].toarray().ravel(), [0, 0.5, 0.5])
    np.testing.assert_allclose(m.to_dense(), P)
    assert m.labels == (frozenset(), frozenset({"a"}), frozenset({"a", "b"}))
    assert m.atoms == frozenset({"a", "b"})
    assert m.state_names == ("x", "y", "z") and m.action_names == ("stay", "go")
    assert m.positions is None
    np.testing.assert_array_equal(m.holds("a"), [False, True, True])
    distinct, index = m.label_table()
    assert [distinct[i] for i in index] == list(m.labels)


def test_from_sparse_equals_from_dense_and_is_canonical():
    P = _chain()
    flat = P.reshape(6, 3)
    # duplicates and explicit zeros in COO input
    rows, cols = np.nonzero(flat)
    vals = flat[rows, cols]
    coo = sp.coo_matrix((np.r_[vals / 2, vals / 2, 0.0],
                         (np.r_[rows, rows, 0], np.r_[cols, cols, 2])), shape=(6, 3))
    m = LabelledMDP.from_sparse(coo, [[]] * 3, 0, atoms={"never"})
    np.testing.assert_allclose(m.to_dense(), P)
    assert m.transitions.nnz == np.count_nonzero(flat)
    assert m.transitions.has_sorted_indices
    assert m.atoms == frozenset({"never"})
    with pytest.raises(ValueError):
        m.transitions.data[0] = 0.3  # read-only


def test_immutable():
    m = LabelledMDP.from_dense(_chain(), [[]] * 3, 0)
    with pytest.raises(AttributeError):
        m.initial = 1


@pytest.mark.parametrize("mutate, message", [
    (lambda P: P.__setitem__((1, 0, 1), 0.25), r"row \(s=1, a=0\) to sum to 1, got sum 1.25"),
    (lambda P: P.__setitem__((2, 1, 1), 0.1), r"row \(s=2, a=1\) to sum to 1, got sum 0.6"),
    (lambda P: (P.__setitem__((0, 1, 1), -0.5), P.__setitem__((0, 1, 2), 1.5)),
     r"non-negative.*P\(1 \| s=0, a=1\) = -0.5"),
    (lambda P: P.__setitem__((2, 0, 0), np.inf), r"finite.*P\(0 \| s=2, a=0\) = inf"),
    (lambda P: P.__setitem__((1, 1, 2), np.nan), r"finite.*P\(2 \| s=1, a=1\) = nan"),
])
def test_invalid_probabilities_name_state_action_and_sum(mutate, message):
    P = _chain()
    mutate(P)
    with pytest.raises(ValueError, match=message):
        LabelledMDP.from_dense(P, [[]] * 3, 0)


def test_invalid_shapes_labels_initial():
    P = _chain()
    with pytest.raises(ValueError, match=r"shape \(S, A, S\), got shape \(3, 2, 2\)"):
        LabelledMDP.from_dense(P[:, :, :2], [[]] * 3, 0)
    with pytest.raises(ValueError, match=r"shape \(S\*A, S\)"):
        LabelledMDP.from_sparse(sp.csr_matrix(np.ones((5, 3)) / 3), [[]] * 3, 0)
    with pytest.raises(ValueError, match="Expected labels for 3 states, got 2"):
        LabelledMDP.from_dense(P, [[], []], 0)
    with pytest.raises(ValueError, match=r"labels\[1\], got the string 'a'"):
        LabelledMDP.from_dense(P, [[], "a", []], 0)
    with pytest.raises(ValueError, match=r"initial state in \[0, 3\), got 3"):
        LabelledMDP.from_dense(P, [[]] * 3, 3)
    with pytest.raises(ValueError, match=r"initial state in \[0, 3\), got -1"):
        LabelledMDP.from_dense(P, [[]] * 3, -1)
    with pytest.raises(ValueError, match="Expected 2 action names, got 1"):
        LabelledMDP.from_dense(P, [[]] * 3, 0, action_names=["x"])
    with pytest.raises(ValueError, match=r"positions of shape \(3, 2\)"):
        LabelledMDP.from_dense(P, [[]] * 3, 0, positions=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="scipy.sparse"):
        LabelledMDP.from_sparse(P.reshape(6, 3), [[]] * 3, 0)


def test_relabel_keeps_transitions():
    m = LabelledMDP.from_dense(_chain(), [[]] * 3, 0)
    m2 = m.relabel(lambda s: {"odd"} if s % 2 else set())
    assert m2.labels == (frozenset(), frozenset({"odd"}), frozenset())
    assert m2.transitions is m.transitions or (m2.transitions != m.transitions).nnz == 0


def _frozenlake_labeller(env):
    desc = env.unwrapped.desc.ravel()
    return lambda s: {"goal"} if desc[s] == b"G" else ({"hole"} if desc[s] == b"H" else set())


def test_from_gymnasium_frozenlake_by_hand():
    env = gym.make("FrozenLake-v1")  # slippery 4x4: intended direction or either perpendicular
    m = LabelledMDP.from_gymnasium(env, _frozenlake_labeller(env))
    assert (m.n_states, m.n_actions, m.initial) == (16, 4, 0)
    P = m.to_dense()
    # state 0, action LEFT (0): left->0 (wall), down->4, up->0 (wall): merged 2/3 at 0, 1/3 at 4
    np.testing.assert_allclose(P[0, 0, [0, 4]], [2 / 3, 1 / 3])
    assert P[0, 0].sum() == pytest.approx(1.0)
    # holes and the goal already loop in gymnasium's P
    for s in (5, 7, 11, 12, 15):
        np.testing.assert_allclose(P[s, :, s], 1.0)
    assert m.labels[15] == {"goal"} and m.labels[5] == {"hole"}
    # nothing to change: 'keep' gives the same model
    kept = LabelledMDP.from_gymnasium(env, _frozenlake_labeller(env), terminal="keep")
    assert (kept.transitions != m.transitions).nnz == 0


def test_from_gymnasium_cliffwalking_goal_made_absorbing():
    env = gym.make("CliffWalking-v1")
    m = LabelledMDP.from_gymnasium(env, lambda s: {"goal"} if s == 47 else set())
    P = m.to_dense()
    assert m.initial == 36
    np.testing.assert_allclose(P[47, :, 47], 1.0)
    kept = LabelledMDP.from_gymnasium(env, lambda s: set(), terminal="keep").to_dense()
    assert kept[47, 0, 35] == 1.0  # gymnasium's P moves on from the goal
    # the cliff sends the agent back to the start (not terminal in v1)
    assert P[36, 1, 36] == 1.0


def test_from_gymnasium_taxi_needs_initial_and_absorbs_deliveries():
    env = gym.make("Taxi-v4")
    with pytest.raises(ValueError, match="starts in 300 states; pass initial="):
        LabelledMDP.from_gymnasium(env, lambda s: set())
    m = LabelledMDP.from_gymnasium(env, lambda s: set(), initial=env.unwrapped.encode(0, 1, 4, 2))
    P = m.to_dense()
    absorbing = np.flatnonzero(np.all(P[np.arange(500), :, np.arange(500)] == 1.0, axis=1))
    decoded = [tuple(env.unwrapped.decode(int(s))) for s in absorbing]
    # exactly the 4 states reached by a successful drop-off: taxi at the destination,
    # passenger there
    locs = env.unwrapped.locs
    assert sorted(decoded) == sorted((r, c, d, d) for d, (r, c) in enumerate(locs))


def test_from_gymnasium_errors():
    class NoModel:
        observation_space = gym.spaces.Discrete(2)
        action_space = gym.spaces.Discrete(1)
    with pytest.raises(ValueError, match="env.unwrapped.P"):
        LabelledMDP.from_gymnasium(NoModel(), lambda s: set())

    class Bad(NoModel):
        P = {0: {0: [(1.0, 1, 0.0, True)]}, 1: {0: [(1.0, 1, 0.0, False)]}}
        initial_state_distrib = np.array([1.0, 0.0])
    m = LabelledMDP.from_gymnasium(Bad(), lambda s: set())
    assert m.to_dense()[1, 0, 1] == 1.0

    class Ambiguous(NoModel):
        observation_space = gym.spaces.Discrete(3)
        P = {0: {0: [(0.5, 1, 0.0, False), (0.5, 2, 0.0, False)]},
             1: {0: [(1.0, 2, 0.0, True)]}, 2: {0: [(1.0, 2, 0.0, True)]}}
        initial_state_distrib = np.array([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="state 2 is entered with done=True and also from state 0"):
        LabelledMDP.from_gymnasium(Ambiguous(), lambda s: set())
    assert LabelledMDP.from_gymnasium(Ambiguous(), lambda s: set(), terminal="keep").n_states == 3

    class Unnormalised(Bad):
        P = {0: {0: [(0.7, 1, 0.0, False)]}, 1: {0: [(1.0, 1, 0.0, False)]}}
    with pytest.raises(ValueError, match=r"row \(s=0, a=0\) to sum to 1, got sum 0.7"):
        LabelledMDP.from_gymnasium(Unnormalised(), lambda s: set())
