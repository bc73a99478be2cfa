"""Tests of GridWorld: slip probabilities by hand, ASCII parsing, gymnasium env, drawing."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlrl.envs import (CHAPTER4_MAP, CHAPTER4_TASK, GridWorld, GridWorldEnv, chapter4_world,
                        plot_gridworld, render_rgb)
from ltlrl.product import LabelledMDP


def test_coordinates_and_state_index():
    g = GridWorld(4, 3, labels={(3, 2): {"goal"}}, start=(0, 0), slip=0.0)
    assert g.state(0, 0) == 0 and g.state(3, 0) == 3 and g.state(0, 1) == 4
    assert g.position(11) == (3, 2)
    assert all(g.position(g.state(x, y)) == (x, y) for x in range(4) for y in range(3))
    assert g.labels[11] == {"goal"} and g.cells("goal") == [(3, 2)]
    with pytest.raises(ValueError, match=r"inside the 4x3 grid .* got \(4, 0\)"):
        g.state(4, 0)
    with pytest.raises(ValueError, match=r"state in \[0, 12\), got 12"):
        g.position(12)


def test_deterministic_moves_and_edges():
    g = GridWorld(3, 3, labels={}, start=(1, 1), slip=0.0)
    P = g.to_mdp().to_dense()
    c = g.state(1, 1)
    # 0 right, 1 up, 2 left, 3 down (y counted upwards)
    assert [int(np.argmax(P[c, a])) for a in range(4)] == [g.state(2, 1), g.state(1, 2),
                                                            g.state(0, 1), g.state(1, 0)]
    corner = g.state(0, 0)
    assert P[corner, 2, corner] == 1.0 and P[corner, 3, corner] == 1.0  # off-grid stays
    assert np.count_nonzero(P) == 9 * 4  # slip 0: no zero entries stored


def test_slip_probabilities_by_hand():
    slip = 0.2
    g = GridWorld(3, 2, labels={}, start=(0, 0), slip=slip)
    m = g.to_mdp()
    P = m.to_dense()
    q = slip / 4
    s = g.state(1, 0)  # bottom middle: down is off-grid
    # action right: intended (1-slip) + slips right/up/left/down
    expect = np.zeros(6)
    expect[g.state(2, 0)] = 1 - slip + q
    expect[g.state(1, 1)] = q
    expect[g.state(0, 0)] = q
    expect[s] = q  # slip down off the grid stays
    np.testing.assert_allclose(P[s, 0], expect)
    # action down from there: intended move is off-grid -> stays with 1 - slip + q
    expect = np.zeros(6)
    expect[s] = 1 - slip + q
    expect[g.state(2, 0)] = q
    expect[g.state(1, 1)] = q
    expect[g.state(0, 0)] = q
    np.testing.assert_allclose(P[s, 3], expect)
    # top-left corner, action up: stays via up and left (both off-grid)
    tl = g.state(0, 1)
    np.testing.assert_allclose(P[tl, 1, tl], 1 - slip + 2 * q)
    np.testing.assert_allclose(P[tl, 1, g.state(1, 1)], q)
    np.testing.assert_allclose(P[tl, 1, g.state(0, 0)], q)
    np.testing.assert_allclose(P.sum(axis=2), 1.0)
    np.testing.assert_array_equal(m.positions[s], [1.0, 0.0])
    assert m.action_names == ("right", "up", "left", "down")


def test_walls_block_moves():
    g = GridWorld.from_ascii("S.X\n...", legend={"X": "wall"}, slip=0.0)
    P = g.to_mdp().to_dense()
    mid = g.state(1, 1)
    assert P[mid, 0, mid] == 1.0  # moving right into the wall stays
    assert g.walls[g.state(2, 1)]


def test_from_ascii_default_legend():
    text = """
S.#
1a.
..3
"""
    g = GridWorld.from_ascii(text, slip=0.1)
    assert (g.width, g.height) == (3, 3)
    assert g.position(g.start) == (0, 2)  # first line is the top row
    assert g.labels[g.state(2, 2)] == {"o"}
    assert g.labels[g.state(0, 1)] == {"r1"}
    assert g.labels[g.state(1, 1)] == {"a"}
    assert g.labels[g.state(2, 0)] == {"r3"}
    assert g.labels[g.state(0, 0)] == frozenset() and g.labels[g.start] == frozenset()
    assert g.to_ascii() == "S.#\n1a.\n..3"
    assert g.slip == 0.1


def test_from_ascii_custom_legend():
    g = GridWorld.from_ascii("S~\n*.", legend={"~": {"water", "o"}, "*": "start", "S": "free"})
    assert g.position(g.start) == (0, 0)
    assert g.labels[g.state(1, 1)] == {"water", "o"}


@pytest.mark.parametrize("text, message", [
    ("S.\n..\n...", r"2 characters .* got 3 on line 3"),
    ("S.\n.!", r"Unknown map character '!' at line 2, column 2"),
    ("..\n..", "exactly one start cell, got 0"),
    ("S.\n.S", r"exactly one start cell, got 2 \(line 1, column 1, line 2, column 2\)"),
    ("", "non-empty map"),
    ("S.\nQ.", r"'Q' at line 2, column 1"),
])
def test_from_ascii_errors(text, message):
    with pytest.raises(ValueError, match=message):
        GridWorld.from_ascii(text)


def test_constructor_errors():
    with pytest.raises(ValueError, match=r"slip in \[0, 1\], got 1.5"):
        GridWorld(2, 2, labels={}, start=(0, 0), slip=1.5)
    with pytest.raises(ValueError, match=r"start cell inside the 2x2 grid"):
        GridWorld(2, 2, labels={}, start=(2, 0))
    with pytest.raises(ValueError, match=r"label of cell \(1, 1\), got the string 'a'"):
        GridWorld(2, 2, labels={(1, 1): "a"}, start=(0, 0))
    with pytest.raises(ValueError, match="labels for 4 states"):
        GridWorld(2, 2, labels=[[]] * 3, start=(0, 0))
    with pytest.raises(ValueError, match="legend"):
        GridWorld.from_ascii("S", legend={"x": "nonsense"})


def test_chapter4_world_layout():
    g = chapter4_world()
    assert (g.width, g.height) == (15, 10)
    assert g.position(g.start) == (0, 9)  # top-left
    assert g.atoms == {"r1", "r2", "r3", "o"}
    for atom in ("r1", "r2", "r3", "o"):
        assert g.cells(atom)
    assert GridWorld.from_ascii(CHAPTER4_MAP).to_ascii() == CHAPTER4_MAP.strip()
    assert CHAPTER4_TASK == "(F(r1 & F r3) | F(r2 & F r3)) & G !o"
    # the obstacle wall below the start separates it from r1 / r2: every path from the
    # start to r1 or r2 that avoids o goes through the gap x = 6..9 on row y = 7
    free = ~g.to_mdp().holds("o")
    assert not free[[g.state(x, 7) for x in range(6)]].any()
    assert free[[g.state(x, 7) for x in range(6, 10)]].all()


def test_chapter4_task_has_high_probability_by_hand():
    """Maximal probability of (F(r1 & F r3) | F(r2 & F r3)) & G !o over the episode, by value
    iteration on the two phases (before / after visiting r1 or r2) of the task; checked
    against max_satisfaction in tests/experiments/test_planning.py."""
    m = chapter4_world(slip=0.1).to_mdp()
    o, r12, r3 = m.holds("o"), m.holds("r1") | m.holds("r2"), m.holds("r3")
    T, S = m.transitions, m.n_states
    v0, v1 = np.zeros(S), np.zeros(S)
    for _ in range(3000):  # contraction: values converge geometrically on this grid
        w1 = np.where(o, 0.0, np.where(r3, 1.0, v1))
        w0 = np.where(o, 0.0, np.where(r12, w1, v0))
        v1, v0 = (T @ w1).reshape(S, 4).max(1), (T @ w0).reshape(S, 4).max(1)
    assert 0.9 < v0[m.initial] < 1.0


def test_env_dynamics_match_mdp():
    env = GridWorldEnv("S..\n...\n..1", slip=0.3)
    m = env.to_mdp()
    P = m.to_dense()
    obs, info = env.reset(seed=3)
    assert obs == m.initial and info["label"] == frozenset()
    counts = np.zeros(m.n_states)
    n = 4000
    for _ in range(n):
        env.reset()
        obs, r, term, trunc, info = env.step(0)
        counts[obs] += 1
        assert (r, term, trunc) == (0.0, False, False)
    # 4000 samples: standard error of each frequency < 0.008
    np.testing.assert_allclose(counts / n, P[m.initial, 0], atol=0.035)


def test_env_seeded_reproducible():
    def run(seed):
        env = GridWorldEnv(slip=0.5)
        env.reset(seed=seed)
        return [env.step(i % 4)[0] for i in range(50)]
    assert run(7) == run(7)
    assert run(7) != run(8)


def test_env_model_roundtrip_through_from_gymnasium():
    env = GridWorldEnv(CHAPTER4_MAP)
    m1 = env.to_mdp()
    m2 = LabelledMDP.from_gymnasium(env, env.label)
    assert (m1.transitions != m2.transitions).nnz == 0 and m1.labels == m2.labels
    assert m2.initial == m1.initial


def test_registered_env_passes_check_env():
    env = gym.make("ltlrl/GridWorld-v0", map="S.\n.1", render_mode="rgb_array")
    assert env.spec.max_episode_steps == 200
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    img = env.unwrapped.render()
    assert img.shape == (32, 32, 3) and img.dtype == np.uint8


def test_render_rgb_places_agent_in_the_right_cell():
    g = GridWorld.from_ascii("S..\n...", slip=0.0)
    img = render_rgb(g, agent=g.state(2, 0), cell=10)
    assert img.shape == (20, 30, 3)
    assert tuple(img[15, 25]) == (0xF0, 0x80, 0x80)  # bottom-right cell centre
    assert tuple(img[5, 5]) == (255, 255, 255)


def test_plot_writes_png(tmp_path):
    g = chapter4_world()
    values = np.linspace(0, 1, g.n_states)
    policy = np.arange(g.n_states) % 4
    policy[0] = -1
    out = tmp_path / "map.png"
    plot_gridworld(g, values=values, policy=policy, path=out, title="t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match=r"values of shape \(150,\)"):
        plot_gridworld(g, values=np.zeros(3))
    with pytest.raises(ValueError, match="policy of shape"):
        plot_gridworld(g, policy=np.zeros((150, 3)))


def _reference_model(width, height, slip, walls):
    """Slip semantics written out cell by cell (a straightforward loop, for comparison)."""
    S = width * height
    P = np.zeros((S, 4, S))
    moves = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    for y in range(height):
        for x in range(width):
            s = y * width + x
            for a in range(4):
                for d, (dx, dy) in enumerate(moves):
                    p = slip / 4 + (1 - slip if d == a else 0.0)
                    nx, ny = x + dx, y + dy
                    if 0 <= nx < width and 0 <= ny < height and (nx, ny) not in walls:
                        P[s, a, ny * width + nx] += p
                    else:
                        P[s, a, s] += p
    return P


@settings(max_examples=40, deadline=None)
@given(width=st.integers(1, 6), height=st.integers(1, 6), slip=st.floats(0.0, 1.0),
       data=st.data())
def test_to_mdp_matches_cell_by_cell_reference(width, height, slip, data):
    cells = [(x, y) for x in range(width) for y in range(height)]
    start = data.draw(st.sampled_from(cells))
    walls = set(data.draw(st.lists(st.sampled_from(cells), max_size=3))) - {start}
    g = GridWorld(width, height, labels={}, start=start, slip=slip, walls=walls)
    np.testing.assert_allclose(g.to_mdp().to_dense(), _reference_model(width, height, slip, walls),
                               atol=1e-12)
