"""Q-learning schedules of ``learn_env``: epsilon decay, visit-count step sizes, optimistic
initialisation (exact values on a one-step coin-flip task)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from ltlrl.learners import learn_env
from ltlrl.product import ProductEnv


class Coin(gym.Env):
    """State 0; action a leads to the goal (1) with probability p[a], else to a trap (2)."""

    observation_space = spaces.Discrete(3)
    action_space = spaces.Discrete(2)

    def __init__(self, p=(0.5, 0.5)):
        self.p = p

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, a):
        return (1 if self.np_random.random() < self.p[int(a)] else 2), 0.0, False, False, {}


def _make(p=(0.5, 0.5)):
    return lambda: ProductEnv(Coin(p), "F g & G !t",
                              lambda o: {"g"} if o == 1 else {"t"} if o == 2 else set())


def test_alpha_decay_one_gives_sample_means():
    """alpha = 1, alpha_decay = 1: the step size 1 / (1 + n) makes Q(start, a) the sample mean
    of the outcomes of the n episodes that took a, so that sum_a n_a Q(start, a) is the number
    of successful episodes."""
    res = learn_env(_make(), algorithm="q_learning", episodes=400, n_envs=1, alpha=1.0,
                    alpha_decay=1.0, epsilon=1.0, log_every=10, seed=2)
    h = res.history
    z0 = int(_make()().reset()[0][1])  # z = s * n_q + q with s = 0
    visits, q = h.extra["visits"][z0], h.extra["q"][z0]
    assert visits.sum() == 400
    successes = float(np.sum(h.success_rate * 10))
    assert float(visits @ q) == pytest.approx(successes, abs=1e-9)
    assert 0.4 < successes / 400 < 0.6


def test_optimistic_init_keeps_unvisited_pairs_at_q_init():
    res = learn_env(_make(), algorithm="q_learning", episodes=20, n_envs=1, q_init=1.0,
                    seed=0)
    q = res.history.extra["q"]
    # only the start state's product states are ever left: everything else stays at 1
    z0 = int(_make()().reset()[0][1])
    others = np.delete(q, z0, axis=0)
    np.testing.assert_array_equal(others, 1.0)
    assert (q[z0] < 1.0).any()  # the start's actions were updated towards their outcomes


def test_epsilon_decays_to_final():
    """Action 0 always wins, action 1 always loses; epsilon 1 -> 0 over the episodes: the
    training success rate rises from about 1/2 to 1."""
    res = learn_env(_make((1.0, 0.0)), algorithm="q_learning", episodes=2000, n_envs=4,
                    alpha=0.5, epsilon=1.0, epsilon_final=0.0, log_every=100, seed=1)
    s = res.history.success_rate
    assert 0.45 < s[0] < 0.65
    assert s[-1] > 0.95
    assert np.all(np.diff(s[::5]) > -0.1)  # rising
    np.testing.assert_allclose(res.history.policy.max(axis=1), 1.0)  # final epsilon 0


@pytest.mark.parametrize("kw, match", [
    (dict(epsilon_final=1.5), "epsilon_final in"), (dict(alpha_decay=-1), "alpha_decay in"),
    (dict(q_init=np.nan), "q_init in"),
])
def test_bad_schedules_named(kw, match):
    with pytest.raises(ValueError, match=match):
        learn_env(_make(), algorithm="q_learning", episodes=1, **kw)


def test_alpha_final():
    """alpha_final = alpha is exactly the constant-step run (same seed, same samples);
    alpha_final = 0 changes the table; alpha_final > alpha is an error."""
    kw = dict(algorithm="q_learning", episodes=300, n_envs=1, alpha=0.3, epsilon=1.0, seed=7)
    a = learn_env(_make(), **kw)
    b = learn_env(_make(), alpha_final=0.3, **kw)
    np.testing.assert_array_equal(a.history.extra["q"], b.history.extra["q"])
    c = learn_env(_make(), alpha_final=0.0, **kw)
    assert not np.array_equal(a.history.extra["q"], c.history.extra["q"])
    with pytest.raises(ValueError, match=r"alpha_final in \[0.0, 0.3\]"):
        learn_env(_make(), alpha_final=0.5, **{**kw, "episodes": 1})
