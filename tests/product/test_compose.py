"""compose(): the reachable product, against a plain Python construction with Automaton.step."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from ltlrl.ltl import translate
from ltlrl.product import LabelledMDP, ProductMDP, compose

from .helpers import random_mdp


#: Büchi/parity automata need Spot (the builtin backend covers co-safe, safety and LTLf).


def reference_product(mdp, aut, violation="sink"):
    """Dict-based product: {(s, q, v): {a: {(s', q', v'): p}}} built with Automaton.step."""
    rej = aut.rejecting_sinks()
    P = mdp.to_dense()

    def enter(q, s):
        q2 = aut.step(q, mdp.labels[s])
        if violation == "stay" and q2 in rej and q not in rej:
            return (s, q, 1)
        return (s, q2, 0)

    init = enter(aut.initial, mdp.initial)
    trans = {}
    todo = deque([init])
    while todo:
        x = todo.popleft()
        if x in trans:
            continue
        s, q, _ = x
        trans[x] = {}
        for a in range(mdp.n_actions):
            out = {}
            for t in np.flatnonzero(P[s, a]):
                y = enter(q, int(t))
                out[y] = out.get(y, 0.0) + P[s, a, t]
                if y not in trans:
                    todo.append(y)
            trans[x][a] = out
    return init, trans


def check_against_reference(prod: ProductMDP, mdp, aut, violation):
    init, trans = reference_product(mdp, aut, violation)
    assert prod.n_states == len(trans)
    keys = [(int(s), int(q), int(v)) for s, q, v in
            zip(prod.mdp_state, prod.automaton_state, prod.violating & (violation == "stay"))]
    assert set(keys) == set(trans)
    assert keys[prod.initial] == init
    pos = {k: i for i, k in enumerate(keys)}
    dense = prod.transitions.toarray()
    A = prod.n_actions
    for x, per_action in trans.items():
        for a, out in per_action.items():
            row = dense[pos[x] * A + a]
            expected = np.zeros(prod.n_states)
            for y, p in out.items():
                expected[pos[y]] = p
            np.testing.assert_allclose(row, expected, atol=1e-15)
    rej = aut.rejecting_sinks()
    assert prod.rejecting.tolist() == [q in rej for _, q, _ in keys]
    if aut.acceptance == "finite":
        assert prod.accepting.tolist() == [aut.is_accepting(q) for _, q, _ in keys]
    else:
        acc = aut.accepting_sinks()
        assert prod.accepting.tolist() == [q in acc for _, q, _ in keys]
    for (s, q, v), i in pos.items():
        assert prod.index(s, q, violated=bool(v)) == i


@pytest.mark.parametrize("method", ["full", "frontier"])
@pytest.mark.parametrize("formula,semantics", [
    ("F(a & F b)", "infinite"), ("G F a", "infinite"), ("F G a", "infinite"),
    ("a U b", "infinite"), ("G(a -> X !a)", "infinite"), ("F(a & F b) & G !c", "finite"),
    ("G a", "finite"), ("X[!] b", "finite"),
])
def test_product_equals_reference(formula, semantics, method, monkeypatch):
    import sys

    compose_module = sys.modules["ltlrl.product.compose"]

    monkeypatch.setattr(compose_module, "FULL_PRODUCT_LIMIT", 10**9 if method == "full" else 0)
    rng = np.random.default_rng(sum(map(ord, formula)))
    aut = translate(formula, semantics=semantics)
    for _ in range(8):
        mdp = random_mdp(rng, int(rng.integers(1, 9)), int(rng.integers(1, 4)), atoms="abc")
        for violation in ("sink", "stay"):
            prod = compose(mdp, aut, violation=violation)
            check_against_reference(prod, mdp, aut, violation)
            sums = np.asarray(prod.transitions.sum(axis=1)).ravel()
            np.testing.assert_allclose(sums, 1.0, atol=1e-12)


def test_initial_state_reads_the_first_label():
    """Storm/PRISM convention: (s0, step(q0, L(s0))). With L(s0) = {a}, ``F a`` is already
    satisfied in the initial product state."""
    P = np.zeros((2, 1, 2))
    P[0, 0, 1] = P[1, 0, 1] = 1.0
    mdp = LabelledMDP.from_dense(P, [{"a"}, set()], 0, atoms={"a"})
    aut = translate("F a")
    prod = compose(mdp, aut)
    q_init = aut.step(aut.initial, {"a"})
    assert prod.initial == 0
    assert (prod.mdp_state[0], prod.automaton_state[0]) == (0, q_init)
    assert prod.accepting[0]
    assert prod.index(0, aut.initial) == (0 if q_init == aut.initial else -1)


def test_violation_stay_marks_exactly_the_violating_entries():
    """``G(a -> X !a)``: entering an ``a`` state right after an ``a`` state violates. With
    ``stay`` the product keeps the automaton state and enters a violating copy; a state can be
    entered both ways, which is why the copies exist."""
    # s0 {a} -> s1 {a} -> s1 (loop) ; and s0 -> s2 {} with action 1
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = 1.0
    P[0, 1, 2] = 1.0
    P[1, :, 1] = 1.0
    P[2, 0, 1] = 1.0
    P[2, 1, 0] = 1.0
    mdp = LabelledMDP.from_dense(P, [{"a"}, {"a"}, set()], 0, atoms={"a"})
    aut = translate("G(a -> X !a)")
    sink = compose(mdp, aut, violation="sink")
    assert sink.violating.tolist() == sink.rejecting.tolist()
    assert sink.rejecting.any()
    stay = compose(mdp, aut, violation="stay")
    assert not stay.rejecting.any()
    # s1 is entered regularly from s2 and by a violation from s0 and s1
    q_after_a = aut.step(aut.step(aut.initial, set()), {"a"})
    i_regular = stay.index(1, q_after_a)
    i_violated = stay.index(1, q_after_a, violated=True)
    assert i_regular >= 0 and i_violated >= 0 and i_regular != i_violated
    assert stay.violating[i_violated] and not stay.violating[i_regular]
    check_against_reference(stay, mdp, aut, "stay")


def test_index_and_errors():
    rng = np.random.default_rng(0)
    mdp = random_mdp(rng, 5, 2)
    aut = translate("F a")
    prod = compose(mdp, aut)
    with pytest.raises(ValueError, match="violation"):
        compose(mdp, aut, violation="penalty")
    with pytest.raises(ValueError, match="r7"):
        compose(mdp, translate("F r7"))
    with pytest.raises(ValueError, match="Expected 0 <= s < 5"):
        prod.index(9, 0)
    assert prod.index(0, 0, violated=True) == -1


def test_compose_is_vectorised_at_scale():
    """A 100 x 100 grid product builds (smoke test of the frontier BFS on ~40k states)."""
    from ltlrl.envs.gridworld import GridWorld

    labels = {(x, 50): {"o"} for x in range(0, 90)}
    labels[(99, 99)] = {"g"}
    mdp = GridWorld(100, 100, labels=labels, start=(0, 0)).to_mdp()
    prod = compose(mdp, translate("!o U g"))
    assert prod.n_states >= 10_000
    assert prod.transitions.shape == (prod.n_states * 4, prod.n_states)
