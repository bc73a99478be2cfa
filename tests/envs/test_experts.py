"""The 15 x 15 grid experts of thesis Sec. 3.7 and the demonstration generator."""

import numpy as np
import pytest

from ltlrl.envs import experts
from ltlrl.product import LabelledMDP


def test_grid_is_the_slippery_15x15_of_section_3_7():
    mdp = experts.grid_mdp()
    assert (mdp.n_states, mdp.n_actions) == (225, 4)
    P = mdp.to_dense()
    centre = 7 * 15 + 7
    # with prob 0.9 the intended move, with prob 0.1 a uniformly random one of the four
    assert P[centre, 0, centre + 1] == pytest.approx(0.9 + 0.025)   # right
    assert P[centre, 0, centre + 15] == pytest.approx(0.025)        # up by a slip
    assert P[centre, 1, centre + 15] == pytest.approx(0.925)        # up: y + 1
    # a move off the grid stays: bottom-left corner, action left
    # (left as intended 0.9, a slip left 0.025, a slip down 0.025)
    assert P[0, 2, 0] == pytest.approx(0.9 + 0.025 + 0.025)


def test_data_set_shape_order_and_reproducibility():
    d = experts.generate_demonstrations(seed=3)
    assert d.states.shape == (100, 31) and d.actions.shape == (100, 30)
    assert len(d) == 100
    assert d.expert.tolist() == [0] * 25 + [1] * 25 + [2] * 25 + [3] * 25
    assert np.all(d.states[:, 0] == 112)   # the centre cell
    again = experts.generate_demonstrations(seed=3)
    assert np.array_equal(again.states, d.states) and np.array_equal(again.actions, d.actions)
    other = experts.generate_demonstrations(seed=4)
    assert not np.array_equal(other.actions, d.actions)
    gen = experts.generate_demonstrations(seed=np.random.default_rng(3))
    assert np.array_equal(gen.actions, d.actions)
    pairs = d.pairs()
    assert len(pairs) == 100 and pairs[0] == (d.states[0].tolist(), d.actions[0].tolist())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_actions_follow_the_four_state_independent_experts(seed):
    d = experts.generate_demonstrations(seed=seed)
    for j, pol in enumerate(experts.EXPERT_POLICIES):
        acts = d.actions[d.expert == j].ravel()
        freq = np.bincount(acts, minlength=4) / acts.size
        # 750 draws: binomial sd <= 0.019, so 0.07 is > 3.5 sd
        np.testing.assert_allclose(freq, pol, atol=0.07)
        assert np.all(freq[pol == 0] == 0)


def test_every_transition_is_possible_and_slips_happen_at_the_model_rate():
    mdp = experts.grid_mdp()
    d = experts.generate_demonstrations(seed=11, n_per_expert=100)
    P = mdp.transitions
    s, a, s2 = d.states[:, :-1].ravel(), d.actions.ravel(), d.states[:, 1:].ravel()
    probs = np.asarray(P[s * 4 + a, s2]).ravel()
    assert np.all(probs > 0)
    # where the intended move stays inside the grid it is taken with probability 0.925
    move = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])
    x, y = s % 15, s // 15
    tx, ty = x + move[a, 0], y + move[a, 1]
    inside = (tx >= 0) & (tx < 15) & (ty >= 0) & (ty < 15)
    hit = (s2 == ty * 15 + tx)[inside]
    # 12,000 steps: sd of the rate ~ 0.0024
    assert hit.mean() == pytest.approx(0.925, abs=0.012)


def test_sampler_matches_the_transition_rows_of_a_small_mdp():
    P = np.zeros((3, 2, 3))
    P[0, 0] = [0.2, 0.5, 0.3]
    P[0, 1] = [0.0, 0.0, 1.0]
    P[1, :, 1] = 1.0
    P[2, :, 2] = 1.0
    mdp = LabelledMDP.from_dense(P, [set(), set(), set()], 0)
    states, actions = experts.sample_trajectories(mdp, np.array([1.0, 0.0]), 0, 1, n=20_000,
                                                  seed=0)
    assert np.all(actions == 0)
    freq = np.bincount(states[:, 1], minlength=3) / 20_000
    np.testing.assert_allclose(freq, [0.2, 0.5, 0.3], atol=0.015)
    states, _ = experts.sample_trajectories(mdp, np.array([[0.5, 0.5], [1, 0], [1, 0]]), 0, 3,
                                            n=20_000, seed=1)
    # state 2 absorbs: P(s_1 = 2) = 0.5 * 0.3 + 0.5
    assert np.mean(states[:, 1] == 2) == pytest.approx(0.65, abs=0.015)
    assert np.array_equal(states[states[:, 1] == 2, 3], np.full(np.sum(states[:, 1] == 2), 2))


def test_features_are_action_indicators():
    phi = experts.action_features(225)
    assert phi.shape == (225, 4, 4)
    assert np.array_equal(phi[17], np.eye(4))


def test_bad_input_is_named():
    mdp = experts.grid_mdp()
    with pytest.raises(ValueError, match="policy of shape"):
        experts.sample_trajectories(mdp, np.ones(3) / 3, 0, 5, n=2)
    with pytest.raises(ValueError, match="start states in"):
        experts.sample_trajectories(mdp, np.ones(4) / 4, np.array([0, 400]), 5)
    with pytest.raises(ValueError, match="probability vectors"):
        experts.sample_trajectories(mdp, np.array([0.5, 0.5, 0.5, 0.0]), 0, 5, n=2)
    with pytest.raises(ValueError, match="n_per_expert"):
        experts.generate_demonstrations(seed=0, n_per_expert=0)
    with pytest.raises(ValueError, match="start="):
        experts.generate_demonstrations(seed=0, start="middle")
