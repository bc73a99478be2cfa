"""The batched inverse-CDF sampler matches P; rollouts respect terminal states and seeds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from ltlrl.learners import TransitionSampler, rollout
from tests.learners.conftest import chain_mdp, random_mdp


def test_sampler_frequencies_match_transition_probabilities():
    rng = np.random.default_rng(0)
    mdp = random_mdp(rng, 30, 3, k=5)
    sampler = TransitionSampler(mdp)
    P = mdp.transitions.tocsr()
    rows = np.repeat(np.arange(90), 4000)
    nxt = sampler.next_from_rows(rows, rng.random(rows.size))
    stat, dof = 0.0, 0
    for row in range(90):
        lo, hi = P.indptr[row], P.indptr[row + 1]
        support, p = P.indices[lo:hi], P.data[lo:hi]
        got = nxt[row * 4000:(row + 1) * 4000]
        assert np.isin(got, support).all(), f"row {row} sampled outside its support"
        counts = np.array([(got == s).sum() for s in support])
        expected = 4000 * p
        stat += ((counts - expected) ** 2 / expected).sum()
        dof += support.size - 1
    # chi-square goodness of fit over all rows, 1e-4 false-alarm level
    assert stat < chi2.ppf(1 - 1e-4, dof), (stat, dof)
    # and a sampler that ignored P (uniform over the support) would fail the same test
    assert dof > 0


def test_sampler_handles_tiny_and_single_successor_rows():
    from tests.learners.conftest import raw_mdp
    P = np.zeros((3, 1, 3))
    P[0, 0] = [1e-12, 1 - 2e-12, 1e-12]
    P[1, 0, 2] = 1.0
    P[2, 0, 2] = 1.0
    s = TransitionSampler(raw_mdp(P))
    rng = np.random.default_rng(1)
    out = s.next_from_rows(np.zeros(100_000, dtype=np.int64), rng.random(100_000))
    assert (out == 1).mean() > 0.9999
    assert np.all(s.next_from_rows(np.ones(10, dtype=np.int64), rng.random(10)) == 2)
    # u at the extremes stays inside the row
    assert s.next_from_rows(np.array([0, 0]), np.array([0.0, 1.0 - 1e-16])).tolist() == [0, 2]


def test_rollout_respects_terminal_states_and_is_reproducible():
    mdp = chain_mdp(6, slip=0.3)
    term = np.zeros(6, dtype=bool)
    term[5] = True
    a = rollout(mdp, np.ones(6, dtype=np.int64), n=50, horizon=40, terminal=term, seed=3)
    b = rollout(mdp, np.ones(6, dtype=np.int64), n=50, horizon=40, terminal=term, seed=3)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.terminated.mean() > 0.9
    for i in range(50):
        L = a.lengths[i]
        # the episode stops exactly when it enters the terminal state
        assert not term[a.states[i, :L]].any()
        if a.terminated[i]:
            assert a.states[i, L] == 5
        assert np.all(a.actions[i, L:] == -1) and np.all(a.actions[i, :L] == 1)
        # moves are to a neighbour or stay
        assert np.all(np.abs(np.diff(a.states[i, :L + 1])) <= 1)
    c = rollout(mdp, np.ones(6, dtype=np.int64), n=50, horizon=40, terminal=term, seed=4)
    assert not np.array_equal(a.states, c.states)


def test_rollout_action_frequencies_match_policy():
    mdp = chain_mdp(3, slip=0.0)
    pi = np.array([[0.2, 0.8]] * 3)
    ro = rollout(mdp, pi, n=20_000, horizon=1, seed=0)
    assert abs((ro.actions[:, 0] == 1).mean() - 0.8) < 0.015


def test_rollout_bad_input():
    mdp = chain_mdp(3)
    with pytest.raises(ValueError, match=r"policy of shape \(3,\)"):
        rollout(mdp, np.ones((2, 2)) / 2, n=2, horizon=2)
    with pytest.raises(ValueError, match="horizon"):
        rollout(mdp, np.zeros(3, dtype=int), n=2, horizon=0)
