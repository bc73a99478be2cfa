"""critic_init (Eq. 4.33 and the product-graph variant) against values derived by hand on a
4 x 3 grid.

    y=2   S  .  o  1        S start (0, 2); o obstacles (2, 2), (2, 1)
    y=1   .  .  o  .        1 = r1 at (3, 2); 3 = r3 at (0, 0)
    y=0   3  .  .  .

Task ``F(r1 & F r3) & G !o`` (finite semantics), gamma = 1/2. Hand-derived distances:

- Task 1 (reach r1 & !o), Manhattan: ``|3 - x| + |2 - y|``; shortest path never entering an
  obstacle: the way round goes down column x = 1, along y = 0 and up column x = 3, e.g. 7 moves
  from the start.
- Task 2 (reach r3 & !o), Manhattan: ``x + y``; shortest path: 5 from r1 (back round).
- Product: from (s, q0) the shortest path through r1 to r3, ``sp1(s) + 5``.
"""

from __future__ import annotations


import numpy as np
import pytest

from ltlrl.envs import GridWorld  # noqa: E402
from ltlrl.ltl import translate  # noqa: E402
from ltlrl.product.compose import compose  # noqa: E402
from ltlrl.shaping import critic_init, decompose  # noqa: E402

G = 0.5
SPEC = "F(r1 & F r3) & G !o"
OBST = [(2, 2), (2, 1)]

# hand-derived shortest-path distances (never entering an obstacle) to r1 and to r3
SP_R1 = {(0, 2): 7, (1, 2): 6, (0, 1): 6, (1, 1): 5, (0, 0): 5, (1, 0): 4, (2, 0): 3,
         (3, 0): 2, (3, 1): 1, (2, 1): 2, (2, 2): 1}
SP_R3 = {(0, 2): 2, (1, 2): 3, (0, 1): 1, (1, 1): 2, (1, 0): 1, (2, 0): 2, (3, 0): 3,
         (3, 1): 4, (3, 2): 5, (2, 1): 3, (2, 2): 4}


def grid(slip=0.1):
    labels = {(3, 2): {"r1"}, (0, 0): {"r3"}, **{c: {"o"} for c in OBST}}
    return GridWorld(4, 3, labels=labels, start=(0, 2), slip=slip)


@pytest.fixture(scope="module")
def setup():
    g = grid()
    aut = translate(SPEC, semantics="finite")
    q0 = aut.step(aut.initial, set())
    q1 = aut.step(q0, {"r1"})
    acc = aut.step(q1, {"r3"})
    return g, aut, q0, q1, acc


def value(product, values, g, cell, q, violated=False):
    i = product.index(g.state(*cell), q, violated=violated)
    assert i >= 0, f"{cell}, q={q} is not a product state"
    return values[i]


def test_decomposition_of_the_test_task(setup):
    g, aut, q0, q1, acc = setup
    sub = decompose(aut)
    assert [sorted(t.goal.atoms) for t in sub[q0]] == [["o", "r1"]]
    assert [sorted(t.goal.atoms) for t in sub[q1]] == [["o", "r3"]]


def test_thesis_manhattan_by_hand(setup):
    g, aut, q0, q1, acc = setup
    p = compose(g.to_mdp(), aut)
    v = critic_init(p, gamma=G, method="thesis", distance="manhattan")
    assert v.shape == (p.n_states,)
    assert value(p, v, g, (0, 2), q0) == G ** 3          # start: 3 right
    assert value(p, v, g, (0, 0), q0) == G ** 5
    assert value(p, v, g, (3, 1), q0) == G ** 1
    assert value(p, v, g, (3, 0), q0) == G ** 2
    assert value(p, v, g, (0, 0), q0) == G ** 5          # r3 before r1 changes nothing
    assert value(p, v, g, (3, 2), q1) == G ** 5          # on r1, Task 2: 3 left, 2 down
    assert value(p, v, g, (0, 2), q1) == G ** 2
    assert value(p, v, g, (3, 1), q1) == G ** 4
    # the drop of Eq. 4.33 at progress: entering r1 from (3, 1) divides the value by 16
    assert value(p, v, g, (3, 2), q1) < value(p, v, g, (3, 1), q0)
    # boundary values: accepting 1, rejecting 0
    assert np.all(v[p.accepting] == 1.0) and p.accepting.any()
    assert np.all(v[p.rejecting] == 0.0) and p.rejecting.any()


def test_thesis_shortest_path_by_hand(setup):
    g, aut, q0, q1, acc = setup
    p = compose(g.to_mdp(), aut)
    v = critic_init(p, gamma=G, method="thesis", distance="shortest_path")
    for cell, d in SP_R1.items():
        if cell in OBST:
            continue
        assert value(p, v, g, cell, q0) == pytest.approx(G ** d), cell
    for cell, d in SP_R3.items():
        if cell in OBST:
            continue
        assert value(p, v, g, cell, q1) == pytest.approx(G ** d), cell


def test_product_method_by_hand(setup):
    g, aut, q0, q1, acc = setup
    p = compose(g.to_mdp(), aut)
    v = critic_init(p, gamma=G, method="product")
    for cell, d in SP_R1.items():
        if cell in OBST:
            continue
        assert value(p, v, g, cell, q0) == pytest.approx(G ** (d + SP_R3[(3, 2)])), cell
    for cell, d in SP_R3.items():
        if cell in OBST:
            continue
        assert value(p, v, g, cell, q1) == pytest.approx(G ** d), cell
    # no drop at progress: entering r1 from (3, 1) multiplies by gamma exactly
    assert value(p, v, g, (3, 2), q1) == pytest.approx(value(p, v, g, (3, 1), q0) / G)
    assert np.all(v[p.accepting] == 1.0) and np.all(v[p.rejecting] == 0.0)
    # the product value never exceeds the thesis value of the same state (it counts all tasks)
    thesis = critic_init(p, gamma=G, method="thesis", distance="shortest_path")
    assert np.all(v <= thesis + 1e-12)


def test_soft_obstacles_give_values_to_violating_copies(setup):
    g, aut, q0, q1, acc = setup
    p = compose(g.to_mdp(), aut, violation="stay")
    assert not p.rejecting.any() and p.violating.any()
    v = critic_init(p, gamma=G, method="thesis", distance="manhattan")
    # (2, 2) entered in q0 by a violating step: Manhattan distance 1 to r1
    assert value(p, v, g, (2, 2), q0, violated=True) == G ** 1
    vs = critic_init(p, gamma=G, method="thesis", distance="shortest_path")
    assert value(p, vs, g, (2, 1), q0, violated=True) == pytest.approx(G ** SP_R1[(2, 1)])
    vp = critic_init(p, gamma=G, method="product")
    # from an obstacle the product distance may start there but not re-enter one
    assert value(p, vp, g, (2, 2), q0, violated=True) == pytest.approx(G ** (1 + 5))


def test_positions_argument_and_errors(setup):
    g, aut, q0, q1, acc = setup
    mdp = g.to_mdp()
    p = compose(mdp, aut)
    v1 = critic_init(p, gamma=G)
    v2 = critic_init(p, gamma=G, positions=g.positions())
    assert np.array_equal(v1, v2)
    # positions scaled by 2: every Manhattan distance doubles
    v3 = critic_init(p, gamma=G, positions=2 * g.positions())
    live = ~(p.accepting | p.rejecting)
    assert np.allclose(v3[live], v1[live] ** 2)
    with pytest.raises(ValueError, match="Expected gamma in"):
        critic_init(p, gamma=1.5)
    with pytest.raises(ValueError, match="Expected method"):
        critic_init(p, gamma=G, method="magic")
    with pytest.raises(ValueError, match="Expected distance"):
        critic_init(p, gamma=G, distance="euclid")
    with pytest.raises(ValueError, match=r"Expected positions of shape \(12, 2\)"):
        critic_init(p, gamma=G, positions=np.zeros((3, 2)))


def test_no_positions_needs_shortest_path(setup):
    g, aut, q0, q1, acc = setup
    mdp = g.to_mdp()
    from ltlrl.product import LabelledMDP

    bare = LabelledMDP.from_sparse(mdp.transitions, mdp.labels, mdp.initial)
    p = compose(bare, aut)
    with pytest.raises(ValueError, match="Expected grid positions"):
        critic_init(p, gamma=G)
    v = critic_init(p, gamma=G, distance="shortest_path")
    assert v[p.initial] == pytest.approx(G ** 7)


def test_unreachable_goal_gives_zero():
    g = GridWorld(3, 1, labels={(2, 0): {"r1"}, (1, 0): {"o"}}, start=(0, 0), slip=0.0)
    aut = translate("F r1 & G !o", semantics="finite")
    p = compose(g.to_mdp(), aut)
    assert critic_init(p, gamma=G, distance="shortest_path")[p.initial] == 0.0
    assert critic_init(p, gamma=G, method="product")[p.initial] == 0.0
    assert critic_init(p, gamma=G, distance="manhattan")[p.initial] == G ** 2


def test_chapter4_world_shapes_and_ranges():
    from ltlrl.envs import chapter4_world
    from ltlrl.envs.chapter4 import CHAPTER4_TASK

    w = chapter4_world()
    p = compose(w.to_mdp(), translate(CHAPTER4_TASK, semantics="finite"))
    for method, dist in [("thesis", "manhattan"), ("thesis", "shortest_path"),
                         ("product", "manhattan")]:
        v = critic_init(p, gamma=0.99, method=method, distance=dist)
        assert v.shape == (p.n_states,)
        assert np.all((v >= 0) & (v <= 1))
        assert 0 < v[p.initial] < 1


def _ledge(slip: float):
    """A 4 x 2 ledge: the top row ``S . . a`` above a row of obstacles. Moving right along the
    top slips down into an obstacle with probability slip/4 (one of four uniform moves)."""
    g = GridWorld.from_ascii("S..a\n####", slip=slip)
    return compose(g.to_mdp(), translate("F a & G !o", semantics="finite"), violation="sink"), g


@pytest.mark.parametrize("slip", [0.0, 0.2])
def test_risk_critic_is_the_determinised_value_with_one_step_risks(slip):
    """Hand-derived: along the top row every move right survives with 1 - slip/4, so
    V(x) = (gamma (1 - slip/4)) ** (3 - x); the start's value is (0.9 * (1 - slip/4)) ** 3."""
    p, g = _ledge(slip)
    v = critic_init(p, gamma=0.9, method="risk")
    q0 = p.automaton_state[p.initial]
    for x in range(3):
        s = g.state(x, 1)
        z = int(np.flatnonzero((p.mdp_state == s) & (p.automaton_state == q0))[0])
        assert v[z] == pytest.approx((0.9 * (1 - slip / 4)) ** (3 - x), rel=1e-12)
    assert np.all(v[p.rejecting | p.violating] == 0.0)
    assert np.all(v[p.accepting] == 1.0)
    # never above the slip-free product-graph heuristic
    assert np.all(v <= critic_init(p, gamma=0.9, method="product") + 1e-12)


def test_risk_critic_prefers_the_safe_route():
    """Two routes to the goal: a short one along obstacles, a longer one in the open. With
    slip the risk heuristic values the safe first move more; without slip, the short one."""
    text = ("....\n"
            "S..a\n"
            "####")
    for slip, safer in ((0.0, False), (0.4, True)):
        g = GridWorld.from_ascii(text, slip=slip)
        p = compose(g.to_mdp(), translate("F a & G !o", semantics="finite"), violation="sink")
        v = critic_init(p, gamma=0.95, method="risk")
        q0 = p.automaton_state[p.initial]

        def val(x, y):
            s = g.state(x, y)
            return v[int(np.flatnonzero((p.mdp_state == s) & (p.automaton_state == q0))[0])]
        assert (val(0, 2) > val(1, 1)) == safer
