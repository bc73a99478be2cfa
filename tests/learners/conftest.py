"""Small MDPs built from raw CSR matrices for the learner tests."""

from __future__ import annotations

import importlib

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp


def raw_mdp(P: np.ndarray, initial: int = 0) -> SimpleNamespace:
    """An MDP-like namespace from a dense ``(S, A, S)`` array (tests only)."""
    S, A, _ = P.shape
    return SimpleNamespace(n_states=S, n_actions=A,
                           transitions=sp.csr_matrix(P.reshape(S * A, S)), initial=initial)


def random_mdp(rng: np.random.Generator, S: int, A: int, k: int = 3) -> SimpleNamespace:
    """A random sparse MDP: every (s, a) moves to ``k`` random states with random weights."""
    rows, cols, vals = [], [], []
    for row in range(S * A):
        succ = rng.choice(S, size=min(k, S), replace=False)
        w = rng.random(succ.size) + 0.05
        rows += [row] * succ.size
        cols += succ.tolist()
        vals += (w / w.sum()).tolist()
    P = sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))
    return SimpleNamespace(n_states=S, n_actions=A, transitions=P, initial=0)


def chain_mdp(n: int = 5, slip: float = 0.2) -> SimpleNamespace:
    """A chain 0..n-1, actions left(0)/right(1) that move with prob 1-slip (else stay);
    state n-1 is the goal (terminal)."""
    P = np.zeros((n, 2, n))
    for s in range(n):
        for a, d in ((0, -1), (1, 1)):
            t = min(max(s + d, 0), n - 1)
            P[s, a, t] += 1 - slip
            P[s, a, s] += slip
    return raw_mdp(P)


@pytest.fixture
def chain() -> SimpleNamespace:
    return chain_mdp()


class Chapter4DFA:
    """Hand-written DFA of ``(F(r1 & F r3) | F(r2 & F r3)) & G !o`` read over finite traces
    (used while ``ltlrl.ltl`` is not available; compose() accepts any such object).

    States: 0 = need r1 or r2, 1 = need r3, 2 = accepting sink, 3 = rejecting sink.
    """

    n_states = 4
    initial = 0
    atoms = frozenset({"r1", "r2", "r3", "o"})
    acceptance = "buchi"

    def step(self, q: int, label) -> int:
        label = set(label)
        if q in (2, 3):
            return q
        if "o" in label:
            return 3
        if q == 0 and ("r1" in label or "r2" in label):
            return 2 if "r3" in label else 1
        if q == 1 and "r3" in label:
            return 2
        return q

    def transition_table(self, labels):
        return np.array([[self.step(q, lab) for lab in labels] for q in range(4)], dtype=np.int64)

    def accepting_sinks(self):
        return frozenset({2})

    def rejecting_sinks(self):
        return frozenset({3})


def chapter4_product(violation: str = "sink", slip: float = 0.1):
    """The chapter-4 world composed with the hand-written DFA above."""
    envs = importlib.import_module("ltlrl.envs")
    compose_mod = importlib.import_module("ltlrl.product.compose")
    world = envs.chapter4_world(slip=slip)
    return compose_mod.compose(world.to_mdp(), Chapter4DFA(), violation=violation)


def thesis_critic(product, gamma: float) -> np.ndarray:
    """Eq. 4.33 for the chapter-4 task, by hand: ``max_i gamma ** |s - g_i(q)|_1`` over the
    goal cells of the automaton state (q=0: r1/r2 cells, q=1: r3 cells); 1 when accepting,
    0 when rejecting."""
    mdp = product.mdp
    pos = np.asarray(mdp.positions)
    goals = {0: [s for s, lab in enumerate(mdp.labels) if {"r1", "r2"} & lab],
             1: [s for s, lab in enumerate(mdp.labels) if "r3" in lab]}
    v = np.zeros(product.n_states)
    for i in range(product.n_states):
        q, s = int(product.automaton_state[i]), int(product.mdp_state[i])
        if q == 2:
            v[i] = 1.0
        elif q in goals:
            d = np.abs(pos[goals[q]] - pos[s]).sum(axis=1).min()
            v[i] = gamma ** d
    return v
