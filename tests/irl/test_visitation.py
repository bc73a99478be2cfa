"""Visitation frequencies (Algorithms 1-2) against geometric series, dense linear algebra and
Monte-Carlo rollouts; trajectory log-likelihoods against hand products."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlrl import irl
from ltlrl.irl import Trajectory
from ltlrl.product import LabelledMDP

from .conftest import grid


def random_mdp(rng, S=7, A=3, density=0.5):
    P = rng.random((S, A, S)) * (rng.random((S, A, S)) < density)
    P[:, :, 0] += 1e-3
    P /= P.sum(axis=2, keepdims=True)
    return LabelledMDP.from_dense(P, [()] * S, 0), P


def random_policy(rng, S, A):
    pi = rng.random((S, A)) ** 3
    return pi / pi.sum(axis=1, keepdims=True)


def demos_from_starts(starts):
    # the infinite-horizon visitation of a policy uses only the start states
    return [Trajectory([s], []) for s in starts]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_policy_visitation_geometric_identities(seed):
    rng = np.random.default_rng(seed)
    mdp, _ = random_mdp(rng)
    pi = random_policy(rng, 7, 3)
    lengths = [3, 10, 1, 10, 25]
    demos = [Trajectory([int(s)] + [0] * L, [0] * L) for s, L in zip(rng.integers(0, 7, 5), lengths)]
    # possible moves: random_mdp reaches state 0 from everywhere with every action
    beta = rng.random(5)
    n, g = 5, 0.85
    D = irl.visitation_from_policy(mdp, pi, demos, gamma=g, responsibilities=beta)
    assert D.shape == (7, 3) and np.all(D >= 0)
    assert D.sum() == pytest.approx(beta.sum() / (n * (1 - g)), rel=1e-10)
    Dh = irl.visitation_from_policy(mdp, pi, demos, gamma=g, responsibilities=beta,
                                    horizon="demonstrations")
    expect = sum(b * (1 - g ** L) / (1 - g) for b, L in zip(beta, lengths)) / n
    assert Dh.sum() == pytest.approx(expect, rel=1e-10)
    D7 = irl.visitation_from_policy(mdp, pi, demos, gamma=g, responsibilities=beta, horizon=7)
    assert D7.sum() == pytest.approx(beta.sum() * (1 - g ** 7) / (n * (1 - g)), rel=1e-10)
    # D(s, a) = pi(a|s) D(s) (Eq. 2.4)
    np.testing.assert_allclose(D, D.sum(axis=1, keepdims=True) * pi, rtol=1e-10, atol=1e-14)


def test_demos_fixture_is_valid_on_dense_random_mdp():
    # guard for the test above: state 0 is reachable from everywhere with every action
    rng = np.random.default_rng(0)
    mdp, P = random_mdp(rng)
    assert np.all(P[:, :, 0] > 0)


@pytest.mark.parametrize("seed", [3, 4])
def test_policy_visitation_equals_dense_linear_algebra(seed):
    rng = np.random.default_rng(seed)
    mdp, P = random_mdp(rng)
    pi = random_policy(rng, 7, 3)
    demos = [Trajectory([2, 0], [1]), Trajectory([5, 0, 0, 0], [0, 2, 1]), Trajectory([2], [])]
    beta = np.array([[0.2, 0.8], [1.0, 0.0], [0.5, 0.5]])
    g = 0.9
    M = np.einsum("sa,sat->st", pi, P)                   # dense S x S chain
    D = irl.visitation_from_policy(mdp, np.stack([pi, pi]), demos, gamma=g,
                                   responsibilities=beta)
    lengths = [1, 3, 0]
    for j in range(2):
        rho = np.zeros(7)
        for (s, b) in zip([2, 5, 2], beta[:, j]):
            rho[s] += b / 3
        Ds = np.linalg.solve(np.eye(7) - g * M.T, rho)   # sum_t gamma^t (M^T)^t rho
        np.testing.assert_allclose(D[j], Ds[:, None] * pi, rtol=1e-9, atol=1e-12)
        # finite horizons: explicit sums
        Dsh = np.zeros(7)
        for s, b, L in zip([2, 5, 2], beta[:, j], lengths):
            x = np.zeros(7)
            x[s] = b / 3
            for t in range(L):
                Dsh += g ** t * x
                x = x @ M
        Dh = irl.visitation_from_policy(mdp, pi, demos, gamma=g, responsibilities=beta[:, j],
                                        horizon="demonstrations")
        np.testing.assert_allclose(Dh, Dsh[:, None] * pi, rtol=1e-9, atol=1e-12)


def _rollout_visitation(P, pi, starts, g, horizon, n_roll, rng):
    """Monte-Carlo estimate of the discounted state-action visitation (vectorised)."""
    S, A, _ = P.shape
    cumP = np.cumsum(P, axis=2)
    cumpi = np.cumsum(pi, axis=1)
    s = np.repeat(starts, n_roll)
    w = 1.0 / n_roll / len(starts)
    D = np.zeros((S, A))
    for t in range(horizon):
        a = np.minimum((rng.random(s.size)[:, None] > cumpi[s]).sum(axis=1), A - 1)
        np.add.at(D, (s, a), w * g ** t)
        s = np.minimum((rng.random(s.size)[:, None] > cumP[s, a]).sum(axis=1), S - 1)
    return D


def test_policy_visitation_matches_rollouts():
    rng = np.random.default_rng(7)
    mdp, P = random_mdp(rng, S=6, A=2)
    pi = random_policy(rng, 6, 2)
    starts = np.array([1, 4])
    demos = demos_from_starts(starts)
    g = 0.7
    D = irl.visitation_from_policy(mdp, pi, demos, gamma=g)
    est = _rollout_visitation(P, pi, starts, g, 60, 20000, rng)
    # Monte-Carlo standard error is about 0.01 per entry here; a wrong recursion is off by >0.1
    np.testing.assert_allclose(est, D, atol=0.03)
    assert abs(est.sum() - 1 / (1 - g)) < 1e-6


def test_demonstration_visitation_eq_3_38_by_hand():
    mdp = grid(3, 1)
    demos = [Trajectory([0, 1, 2], [0, 0]), Trajectory([2, 2, 1], [0, 2])]
    g = 0.5
    D = irl.visitation_from_demonstrations(mdp, demos, gamma=g)
    expect = np.zeros((3, 4))
    expect[0, 0] += 1 / 2
    expect[1, 0] += g / 2
    expect[2, 0] += 1 / 2
    expect[2, 2] += g / 2
    np.testing.assert_allclose(D, expect)
    Db = irl.visitation_from_demonstrations(mdp, demos, gamma=g, responsibilities=[[1, 0], [0.25, 0.75]])
    assert Db.shape == (2, 3, 4)
    np.testing.assert_allclose(Db[0], [[0.5, 0, 0, 0], [g / 2, 0, 0, 0], [0.25 / 2, 0, 0.25 * g / 2, 0]])
    # sum = sum_i beta_i (1 - gamma^T_i) / (n (1 - gamma))
    assert Db[1].sum() == pytest.approx(0.75 * (1 - g ** 2) / (2 * (1 - g)))
    with pytest.raises(ValueError, match=r"responsibilities of shape \(2,\) or \(2, K\)"):
        irl.visitation_from_demonstrations(mdp, demos, gamma=g, responsibilities=[1, 2, 3])


def test_terminal_states_stop_the_visitation():
    mdp = grid(3, 1)
    pi = np.tile([1.0, 0, 0, 0], (3, 1))                  # always right
    demos = [Trajectory([0], [])]
    g = 0.5
    term = np.array([False, False, True])
    D = irl.visitation_from_policy(mdp, pi, demos, gamma=g, terminal=term)
    np.testing.assert_allclose(D[:, 0], [1, g, 0])        # no action at the terminal state
    D = irl.visitation_from_policy(mdp, pi, demos, gamma=g)
    np.testing.assert_allclose(D[:, 0], [1, g, g * g / (1 - g)])


def test_trajectory_log_likelihood_by_hand_and_without_underflow():
    mdp = grid(3, 1, slip=0.2)                            # P(right | right) = 0.85 in the middle
    pi = np.tile([0.7, 0.1, 0.1, 0.1], (3, 1))
    t = Trajectory([0, 1, 1], [0, 1])
    ll = irl.trajectory_log_likelihood(mdp, pi, [t])
    P = mdp.transitions
    expect = np.log(0.7 * P[0 * 4 + 0, 1] * 0.1 * P[1 * 4 + 1, 1])
    assert ll.shape == (1,) and ll[0] == pytest.approx(expect)
    assert irl.trajectory_log_likelihood(mdp, pi, [t], include_dynamics=False)[0] == \
        pytest.approx(np.log(0.07))
    long = Trajectory([0] * 3001, [2] * 3000)             # 3000 steps: the product underflows
    ll2 = irl.trajectory_log_likelihood(mdp, np.stack([pi, pi[:, ::-1]]), [long, t])
    assert ll2.shape == (2, 2) and np.all(np.isfinite(ll2))
    assert ll2[0, 0] == pytest.approx(3000 * np.log(0.1 * P[2, 0]))


def test_feature_expectation():
    mdp = grid(2, 1)
    D = np.arange(8.0).reshape(2, 4)
    phi = np.arange(16.0).reshape(2, 4, 2)
    np.testing.assert_allclose(irl.feature_expectation(mdp, phi, D),
                               np.einsum("sa,sad->d", D, phi))
    phis = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_allclose(irl.feature_expectation(mdp, phis, D), D.sum(axis=1) @ phis)



@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.floats(0.05, 0.99),
       lengths=st.lists(st.integers(0, 12), min_size=1, max_size=6))
def test_visitation_masses_for_all_inputs(seed, gamma, lengths):
    """Eq. 3.38 and Algorithm 2 put sum_i beta_i (1 - gamma^T_i) / (n (1 - gamma)) mass on the
    state-action pairs over the demonstrations' horizons, and sum_i beta_i / (n (1 - gamma))
    over an infinite horizon, for every MDP, policy, weights and lengths."""
    rng = np.random.default_rng(seed)
    mdp, P = random_mdp(rng, S=5, A=2)
    pi = random_policy(rng, 5, 2)
    # demonstrations that are possible: walk with random actions along positive-probability moves
    demos = []
    for L in lengths:
        s = [int(rng.integers(5))]
        a = []
        for _ in range(L):
            act = int(rng.integers(2))
            nxt = int(rng.choice(5, p=P[s[-1], act]))
            a.append(act)
            s.append(nxt)
        demos.append(Trajectory(s, a))
    beta = rng.random(len(lengths))
    n = len(lengths)
    finite = sum(b * (1 - gamma ** L) / (1 - gamma) for b, L in zip(beta, lengths)) / n
    Dd = irl.visitation_from_demonstrations(mdp, demos, gamma=gamma, responsibilities=beta)
    assert Dd.sum() == pytest.approx(finite, rel=1e-9, abs=1e-12)
    Dh = irl.visitation_from_policy(mdp, pi, demos, gamma=gamma, responsibilities=beta,
                                    horizon="demonstrations")
    assert Dh.sum() == pytest.approx(finite, rel=1e-9, abs=1e-12)
    Dinf = irl.visitation_from_policy(mdp, pi, demos, gamma=gamma, responsibilities=beta)
    assert Dinf.sum() == pytest.approx(beta.sum() / (n * (1 - gamma)), rel=1e-8)
    assert np.all(Dinf >= -1e-12) and np.all(Dinf + 1e-12 >= Dh)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.lists(st.integers(0, 50), min_size=1, max_size=8), min_size=1, max_size=5))
def test_jsonl_round_trip_for_all_trajectories(tmp_path_factory, state_lists):
    demos = [Trajectory(s, [k % 4 for k in range(len(s) - 1)]) for s in state_lists]
    path = tmp_path_factory.mktemp("jsonl") / "d.jsonl"
    irl.save_demonstrations(path, demos)
    assert irl.load_demonstrations(path) == demos
