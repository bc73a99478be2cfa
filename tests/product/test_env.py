"""Tests of ProductEnv: gymnasium API (check_env), automaton bookkeeping, rewards by hand,
agreement with the exact product MDP."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from ltlrl.envs import CHAPTER4_TASK, GridWorld, GridWorldEnv, chapter4_world
from ltlrl.ltl import translate
from ltlrl.product import ProductEnv, max_satisfaction

UNWRAPPED_WARNING = ".*is different from the unwrapped version.*"


def _check_env_strict(env, **kwargs):
    """check_env with every warning an error except the documented `unwrapped` one."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=UNWRAPPED_WARNING)
        check_env(env, **kwargs)


def _frozenlake_labeller(env):
    desc = env.unwrapped.desc.ravel()
    return lambda s: {"goal"} if desc[s] == b"G" else ({"hole"} if desc[s] == b"H" else set())


def test_check_env_frozenlake():
    base = gym.make("FrozenLake-v1")
    env = ProductEnv(base, "F goal & G !hole", _frozenlake_labeller(base))
    assert isinstance(env.observation_space, gym.spaces.Tuple)
    assert env.observation_space[1].n == env.automaton.n_states
    # FrozenLake declares the "human" render mode, which needs pygame (not a dependency of
    # ltlrl); the render check is therefore skipped here and run for the grid world below.
    _check_env_strict(env, skip_render_check=True)


def test_check_env_registered_gridworld():
    base = gym.make("ltlrl/GridWorld-v0", map="S.#\n..1")
    env = ProductEnv(base, "F r1 & G !o")  # labeller defaults to env.unwrapped.label
    _check_env_strict(env)
    env_pen = ProductEnv(gym.make("ltlrl/GridWorld-v0"), CHAPTER4_TASK, violation="penalty")
    _check_env_strict(env_pen)


def _corridor(slip=0.0):
    #   y=1: S # 1      start top-left, obstacle between start and r1 on the top row
    #   y=0: . . .
    return GridWorldEnv("S#1\n...", slip=slip)


def test_reward_and_termination_by_hand():
    env = ProductEnv(_corridor(), "F r1 & G !o")
    (s, q), info = env.reset(seed=0)
    aut = env.automaton
    assert q == aut.step(aut.initial, frozenset()) == env.q
    assert info["automaton_state"] == q and info["label"] == frozenset()
    # down, right, right, up: around the obstacle to r1
    for action in (3, 0, 0):
        (s, q), r, term, trunc, info = env.step(action)
        assert (r, term, trunc) == (0.0, False, False)
        assert not info["violation"]
    (s, q), r, term, trunc, info = env.step(1)
    assert env.unwrapped.grid.position(s) == (2, 1)
    assert r == 1.0 and term and not trunc
    assert info["accepting"] and info["label"] == {"r1"}
    assert env.accepting_states[q]


def test_violation_terminate_and_penalty_by_hand():
    env = ProductEnv(_corridor(), "F r1 & G !o", accept_reward=10.0)
    env.reset(seed=0)
    q0 = env.q
    (s, q), r, term, _, info = env.step(0)  # right into the obstacle
    assert info["label"] == {"o"} and info["violation"] and info["rejecting"]
    assert r == 0.0 and term and env.rejecting_states[q]

    env = ProductEnv(_corridor(), "F r1 & G !o", accept_reward=10.0, violation="penalty",
                     penalty=-5.0)
    env.reset(seed=0)
    (s, q), r, term, _, info = env.step(0)  # into the obstacle: penalised, automaton kept
    assert (r, term, q) == (-5.0, False, q0) and info["violation"]
    (s, q), r, term, _, info = env.step(0)  # through it to r1: accepted
    assert (r, term) == (10.0, True) and info["accepting"] and not info["violation"]


def test_initial_observation_is_read():
    # the start cell is labelled a: for "!a U b" the task is violated at reset already
    grid = GridWorld(2, 1, labels={(0, 0): {"a"}, (1, 0): {"b"}}, start=(0, 0), slip=0.0)
    env = ProductEnv(GridWorldEnv(grid=grid), "!a U b")
    (_, q), info = env.reset(seed=1)
    aut = env.automaton
    assert q == aut.step(aut.initial, {"a"}) and info["rejecting"]
    # and for "a & F b" the first label matters the other way round
    env = ProductEnv(GridWorldEnv(grid=grid), "a & F b")
    (_, q), info = env.reset(seed=1)
    assert not info["rejecting"]
    (_, q), r, term, _, info = env.step(0)
    assert (r, term) == (1.0, True)


def test_seeded_episodes_reproducible():
    def run(seed):
        env = ProductEnv(GridWorldEnv(slip=0.5), CHAPTER4_TASK, violation="penalty")
        env.reset(seed=seed)
        return [env.step(a % 4)[:3] for a in range(60)]
    assert run(3) == run(3)
    assert run(3) != run(4)


def test_optimal_policy_success_rate_matches_pmax():
    """Running the exact optimal product policy in ProductEnv succeeds at the rate Pmax (same
    product convention on both sides)."""
    grid = chapter4_world(slip=0.1)
    aut = translate(CHAPTER4_TASK, semantics="finite")
    sat = max_satisfaction(grid.to_mdp(), aut, semantics="finite")
    env = ProductEnv(GridWorldEnv(grid=grid), aut)
    prod = sat.product
    table = np.full((grid.n_states, env.automaton.n_states), -1)
    table[prod.mdp_state, prod.automaton_state] = sat.policy
    n, wins = 400, 0
    (s, q), _ = env.reset(seed=123)
    for _ in range(n):
        (s, q), _ = env.reset()
        for _ in range(500):
            (s, q), r, term, trunc, _ = env.step(int(table[s, q]))
            if term:
                wins += r > 0
                break
    # binomial standard deviation sqrt(p(1-p)/n) < 0.01 for p ~ 0.96
    assert abs(wins / n - sat.probability) < 0.04


def test_errors():
    base = gym.make("FrozenLake-v1")
    with pytest.raises(ValueError, match="labeller"):
        ProductEnv(base, "F goal")
    with pytest.raises(ValueError, match="semantics='finite' or 'infinite'"):
        ProductEnv(base, "F goal", lambda s: set(), semantics="lasso")
    with pytest.raises(ValueError, match="violation='terminate' or 'penalty'"):
        ProductEnv(base, "F goal", lambda s: set(), violation="ignore")
    env = ProductEnv(base, "F goal", lambda s: "goal")
    with pytest.raises(ValueError, match="got the string 'goal'"):
        env.reset(seed=0)


def test_accepts_an_automaton_and_exposes_it():
    aut = translate("G F r1", semantics="infinite")
    env = ProductEnv(_corridor(), aut)
    assert env.automaton is aut and env.semantics == "infinite"
    assert not env.accepting_states.any()  # G F r1 has no accepting sink: never rewarded


def test_infinite_semantics_rewards_accepting_sinks_only():
    # F r1 over infinite words: reaching r1 enters the accepting sink
    env = ProductEnv(GridWorldEnv("S.1", slip=0.0), "F r1", semantics="infinite")
    env.reset(seed=0)
    assert env.step(0)[1:3] == (0.0, False)
    _, r, term, _, info = env.step(0)
    assert (r, term) == (1.0, True) and info["accepting"]
    # G !o & F r1 over infinite words has no accepting sink (G !o must hold forever)
    env = ProductEnv(GridWorldEnv("S#1", slip=0.0), "F r1 & G !o", semantics="infinite")
    assert not env.accepting_states.any() and env.rejecting_states.any()


@pytest.mark.parametrize("violation, product_violation", [("terminate", "sink"),
                                                          ("penalty", "stay")])
def test_env_transitions_are_product_transitions(violation, product_violation):
    """Every step (s, q) -a-> (s', q') of ProductEnv is a positive-probability transition of
    compose(mdp, automaton, violation=...), the same convention on both sides."""
    from ltlrl.product import compose

    grid = chapter4_world(slip=0.4)
    aut = translate(CHAPTER4_TASK, semantics="finite")
    prod = compose(grid.to_mdp(), aut, violation=product_violation)
    env = ProductEnv(GridWorldEnv(grid=grid), aut, violation=violation)
    rng = np.random.default_rng(5)
    T, A = prod.transitions, prod.n_actions
    (s, q), info = env.reset(seed=5)
    i = prod.index(s, q)
    assert i == prod.initial
    steps = 0
    while steps < 1500:
        a = int(rng.integers(4))
        (s2, q2), r, term, _, info = env.step(a)
        j = prod.index(s2, q2, violated=info["violation"] and product_violation == "stay")
        assert j >= 0 and T[i * A + a, j] > 0
        assert bool(prod.violating[j]) == info["violation"]
        steps += 1
        if term:
            (s, q), _ = env.reset()
            i = prod.index(s, q)
        else:
            i = j
