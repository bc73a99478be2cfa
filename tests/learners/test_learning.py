"""Learning claims over several seeds, scored by the exact success probability of the final
policy (thresholds far above what the uniform policy or a broken learner reaches)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from ltlrl.learners import (BASELINES, ActorCritic, QLearning, TaskReward,
                            max_reachability_probability, q_learning, reachability_probability,
                            reinforce, value_iteration)
from tests.learners.conftest import Chapter4DFA, chain_mdp, chapter4_product, thesis_critic

SMALL_MAP = """
S......
.......
###..##
1.....2
.....33
"""


@pytest.fixture(scope="module")
def small_product():
    envs = importlib.import_module("ltlrl.envs")
    compose = importlib.import_module("ltlrl.product.compose").compose
    return compose(envs.GridWorld.from_ascii(SMALL_MAP, slip=0.1).to_mdp(), Chapter4DFA())


def _success(product, policy) -> float:
    fail = product.rejecting | product.violating
    return float(reachability_probability(product, policy, product.accepting,
                                          avoid=fail)[product.initial])


def test_small_task_baselines(small_product):
    fail = small_product.rejecting | small_product.violating
    pmax = max_reachability_probability(small_product, small_product.accepting, avoid=fail)[0]
    assert 0.9 < pmax[small_product.initial] < 1.0
    uniform = np.full((small_product.n_states, 4), 0.25)
    assert _success(small_product, uniform) < 0.02


def test_actor_critic_learns_small_task_from_shaped_start(small_product):
    probs = []
    for seed in range(5):
        ac = ActorCritic(small_product, TaskReward(), gamma=0.95,
                         critic_init=thesis_critic(small_product, 0.95), horizon=50, seed=seed)
        hist = ac.train(150, progress=False)
        probs.append(_success(small_product, hist.policy))
        assert hist.mean_return.shape == (150,) and hist.first_success is not None
        # the learning curve goes up: late success rate well above the early one
        assert hist.success_rate[-20:].mean() > hist.success_rate[:10].mean() + 0.3
    assert min(probs) > 0.8, probs


def test_actor_critic_chapter4_shaped_vs_unshaped():
    """Thesis Sec. 4.5 claim on the chapter-4 world (violations terminate): from the Eq. 4.33
    initialisation the final policy reaches >= 90% of Pmax within 2,000 episodes in most
    seeds; from a zero critic it does not complete the task."""
    product = chapter4_product("sink")
    fail = product.rejecting | product.violating
    pmax = max_reachability_probability(product, product.accepting, avoid=fail)[0][0]
    shaped, unshaped = [], []
    init = thesis_critic(product, 0.95)
    for seed in range(5):
        h = ActorCritic(product, TaskReward(), critic_init=init, seed=seed).train(200,
                                                                                   progress=False)
        shaped.append(_success(product, h.policy))
    for seed in range(3):
        h = ActorCritic(product, TaskReward(), seed=seed).train(200, progress=False)
        unshaped.append(_success(product, h.policy))
    assert sum(p >= 0.9 * pmax for p in shaped) >= 4, (shaped, pmax)
    assert max(unshaped) < 0.5, unshaped


def test_actor_critic_is_reproducible(small_product):
    init = thesis_critic(small_product, 0.95)
    runs = [ActorCritic(small_product, seed=s, horizon=30, critic_init=init).train(
        5, progress=False) for s in (1, 1, 2)]
    np.testing.assert_array_equal(runs[0].extra["theta"], runs[1].extra["theta"])
    np.testing.assert_array_equal(runs[0].mean_return, runs[1].mean_return)
    assert not np.array_equal(runs[0].extra["theta"], runs[2].extra["theta"])


def test_actor_critic_critic_update_is_td0_on_a_fixed_point():
    # one state looping with reward 1: V* = 1 / (1 - gamma); the critic started there stays
    from tests.learners.conftest import raw_mdp
    mdp = raw_mdp(np.ones((1, 2, 1)))
    ac = ActorCritic(mdp, np.ones((1, 2)), gamma=0.9, critic_init=[10.0], horizon=20, seed=0)
    ac.train(3, progress=False)
    np.testing.assert_allclose(ac.value, [10.0])
    np.testing.assert_allclose(ac.theta, 0.0, atol=1e-12)   # all TD errors are zero
    ac2 = ActorCritic(mdp, np.ones((1, 2)), gamma=0.9, critic_init=[0.0], horizon=20, seed=0)
    h = ac2.train(200, progress=False)
    np.testing.assert_allclose(h.value, [10.0], atol=1e-3)


def _line_mdp(n: int = 6) -> object:
    """States 0..n-1, every action moves s -> s+1 (n-1 absorbing): each state is visited at
    most once per episode."""
    from tests.learners.conftest import raw_mdp
    P = np.zeros((n, 2, n))
    for s in range(n):
        P[s, :, min(s + 1, n - 1)] = 1.0
    return raw_mdp(P)


def test_sequential_critic_update_equals_the_plain_step_with_one_visit():
    # Thesis Sec. 4.4, step 4: V(z) += beta * delta. With one visit per state and batch the
    # sequential and the mean forms are that plain step, computed here by hand.
    mdp = _line_mdp(6)
    rng = np.random.default_rng(3)
    reward = rng.normal(size=6)          # per state, the same for both actions
    term = np.zeros(6, dtype=bool)
    term[5] = True
    v0 = rng.normal(size=6)
    expect = v0.copy()
    expect[5] = 0.0
    for s in range(5):
        nxt = 0.0 if s + 1 == 5 else v0[s + 1]
        expect[s] += 0.3 * (reward[s] + 0.9 * nxt - v0[s])
    for mode in ("sequential", "mean"):
        ac = ActorCritic(mdp, reward, terminal=term, gamma=0.9, beta=0.3, rollouts=1,
                         horizon=10, critic_init=v0, critic_update=mode, seed=5)
        ac.iterate()
        np.testing.assert_allclose(ac.value, expect, rtol=0, atol=1e-12)


def test_sequential_critic_update_is_k_thesis_steps_towards_the_batch_target():
    # one state looping with reward 1, visited k = 20 times in the batch, V = 0: every TD
    # error is 1, the batch target G = 1; k steps V += beta (G - V) give 1 - (1 - beta)^k
    from tests.learners.conftest import raw_mdp
    mdp = raw_mdp(np.ones((1, 2, 1)))
    for beta in (0.1, 0.5, 1.0):
        ac = ActorCritic(mdp, np.ones((1, 2)), gamma=0.9, beta=beta, rollouts=1, horizon=20,
                         critic_init=[0.0], critic_update="sequential", seed=0)
        ac.iterate()
        v = 0.0
        for _ in range(20):
            v += beta * (1.0 - v)
        np.testing.assert_allclose(ac.value, [v], rtol=1e-12)
        mean = ActorCritic(mdp, np.ones((1, 2)), gamma=0.9, beta=beta, rollouts=1, horizon=20,
                           critic_init=[0.0], critic_update="mean", seed=0)
        mean.iterate()
        np.testing.assert_allclose(mean.value, [beta])


@pytest.mark.parametrize("beta", [0.1, 0.5, 1.0])
def test_sequential_critic_update_is_stable_under_many_visits(beta):
    # 200 visits per batch (4 rollouts x 50 steps) of one state: the value rises
    # monotonically to V* = 1 / (1 - gamma) = 10 and never overshoots (a per-sample step with
    # the batch's TD errors summed, k * beta * delta, would jump to ~200 * beta at once)
    from tests.learners.conftest import raw_mdp
    mdp = raw_mdp(np.ones((1, 2, 1)))
    ac = ActorCritic(mdp, np.ones((1, 2)), gamma=0.9, beta=beta, rollouts=4, horizon=50,
                     critic_init=[0.0], critic_update="sequential", seed=0)
    seen = []
    for _ in range(200):
        ac.iterate()
        seen.append(float(ac.value[0]))
    assert np.all(np.diff(seen) >= -1e-12) and max(seen) <= 10.0 + 1e-9
    np.testing.assert_allclose(seen[-1], 10.0, atol=1e-6)


def test_actor_critic_rejects_an_unknown_critic_update():
    from tests.learners.conftest import raw_mdp
    mdp = raw_mdp(np.ones((1, 2, 1)))
    with pytest.raises(ValueError, match="Expected critic_update in"):
        ActorCritic(mdp, np.ones((1, 2)), critic_update="batch")


@pytest.mark.parametrize("baseline", BASELINES)
def test_reinforce_learns_small_task_with_every_baseline(small_product, baseline):
    probs = [_success(small_product,
                      reinforce(small_product, TaskReward(), gamma=0.95, iterations=150,
                                horizon=50, alpha=3.0, baseline=baseline, seed=s,
                                progress=False).policy)
             for s in range(3)]
    # the uniform policy scores 0.005; an occasional run converges more slowly (~0.5)
    assert np.median(probs) > 0.75 and min(probs) > 0.3, probs


def test_q_learning_matches_value_iteration_on_a_chain():
    mdp = chain_mdp(5, slip=0.2)
    r = np.full((5, 2), -0.1)
    r[3, 1] = 1.0
    term = np.zeros(5, dtype=bool)
    term[4] = True
    vi = value_iteration(mdp, r, gamma=0.9, terminal=term)
    ql = QLearning(mdp, r, gamma=0.9, alpha=0.1, epsilon=0.5, rollouts=32, horizon=60,
                   terminal=term, seed=0)
    hist = ql.train(300, progress=False)
    np.testing.assert_allclose(hist.extra["q"][:4], vi.q[:4], atol=0.1)
    assert hist.policy.argmax(axis=1)[:4].tolist() == vi.policy[:4].tolist()


def test_q_learning_learns_small_task(small_product):
    probs = [_success(small_product,
                      q_learning(small_product, TaskReward(), gamma=0.95, episodes=3000,
                                 horizon=50, rollouts=30, seed=s, progress=False).policy)
             for s in range(4)]
    # typical runs reach ~0.9 (uniform policy: 0.005); about one run in eight is slower (~0.5)
    assert np.mean(probs) > 0.6 and max(probs) > 0.85, probs


def test_task_reward_arrays_and_errors(small_product):
    arr = TaskReward(accept=10, penalty=-1, step=-0.01).arrays(small_product)
    acc, vio = small_product.accepting, small_product.violating
    assert np.all(arr.enter[acc] == 10) and np.all(arr.enter[vio & ~acc] == -1)
    assert np.all(arr.terminal == (acc | small_product.rejecting | vio))
    # expected reward = step + sum_s' P(s'|s,a) enter(s'), computed row by row
    P = small_product.transitions.toarray()
    s = int(np.flatnonzero(~arr.terminal)[3])
    for a in range(4):
        assert arr.expected[s, a] == pytest.approx(-0.01 + P[s * 4 + a] @ arr.enter)
    with pytest.raises(ValueError, match="violation='stay'"):
        TaskReward(violation="penalty", penalty=-5).arrays(small_product)
    with pytest.raises(ValueError, match="violation='terminate' or 'penalty'"):
        TaskReward(violation="ignore")


def test_task_reward_penalty_mode_on_stay_product():
    envs = importlib.import_module("ltlrl.envs")
    compose = importlib.import_module("ltlrl.product.compose").compose
    product = compose(envs.GridWorld.from_ascii(SMALL_MAP, slip=0.1).to_mdp(), Chapter4DFA(),
                      violation="stay")
    arr = TaskReward(violation="penalty", penalty=-5).arrays(product)
    assert product.violating.any()
    # violating states are penalised but do not end the episode
    assert not np.any(arr.terminal & product.violating & ~product.accepting)
    assert np.all(arr.enter[product.violating & ~product.accepting] == -5)
    h = ActorCritic(product, TaskReward(violation="penalty", penalty=-5),
                    critic_init=thesis_critic(product, 0.95), horizon=50, seed=0).train(
        20, progress=False)
    # an episode that crossed an obstacle is not a success even if it reached r3 later
    assert np.all(h.success_rate <= 1.0 - h.violation_rate + 1e-12)
