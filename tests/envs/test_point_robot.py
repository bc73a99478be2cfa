"""The continuous chapter-4 point robot: geometry, labels, distance, noise, discretisation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ltlrl.envs  # noqa: F401  (registers ltlrl/PointRobot-v0)
from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv, chapter4_world, discretise
from ltlrl.product import ProductEnv, max_satisfaction


def test_layout_matches_the_grid_map():
    env = PointRobotEnv()
    assert (env.width, env.height) == (15, 10) and env.start == (0.5, 9.5)
    grid = chapter4_world()
    # the same y-up cells as the GridWorld of the map: every cell's label agrees
    for x in range(15):
        for y in range(10):
            assert env.label(np.array([x + 0.5, y + 0.5])) == grid.labels[grid.state(x, y)]
    assert env.label(np.array([1.5, 5.5])) == {"r1"}      # map row 4, column 1
    assert env.label(np.array([13.5, 0.5])) == {"r3"}
    assert env.label(np.array([0.5, 7.2])) == {"o"}       # the wall below the start
    assert env.label(np.array([7.0, 7.5])) == frozenset()  # the gap in that wall


def test_distance_by_hand():
    env = PointRobotEnv()
    # r3 occupies x in [13, 15], y in [0, 2]
    assert env.distance(np.array([14.0, 1.0]), "r3") == 0.0
    assert env.distance(np.array([10.0, 1.0]), "r3") == pytest.approx(3.0)
    assert env.distance(np.array([10.0, 6.0]), "r3") == pytest.approx(5.0)  # corner (13, 2)
    batch = env.distance(np.array([[14.0, 1.0], [10.0, 1.0], [10.0, 6.0]]), "r3")
    np.testing.assert_allclose(batch, [0.0, 3.0, 5.0])
    with pytest.raises(ValueError, match="atom among"):
        env.distance(np.array([0.0, 0.0]), "r9")


def test_dynamics_noise_and_clipping():
    env = PointRobotEnv(noise=0.0)
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(0)
    np.testing.assert_allclose(obs, [1.5, 9.5])
    obs, *_ = env.step(1)  # up: clipped at the top border
    np.testing.assert_allclose(obs, [1.5, 10.0])
    noisy = PointRobotEnv(noise=0.5)
    noisy.reset(seed=1)
    moves = np.array([noisy.step(0)[0] - noisy.reset()[0] for _ in range(400)])
    assert abs(moves[:, 0].mean() - 1.0) < 0.1 and abs(moves[:, 1].std() - 0.5) < 0.1
    with pytest.raises(ValueError, match=r"Discrete\(4\)"):
        env.step(7)
    with pytest.raises(ValueError, match="speed"):
        PointRobotEnv(speed=0)
    with pytest.raises(ValueError, match=r"position in \[0, 15\]"):
        env.label(np.array([20.0, 1.0]))


def test_discretisation_rows_and_pmax():
    env = PointRobotEnv(noise=0.0)
    mdp = discretise(env)
    assert mdp.n_states == 150 and mdp.n_actions == 4
    T = mdp.transitions.toarray()
    np.testing.assert_allclose(T.sum(axis=1), 1.0)
    # noiseless: from cell (0, 9) "right" lands in cell (1, 9)
    assert T[(0 * 10 + 9) * 4 + 0, 1 * 10 + 9] == 1.0
    # the noiseless task is solvable: Pmax = 1 (and within 200 steps)
    assert max_satisfaction(mdp, CHAPTER4_TASK, semantics="finite",
                            horizon=200).probability == pytest.approx(1.0)
    noisy = discretise(PointRobotEnv(noise=0.3))
    row = noisy.transitions[(5 * 10 + 5) * 4 + 0].toarray().ravel()
    # per axis N(6.5, 0.3^2) over the unit cells: P(cell 6) = Phi(0.5/0.3) - Phi(-0.5/0.3)
    from scipy.stats import norm
    p6 = norm.cdf(0.5 / 0.3) - norm.cdf(-0.5 / 0.3)
    assert row[6 * 10 + 5] == pytest.approx(p6 * p6, rel=1e-6)


def test_registered_and_wrapped_by_productenv():
    env = ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK)
    (obs, q), info = env.reset(seed=0)
    assert obs.shape == (2,) and info["label"] == frozenset()
    env.step(3)  # down: (0.5, 8.5), free
    (obs, q2), r, term, trunc, info = env.step(3)  # down again: into the wall y in [7, 8]
    assert info["label"] == {"o"} and term and info["violation"]
    from gymnasium.utils.env_checker import check_env
    check_env(gym.make("ltlrl/PointRobot-v0").unwrapped)


def test_flattened_shaped_env_passes_check_env():
    # the form an SB3 user trains on: the (obs, q) pair flattened, shaping inside
    import warnings

    from gymnasium.utils.env_checker import check_env
    from gymnasium.wrappers import FlattenObservation

    from ltlrl.shaping import DistanceShapingWrapper

    robot = PointRobotEnv()
    env = FlattenObservation(DistanceShapingWrapper(
        ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK), robot.distance, gamma=0.99))
    assert env.observation_space.shape == (2 + 4,)  # position + one-hot of 4 automaton states
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, [0.5, 9.5, 1.0, 0.0, 0.0, 0.0])  # q0 one-hot
    obs, r, *_ = env.step(0)  # right; task reward 0, so r = gamma Phi(s') - Phi(s)
    inner = env.env
    want = 0.99 * inner.phi(obs[:2], 0) - inner.phi(np.array([0.5, 9.5]), 0)
    assert r == pytest.approx(want)
