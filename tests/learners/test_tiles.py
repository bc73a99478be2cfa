"""Tile coding features (:class:`ltlrl.learners.tiles.TileCoding`) and ``learn_env(features=
"tiles")``."""

from __future__ import annotations

import numpy as np
import pytest

from ltlrl.learners import TileCoding


def test_each_observation_activates_exactly_n_tilings_tiles():
    f = TileCoding([0, 0], [15, 10], (15, 10), n_tilings=8, seed=0)
    # 8 tilings of (15 + 1) x (10 + 1) tiles
    assert f.n_features == 8 * 16 * 11
    x = np.random.default_rng(1).uniform([0, 0], [15, 10], size=(200, 2))
    x = np.vstack([x, [[0, 0], [15, 10], [0, 10], [15, 0]]])  # the corners too
    feats = f(x)
    assert feats.shape == (204, f.n_features)
    np.testing.assert_array_equal((feats > 0).sum(axis=1), 8)
    np.testing.assert_allclose(feats.sum(axis=1), 1.0)  # normalised: 8 x 1/8
    idx = f.active(x)
    # one tile per tiling: tiling k's index lies in its own block [k T, (k + 1) T)
    T = 16 * 11
    np.testing.assert_array_equal(idx // T, np.tile(np.arange(8), (204, 1)))
    assert TileCoding([0], [1], 4, n_tilings=3, normalise=False)(np.array([[0.5]])).sum() == 3


def test_tile_indices_by_hand():
    """1-D, 2 tiles of width 0.5 over [0, 1], 2 tilings with offsets 0 and 0.25 (random
    fraction removed): x = 0.3 is in tile 0 of tiling 0 and tile 1 of tiling 1."""
    f = TileCoding([0.0], [1.0], 2, n_tilings=2, seed=0)
    f.offsets = np.array([[0.0], [0.25]])
    np.testing.assert_array_equal(f.active([[0.3]]), [[0, 3 + 1]])  # T = 3 tiles per tiling
    np.testing.assert_array_equal(f.active([[0.2]]), [[0, 3 + 0]])
    np.testing.assert_array_equal(f.active([[1.0]]), [[2, 3 + 2]])


def test_nearby_observations_share_tiles_far_ones_do_not():
    f = TileCoding([0, 0], [10, 10], 10, n_tilings=8, seed=3)
    a = np.array([[4.3, 6.1]])
    shared = lambda b: len(set(f.active(a)[0]) & set(f.active(np.array([b]))[0]))  # noqa: E731
    assert shared([4.3, 6.1]) == 8
    assert shared([4.31, 6.11]) >= 6  # 0.01 of a tile width apart: almost all tiles
    near = shared([4.6, 6.1])
    assert 0 < near < 8  # 0.3 tile widths apart: some tilings separate them
    assert shared([5.4, 6.1]) == 0  # more than one tile width apart along x: none
    # the nearer, the more shared tiles (on average over random pairs)
    rng = np.random.default_rng(0)
    x = rng.uniform(1, 9, size=(300, 2))
    counts = []
    for eps in (0.05, 0.3, 0.7):
        y = x + eps * np.array([1.0, 0.0])
        counts.append(np.mean([len(set(p) & set(q)) for p, q in zip(f.active(x), f.active(y))]))
    assert counts[0] > counts[1] > counts[2]
    # uniform offsets: on one axis the shared fraction is 1 - eps / width (here 0.95, 0.7, 0.3)
    np.testing.assert_allclose(np.array(counts) / 8, [0.95, 0.7, 0.3], atol=0.08)


def test_seeded_offsets():
    a = TileCoding([0, 0], [1, 1], 4, seed=1)
    b = TileCoding([0, 0], [1, 1], 4, seed=1)
    c = TileCoding([0, 0], [1, 1], 4, seed=2)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    assert not np.array_equal(a.offsets, c.offsets)
    r = TileCoding([0, 0], [1, 1], 4, seed=1, offsets="random")
    assert ((r.offsets >= 0) & (r.offsets < r.width)).all()
    assert ((a.offsets >= 0) & (a.offsets < a.width)).all()


def test_hashed_tiles():
    f = TileCoding([0, 0, 0], [1, 1, 1], 6, n_tilings=4, size=97, seed=0)
    assert f.n_features == 97
    x = np.random.default_rng(0).random((50, 3))
    idx = f.active(x)
    assert idx.shape == (50, 4) and idx.min() >= 0 and idx.max() < 97
    np.testing.assert_allclose(f(x).sum(axis=1), 1.0)
    np.testing.assert_array_equal(f.active(x), idx)  # a fixed hash
    # same grid cells in every tiling -> same hashed indices
    np.testing.assert_array_equal(f.active(x[:1]), f.active(x[:1] + 1e-12))


def test_out_of_space_observation_is_named():
    f = TileCoding([0, 0], [15, 10], 8)
    with pytest.raises(ValueError, match=r"Expected observations in the box \[\[0.0, 0.0\], "
                                         r"\[15.0, 10.0\]\] of the tile coding, got \[16.0, 2.0\]"):
        f(np.array([[1.0, 1.0], [16.0, 2.0]]))
    with pytest.raises(ValueError, match=r"got \[nan, 2.0\]"):
        f.active(np.array([[np.nan, 2.0]]))
    with pytest.raises(ValueError, match=r"shape \(N, 2\), got \(4, 3\)"):
        f(np.zeros((4, 3)))


@pytest.mark.parametrize("kw, match", [
    (dict(low=[0, 0], high=[0, 1]), "high > low"),
    (dict(low=[0], high=[np.inf]), "finite low and high"),
    (dict(low=[0, 0], high=[1, 1], tiles=0), "at least 1 tile"),
    (dict(low=[0, 0], high=[1, 1], tiles=(2, 2, 2)), "an int or 2 ints"),
    (dict(low=[0, 0], high=[1, 1], n_tilings=0), "n_tilings >= 1"),
    (dict(low=[0, 0], high=[1, 1], offsets="grid"), "offsets in"),
    (dict(low=[0, 0], high=[1, 1], size=0), "size None or a positive int"),
])
def test_bad_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        TileCoding(**kw)


def test_learn_env_with_tiles_learns_a_continuous_corridor():
    """A 1-D continuous corridor [0, 10], goal x >= 9 (actions -1 / +1, noise 0.1): the
    linear actor-critic on tiles, shaped by the distance to the goal, learns to go right."""
    import gymnasium as gym
    from gymnasium import spaces

    from ltlrl.learners import evaluate_env, learn_env
    from ltlrl.product import ProductEnv
    from ltlrl.shaping import DistancePotential

    class Corridor(gym.Env):
        observation_space = spaces.Box(0.0, 10.0, shape=(1,), dtype=np.float64)
        action_space = spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.x = np.array([1.0])
            return self.x.copy(), {}

        def step(self, a):
            self.x = np.clip(self.x + (1.0 if a == 1 else -1.0)
                             + 0.1 * self.np_random.standard_normal(1), 0.0, 10.0)
            return self.x.copy(), 0.0, False, False, {}

    def make():
        return ProductEnv(gym.wrappers.TimeLimit(Corridor(), 30), "F g",
                          lambda o: {"g"} if o[0] >= 9 else set())

    phi = DistancePotential(make().automaton, lambda o, a: max(0.0, 9.0 - float(o[0])),
                            gamma=0.99)
    res = learn_env(make, episodes=200, potential=phi, features="tiles", seed=0)
    assert evaluate_env(make(), res.policy, episodes=20) == 1.0
    # with tiles the weights have one row per tile of 8 tilings of 9 tiles (8 + 1 shifted)
    assert res.history.extra["w"].shape == (2, 8 * 9)
    with pytest.raises(ValueError, match="Expected features among"):
        learn_env(make, episodes=1, features="fourier")


def test_sparse_tile_path_equals_the_dense_computation():
    """learn_env computes a TileCoding model on its active indices; the same features given
    as a plain dense callable give the same run (weights equal to round-off)."""
    import gymnasium as gym

    import ltlrl.envs  # noqa: F401
    from ltlrl.envs import CHAPTER4_TASK, PointRobotEnv
    from ltlrl.learners import learn_env
    from ltlrl.product import ProductEnv
    from ltlrl.shaping import DistancePotential

    def make():
        return ProductEnv(gym.make("ltlrl/PointRobot-v0"), CHAPTER4_TASK)

    phi = DistancePotential(make().automaton, PointRobotEnv().distance, gamma=0.99,
                            batched=True)
    tc = TileCoding([0, 0], [15, 10], (15, 10), n_tilings=8, seed=0)
    kw = dict(episodes=10**9, max_steps=3000, potential=phi, alpha=1.0, beta=1.0, seed=3)
    sparse = learn_env(make, features=tc, **kw)
    dense = learn_env(make, features=lambda x: tc(x), **kw)
    np.testing.assert_allclose(sparse.history.extra["w"], dense.history.extra["w"],
                               atol=1e-9)
    np.testing.assert_allclose(sparse.history.extra["theta"], dense.history.extra["theta"],
                               atol=1e-9)
    assert np.abs(sparse.history.extra["w"]).max() > 0.01  # it did learn something
    obs = (np.array([3.2, 4.4]), 0)
    np.testing.assert_allclose(sparse.policy.probabilities(obs),
                               dense.policy.probabilities(obs), atol=1e-9)
