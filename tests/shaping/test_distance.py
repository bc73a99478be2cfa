"""DistancePotential / DistanceShapingWrapper: Eq. 4.33 from a user distance, checked against
critic_init (the grid version) and hand-derived values; bad distances raise clear errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from ltlrl.envs import GridWorld
from ltlrl.ltl import translate
from ltlrl.product import ProductEnv
from ltlrl.product.compose import compose
from ltlrl.shaping import DistancePotential, DistanceShapingWrapper, critic_init

G = 0.5
SPEC = "F(r1 & F r3) & G !o"
LABELS = {(3, 2): {"r1"}, (0, 0): {"r3"}, (2, 2): {"o"}, (2, 1): {"o"}}
CH4 = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"


def grid():
    return GridWorld(4, 3, labels=LABELS, start=(0, 2), slip=0.1)


def manhattan_to(cells_of):
    def distance(xy, atom):
        x, y = xy
        return min(abs(x - a) + abs(y - b) for a, b in cells_of[atom])
    return distance


CELLS = {"r1": [(3, 2)], "r3": [(0, 0)], "o": [(2, 2), (2, 1)]}


def test_matches_critic_init_thesis_manhattan_on_every_product_state():
    g = grid()
    aut = translate(SPEC, semantics="finite")
    p = compose(g.to_mdp(), aut)
    ref = critic_init(p, gamma=G, method="thesis", distance="manhattan")
    phi = DistancePotential(aut, manhattan_to(CELLS), gamma=G)
    mdp = g.to_mdp()
    pos = np.asarray(mdp.positions)
    checked = 0
    for i in range(p.n_states):
        s, q = int(p.mdp_state[i]), int(p.automaton_state[i])
        if p.rejecting[i]:
            continue
        assert phi(tuple(pos[s]), q) == pytest.approx(ref[i]), (s, q)
        checked += 1
    assert checked >= 20


def test_hand_values_thesis_and_staged():
    # 4 x 4 Manhattan world of the chapter-4 task: r1 (0,3), r2 (3,0), r3 (3,3), o (1,1)
    cells = {"r1": [(0, 3)], "r2": [(3, 0)], "r3": [(3, 3)], "o": [(1, 1)]}
    d = manhattan_to(cells)
    aut = translate(CH4, semantics="finite")
    q0 = aut.step(aut.initial, set())
    q1 = aut.step(q0, {"r1"})
    acc = aut.step(q1, {"r3"})
    rej = aut.step(q0, {"o"})
    th = DistancePotential(aut, d, gamma=0.9)
    assert th((0, 0), q0) == pytest.approx(0.9 ** 3)       # nearest of r1, r2: 3 moves
    assert th((0, 2), q0) == pytest.approx(0.9 ** 1)
    assert th((0, 0), q1) == pytest.approx(0.9 ** 6)       # Task 2: r3 at 6 moves
    assert th((0, 3), q1) == pytest.approx(0.9 ** 3)       # the drop at progress
    assert th((0, 0), acc) == 1.0 and th((0, 0), rej) == 0.0
    st = DistancePotential(aut, d, gamma=0.9, method="staged")
    assert st.stages == 2.0
    assert st((0, 0), q0) == pytest.approx(0.9 ** 3 / 2)
    assert st((0, 3), q0) == pytest.approx(0.5)
    assert st((0, 3), q1) == pytest.approx((1 + 0.9 ** 3) / 2)   # never drops at progress
    assert st((0, 0), acc) == 1.0
    # unit: a step of length 0.5 doubles the number of steps
    half = DistancePotential(aut, d, gamma=0.9, unit=0.5)
    assert half((0, 0), q0) == pytest.approx(0.9 ** 6)
    # the pair form and the batch form agree with the scalar one
    obs = [(0, 0), (0, 3), (2, 2), (3, 3)]
    qs = np.array([q0, q1, q0, acc])
    np.testing.assert_allclose(th.values(obs, qs), [th(o, int(q)) for o, q in zip(obs, qs)])
    assert th(((0, 0), q0)) == th((0, 0), q0)


def test_batched_distance():
    aut = translate(CH4, semantics="finite")
    centre = {"r1": np.array([0.0, 3.0]), "r2": np.array([3.0, 0.0]),
              "r3": np.array([3.0, 3.0]), "o": np.array([1.0, 1.0])}

    def d(xy, atom):
        return np.linalg.norm(np.asarray(xy, float) - centre[atom], axis=-1)

    a = DistancePotential(aut, d, gamma=0.9, batched=True)
    b = DistancePotential(aut, lambda o, at: float(d(o, at)), gamma=0.9)
    pts = np.array([[0.0, 0.0], [0.0, 2.5], [3.0, 0.5]])
    q0 = aut.step(aut.initial, set())
    np.testing.assert_allclose(a.values(pts, np.full(3, q0)),
                               [b(p, q0) for p in pts])
    assert a(pts[1], q0) == pytest.approx(b(pts[1], q0))
    np.testing.assert_allclose(a.values(pts, np.full(3, q0)), 0.9 ** np.array([3.0, 0.5, 0.5]))


@pytest.mark.parametrize("bad, match", [(float("nan"), "nan"), (-1.0, "-1.0"),
                                        ("far", "str"), (None, "NoneType")])
def test_bad_distance_named(bad, match):
    aut = translate(CH4, semantics="finite")
    phi = DistancePotential(aut, lambda o, a: bad if a == "r2" else 1.0, gamma=0.9)
    with pytest.raises(ValueError, match=r"distance\(obs, 'r2'\)") as e:
        phi((0, 0), aut.step(aut.initial, set()))
    assert match in str(e.value) and "(0, 0)" in str(e.value)


def test_bad_arguments():
    aut = translate(CH4, semantics="finite")
    with pytest.raises(ValueError, match="gamma"):
        DistancePotential(aut, lambda o, a: 0.0, gamma=1.5)
    with pytest.raises(ValueError, match="method"):
        DistancePotential(aut, lambda o, a: 0.0, gamma=0.9, method="nope")
    with pytest.raises(ValueError, match="callable"):
        DistancePotential(aut, 3.0, gamma=0.9)
    with pytest.raises(ValueError, match="unit"):
        DistancePotential(aut, lambda o, a: 0.0, gamma=0.9, unit=0)
    phi = DistancePotential(aut, lambda o, a: 0.0, gamma=0.9)
    with pytest.raises(ValueError, match="automaton state"):
        phi((0, 0), 99)
    with pytest.raises(ValueError, match="ProductEnv"):
        DistanceShapingWrapper(gym.make("FrozenLake-v1"), lambda o, a: 0.0, gamma=0.9)


def frozenlake_product():
    env = gym.make("FrozenLake-v1", is_slippery=False, max_episode_steps=50)
    desc = env.unwrapped.desc.astype(str).ravel()

    def labeller(obs):
        return {"goal"} if desc[obs] == "G" else ({"hole"} if desc[obs] == "H" else set())

    def distance(obs, atom):
        r, c = divmod(int(obs), 4)
        cells = [divmod(i, 4) for i, ch in enumerate(desc) if ch == ("G" if atom == "goal"
                                                                    else "H")]
        return min(abs(r - a) + abs(c - b) for a, b in cells)

    return ProductEnv(env, "F goal & G !hole", labeller), distance


def test_wrapper_shaped_rewards_telescope():
    penv, distance = frozenlake_product()
    env = DistanceShapingWrapper(penv, distance, gamma=0.9)
    obs, _ = env.reset(seed=0)
    q = obs[1]
    assert env.phi(obs) == pytest.approx(0.9 ** 6)  # start (0,0) to G (3,3)
    # right, right, down, down, down, right: the shortest safe path on the 4x4 map
    total, disc, phi0 = 0.0, 1.0, env.phi(obs)
    for t, a in enumerate([2, 2, 1, 1, 1, 2]):
        obs, r, term, trunc, info = env.step(a)
        assert info["unshaped_reward"] == (1.0 if t == 5 else 0.0)
        if t == 0:
            assert r == pytest.approx(0.9 * 0.9 ** 5 - 0.9 ** 6)  # = 0 here: on the path
        total += disc * r
        disc *= 0.9
    assert term
    # sum_t gamma^t r~_t = sum_t gamma^t r_t - Phi(s_0) (Phi = 0 after the terminal step)
    assert total == pytest.approx(0.9 ** 5 * 1.0 - phi0)
    assert q == penv.automaton.step(penv.automaton.initial, set())
