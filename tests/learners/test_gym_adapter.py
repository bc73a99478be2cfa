"""Gymnasium adapter: FrozenLake's model through the tabular learners; sample-based Q-learning."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from ltlrl.learners import policy_evaluation, value_iteration  # noqa: E402
from ltlrl.learners.gym_adapter import gym_q_learning, tabular_model  # noqa: E402


def test_frozenlake_model_value_iteration_matches_simulation():
    env = gym.make("FrozenLake-v1", is_slippery=True, max_episode_steps=100_000)
    model = tabular_model(env)
    assert model.mdp.n_states == 16 and model.mdp.n_actions == 4
    assert model.terminal[15] and model.terminal[5] and not model.terminal[0]
    vi = value_iteration(model.mdp, model.reward, gamma=0.99, terminal=model.terminal)
    # known optimum of slippery FrozenLake 4x4 with gamma 0.99: V*(0) ~ 0.542
    assert vi.v[0] == pytest.approx(0.542, abs=0.01)
    # simulate the greedy policy in the real env: success frequency ~ undiscounted value
    ev = policy_evaluation(model.mdp, vi.policy, model.reward, gamma=1.0, terminal=model.terminal)
    env.reset(seed=0)
    wins = 0
    for _ in range(1500):
        obs, _ = env.reset()
        while True:
            obs, r, term, trunc, _ = env.step(int(vi.policy[obs]))
            if term or trunc:
                wins += r > 0
                break
    assert abs(wins / 1500 - ev.v[0]) < 0.06


def test_gym_q_learning_on_deterministic_frozenlake():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    q, returns = gym_q_learning(env, episodes=1500, gamma=0.95, alpha=0.5, epsilon=0.2, seed=0,
                                progress=False)
    assert returns[-300:].mean() > 0.5
    model = tabular_model(env)
    vi = value_iteration(model.mdp, model.reward, gamma=0.95, terminal=model.terminal)
    # the greedy Q-learning policy is optimal from the start state
    ev = policy_evaluation(model.mdp, q.argmax(axis=1), model.reward, gamma=0.95,
                           terminal=model.terminal)
    assert ev.v[0] == pytest.approx(vi.v[0], abs=1e-9)
    a, _ = gym_q_learning(env, episodes=50, gamma=0.95, seed=3, progress=False)
    b, _ = gym_q_learning(env, episodes=50, gamma=0.95, seed=3, progress=False)
    np.testing.assert_array_equal(a, b)


def test_tabular_model_needs_a_model():
    env = gym.make("CartPole-v1")
    with pytest.raises(ValueError, match="env.unwrapped.P"):
        tabular_model(env)
