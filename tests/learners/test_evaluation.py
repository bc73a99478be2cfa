"""Monte Carlo and TD(0) converge to exact policy evaluation on small chains."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.learners import monte_carlo_evaluation, policy_evaluation, td0
from tests.learners.conftest import chain_mdp


def _setup():
    mdp = chain_mdp(6, slip=0.2)
    pi = np.tile([0.3, 0.7], (6, 1))
    r = np.full((6, 2), -1.0)
    r[4, 1] = 5.0  # pushing right from the cell next to the goal
    term = np.zeros(6, dtype=bool)
    term[5] = True
    exact = policy_evaluation(mdp, pi, r, gamma=0.9, terminal=term).v
    return mdp, pi, r, term, exact


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_monte_carlo_converges_to_exact_values(seed):
    mdp, pi, r, term, exact = _setup()
    v = monte_carlo_evaluation(mdp, pi, r, gamma=0.9, terminal=term, episodes=6000,
                               horizon=200, start="uniform", seed=seed)
    # values range over ~[-4.4, 4.1]; over 12 seeds the error is <= 0.18, while a wrong
    # discount (0.85) is off by 0.52
    np.testing.assert_allclose(v, exact, atol=0.25)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_td0_converges_to_exact_values(seed):
    mdp, pi, r, term, exact = _setup()
    v = td0(mdp, pi, r, gamma=0.9, terminal=term, episodes=6000, horizon=200,
            start="uniform", seed=seed)
    # values range over ~[-4.4, 4.1]; TD with a wrong discount (0.85) is off by > 0.5
    np.testing.assert_allclose(v, exact, atol=0.3)
    assert np.mean(np.abs(v - exact)) < 0.14  # 16 seeds: <= 0.125; wrong gamma: 0.18
    wrong = policy_evaluation(mdp, pi, r, gamma=0.85, terminal=term).v
    assert np.max(np.abs(wrong - exact)) > 0.5


def test_evaluation_is_reproducible_and_distinguishes_policies():
    mdp, pi, r, term, exact = _setup()
    a = td0(mdp, pi, r, gamma=0.9, terminal=term, episodes=500, horizon=100, seed=5,
            start="uniform")
    b = td0(mdp, pi, r, gamma=0.9, terminal=term, episodes=500, horizon=100, seed=5,
            start="uniform")
    np.testing.assert_array_equal(a, b)
    left = np.tile([0.9, 0.1], (6, 1))
    other = policy_evaluation(mdp, left, r, gamma=0.9, terminal=term).v
    assert np.max(np.abs(other - exact)) > 0.5
    v = monte_carlo_evaluation(mdp, left, r, gamma=0.9, terminal=term, episodes=3000,
                               horizon=200, start="uniform", seed=0)
    # state 4 is rarely visited under this policy, hence the looser tolerance
    np.testing.assert_allclose(v, other, atol=0.4)
    assert np.max(np.abs(v - exact)) > 3.0


def test_constant_rate_monte_carlo_eq_2_25():
    mdp, pi, r, term, exact = _setup()
    v = monte_carlo_evaluation(mdp, pi, r, gamma=0.9, terminal=term, episodes=8000,
                               horizon=200, start="uniform", alpha=0.05, n_envs=100, seed=1)
    np.testing.assert_allclose(v, exact, atol=0.25)
