"""Potential-based shaping (Eq. 4.1): arithmetic, policy invariance (Eqs. 4.6-4.7) on a product
MDP solved exactly, and the telescoping sum through the gymnasium wrapper."""

from __future__ import annotations

import importlib

import gymnasium as gym
import numpy as np
import pytest

from ltlrl.shaping import PotentialShapingWrapper, potential_shaping, shaped_reward


def test_potential_shaping_arithmetic():
    phi = np.array([0.0, 1.0, 2.0, 4.0])
    term = np.array([False, False, False, True])
    s = np.array([0, 1, 2, 2])
    s2 = np.array([1, 2, 3, 0])
    r = np.array([1.0, 0.0, 10.0, 0.0])
    got = potential_shaping(r, phi, s, s2, gamma=0.5, terminal=term)
    # r + 0.5 * phi(s') - phi(s), phi(terminal s') = 0
    assert np.allclose(got, [1 + 0.5 - 0, 0 + 1 - 1, 10 + 0 - 2, 0 + 0 - 2])
    got = potential_shaping(r, phi, s, s2, gamma=0.5)
    assert got[2] == pytest.approx(10 + 2 - 2)
    with pytest.raises(ValueError, match="Expected next_states in"):
        potential_shaping(r, phi, s, s2 + 4, gamma=0.5)
    with pytest.raises(ValueError, match="same shape"):
        potential_shaping(r, phi, s, s2[:2], gamma=0.5)


def test_policy_invariance_on_the_chapter4_product():
    """Q~ = Q - phi (Eq. 4.6) exactly, so the greedy policies agree (Eq. 4.7)."""
    learners = importlib.import_module("ltlrl.learners")
    from ltlrl.envs import chapter4_world
    from ltlrl.envs.chapter4 import CHAPTER4_TASK
    from ltlrl.ltl import translate
    from ltlrl.product.compose import compose
    from ltlrl.shaping import critic_init

    p = compose(chapter4_world().to_mdp(), translate(CHAPTER4_TASK, semantics="finite"))
    task = learners.TaskReward()
    r = task.reward(p)
    term = task.terminal(p)
    gamma = 0.95
    phi = 10 * critic_init(p, gamma=gamma)
    rs = shaped_reward(p, r, phi, gamma=gamma, terminal=term)
    rs[term] = 0.0
    base = learners.value_iteration(p, r, gamma=gamma, terminal=term)
    shaped = learners.value_iteration(p, rs, gamma=gamma, terminal=term)
    live = ~term
    assert np.allclose(shaped.q[live], base.q[live] - phi[live, None], atol=1e-6)
    qs = shaped.q[live]
    best = base.q[live].argmax(1)
    assert np.all(qs[np.arange(qs.shape[0]), best] >= qs.max(1) - 1e-6)
    # the shaping is not trivial
    assert np.abs(rs - r)[live].max() > 0.1


class Chain(gym.Env):
    """0 -> 1 -> ... -> n-1 (terminal) with action 1, stay with action 0; reward 1 at the end."""

    def __init__(self, n=5):
        self.n = n
        self.observation_space = gym.spaces.Discrete(n)
        self.action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = 0
        return self.s, {}

    def step(self, action):
        self.s = min(self.s + int(action), self.n - 1)
        done = self.s == self.n - 1
        return self.s, float(done), done, False, {}


def test_wrapper_telescopes():
    gamma = 0.9
    phi = np.array([3.0, 1.0, 4.0, 1.0, 5.0])
    env = PotentialShapingWrapper(Chain(), lambda s: phi[s], gamma=gamma)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    total, raw, t, done = 0.0, 0.0, 0, False
    while not done:
        obs, r, done, trunc, info = env.step(int(rng.integers(2)))
        total += gamma ** t * r
        raw += gamma ** t * info["unshaped_reward"]
        t += 1
    # sum_t gamma^t r~_t = sum_t gamma^t r_t - phi(s_0)  (potential 0 after termination)
    assert total == pytest.approx(raw - phi[0])


def test_wrapper_over_a_product_table():
    class Obs(gym.Wrapper):
        def reset(self, **kw):
            s, info = self.env.reset(**kw)
            return (s, 0), info

        def step(self, a):
            s, r, d, t, i = self.env.step(a)
            return (s, 0), r, d, t, i

    class FakeProduct:
        n_states = 5

        def index(self, s, q):
            return s if q == 0 else -1

    phi = np.arange(5.0)
    env = PotentialShapingWrapper(Obs(Chain()), phi, gamma=1.0, product=FakeProduct())
    env.reset()
    _, r, *_ = env.step(1)
    assert r == pytest.approx(1.0)  # 0 + 1 * phi(1) - phi(0)
    with pytest.raises(ValueError, match="Expected a potential of shape"):
        PotentialShapingWrapper(Chain(), np.zeros(3), gamma=0.9, product=FakeProduct())
    with pytest.raises(ValueError, match="Expected a callable potential"):
        PotentialShapingWrapper(Chain(), np.zeros(5), gamma=0.9)


@pytest.mark.parametrize("violation", ["terminate", "penalty"])
def test_wrapper_over_product_env_on_the_chapter4_world(violation):
    """Over ProductEnv (same automaton as the product) the wrapper adds exactly
    gamma * phi(s', q') - phi(s, q) with phi = critic_init, and the shaped returns telescope."""
    from ltlrl.envs import GridWorldEnv, chapter4_world
    from ltlrl.envs.chapter4 import CHAPTER4_TASK
    from ltlrl.ltl import translate
    from ltlrl.product import ProductEnv
    from ltlrl.product.compose import compose
    from ltlrl.shaping import critic_init

    grid = chapter4_world()
    aut = translate(CHAPTER4_TASK, semantics="finite")
    product = compose(grid.to_mdp(), aut, violation="sink" if violation == "terminate"
                      else "stay")
    phi = critic_init(product, gamma=0.9)
    kw = {"penalty": -5.0} if violation == "penalty" else {}
    base = ProductEnv(GridWorldEnv(grid=grid), aut, violation=violation, accept_reward=10.0,
                      **kw)
    env = PotentialShapingWrapper(base, phi, gamma=0.9, product=product)
    rng = np.random.default_rng(1)
    for episode in range(3):
        obs, _ = env.reset(seed=episode)
        assert env._last == phi[product.index(*obs)]
        total = raw = 0.0
        for t in range(200):
            obs, r, term, trunc, info = env.step(int(rng.integers(4)))
            total += 0.9 ** t * r
            raw += 0.9 ** t * info["unshaped_reward"]
            if term or trunc:
                break
        tail = 0.0 if term else 0.9 ** (t + 1) * env._last
        assert total == pytest.approx(raw - phi[product.initial] + tail)


def test_shaped_reward_checks_its_inputs_like_the_learners():
    """shaped_reward validates with the MDP contract: terminal as a list of states means
    those states (it used to be read as a bool array), bad values are named."""
    from types import SimpleNamespace

    import scipy.sparse as sp

    # 0 -> 1 -> 2 (absorbing), one action
    T = sp.csr_matrix(np.array([[0, 1, 0], [0, 0, 1], [0, 0, 1]], dtype=float))
    model = SimpleNamespace(n_states=3, n_actions=1, transitions=T, initial=0)
    phi = np.array([1.0, 2.0, 4.0])
    by_list = shaped_reward(model, np.zeros(3), phi, gamma=0.5, terminal=[2])
    by_mask = shaped_reward(model, np.zeros(3), phi, gamma=0.5,
                            terminal=np.array([False, False, True]))
    np.testing.assert_allclose(by_list, [[0.5 * 2 - 1], [0.5 * 0 - 2], [0.5 * 0 - 4]])
    np.testing.assert_array_equal(by_list, by_mask)
    with pytest.raises(ValueError, match="Expected finite potential, got nan at state 1"):
        shaped_reward(model, np.zeros(3), np.array([0.0, np.nan, 0.0]), gamma=0.5)
    with pytest.raises(ValueError, match=r"Expected reward of shape \(3, 1\) or \(3,\)"):
        shaped_reward(model, np.zeros(4), phi, gamma=0.5)
    with pytest.raises(ValueError, match=r"Expected gamma in \[0, 1\]"):
        shaped_reward(model, np.zeros(3), phi, gamma=1.5)
