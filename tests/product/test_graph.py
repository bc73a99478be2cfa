"""Graph algorithms and the reachability solver on raw CSR matrices.

References are independent brute-force computations: MECs by enumerating all state subsets
(networkx for strong connectivity), Prob0/Prob1 and Pmax by long value iteration.
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from ltlrl.product.graph import (SparseGraph, attractor, closed_subset, maximal_end_components,
                                 prob0_max, prob1_max)
from ltlrl.product.reachability import evaluate_reachability, max_reachability


def random_csr(rng: np.random.Generator, S: int, A: int, k: int = 3) -> sp.csr_matrix:
    rows, cols, vals = [], [], []
    for r in range(S * A):
        kk = int(rng.integers(1, min(k, S) + 1))
        c = rng.choice(S, kk, replace=False)
        rows += [r] * kk
        cols += c.tolist()
        vals += rng.dirichlet(np.ones(kk)).tolist()
    return sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))


def succ(T, A, s, a):
    r = s * A + a
    return set(T.indices[T.indptr[r]:T.indptr[r + 1]].tolist())


def brute_force_mecs(T, A, S):
    """All maximal end components by enumeration (S <= 7)."""
    ecs = []
    for size in range(1, S + 1):
        for C in itertools.combinations(range(S), size):
            Cs = set(C)
            acts = {s: [a for a in range(A) if succ(T, A, s, a) <= Cs] for s in C}
            if any(not v for v in acts.values()):
                continue
            g = nx.DiGraph()
            g.add_nodes_from(C)
            for s, al in acts.items():
                for a in al:
                    g.add_edges_from((s, t) for t in succ(T, A, s, a))
            if nx.is_strongly_connected(g):
                ecs.append(frozenset(C))
    return {c for c in ecs if not any(c < d for d in ecs)}


def value_iteration(T, A, target, n=50_000):
    S = T.shape[1]
    v = target.astype(float)
    for _ in range(n):
        new = np.maximum((T @ v).reshape(S, A).max(axis=1), target)
        if np.abs(new - v).max() < 1e-15:
            break
        v = new
    return v


def test_gather_rows_and_reverse_graph():
    T = sp.csr_matrix(np.array([[0.5, 0.5, 0], [0, 0, 1.0], [1.0, 0, 0], [0, 0.2, 0.8],
                                [0, 1.0, 0], [0, 0, 1.0]]))
    g = SparseGraph.from_transitions(T, 2)
    # state 1 is a successor of choices 0 (s0,a0), 3 (s1,a1), 4 (s2,a0)
    assert g.rev[1].indices.tolist() == [0, 3, 4]
    inside = np.array([True, True, False])
    assert g.rows_inside(inside).tolist() == [True, False, True, False, True, False]


def test_hand_made_mec():
    # s0 -a0-> s0 ; s0 -a1-> s1 ; s1 -a0-> s0 ; s1 -a1-> s2 (absorbing); s2 loops
    T = sp.csr_matrix(np.array([[1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 0, 1],
                                [0, 0, 1], [0, 0, 1]], dtype=float))
    g = SparseGraph.from_transitions(T, 2)
    mec, inside = maximal_end_components(g)
    assert mec[0] == mec[1] != mec[2] >= 0
    assert inside.tolist() == [True, True, True, False, True, True]
    # without s2 allowed, {s0, s1} is still an MEC but s1's move to s2 is not in it
    mec, inside = maximal_end_components(g, states=np.array([True, True, False]))
    assert mec.tolist()[:2] == [0, 0] and mec[2] == -1
    # a transient state: s0 -> s1 only, s1 absorbing
    T2 = sp.csr_matrix(np.array([[0, 1.0], [0, 1.0]]))
    mec, _ = maximal_end_components(SparseGraph.from_transitions(T2, 1))
    assert mec.tolist() == [-1, 0]


@pytest.mark.parametrize("seed", range(6))
def test_mec_decomposition_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    for _ in range(25):
        S, A = int(rng.integers(1, 7)), int(rng.integers(1, 4))
        T = random_csr(rng, S, A, k=2)
        g = SparseGraph.from_transitions(T, A)
        mec, inside = maximal_end_components(g)
        got = {frozenset(np.flatnonzero(mec == i).tolist()) for i in range(mec.max() + 1)}
        assert got == brute_force_mecs(T, A, S)
        for s in range(S):
            for a in range(A):
                stays = mec[s] >= 0 and all(mec[t] == mec[s] for t in succ(T, A, s, a))
                assert inside[s * A + a] == stays


@pytest.mark.parametrize("seed", range(4))
def test_prob0_prob1_and_pmax_against_value_iteration(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(40):
        S, A = int(rng.integers(2, 15)), int(rng.integers(1, 4))
        T = random_csr(rng, S, A)
        g = SparseGraph.from_transitions(T, A)
        target = rng.random(S) < 0.2
        vi = value_iteration(T, A, target)
        assert np.array_equal(prob0_max(g, target), vi < 1e-12)
        prob1, action = prob1_max(g, target)
        assert np.array_equal(prob1, vi > 1 - 1e-9)
        # the Prob1E strategy reaches the target almost surely
        pol = np.where(action >= 0, action, 0)
        ev = evaluate_reachability(g, pol, target)
        assert np.all(ev[prob1] > 1 - 1e-9)
        res = max_reachability(g, target)
        assert np.allclose(res.values, vi, atol=1e-8)
        # the policy achieves the values (exact evaluation of the induced chain)
        assert np.allclose(evaluate_reachability(g, res.policy, target), res.values, atol=1e-9)


def test_attractor_distances_and_witnesses():
    # a chain 0 -> 1 -> 2 (target); action 1 of state 0 loops
    T = sp.csr_matrix(np.array([[0, 1, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0],
                                [0, 0, 1], [0, 0, 1]], dtype=float))
    g = SparseGraph.from_transitions(T, 2)
    reach, action, dist = attractor(g, np.array([False, False, True]))
    assert reach.all() and dist.tolist() == [2, 1, 0]
    assert action[0] == 0 and action[1] == 0 and action[2] == -1
    allowed = np.ones(6, dtype=bool)
    allowed[2] = False  # forbid s1's move to s2
    reach, _, _ = attractor(g, np.array([False, False, True]), allowed=allowed)
    assert reach.tolist() == [False, False, True]


def test_closed_subset():
    # s0 must leave {0, 1} (only action goes to 2); s1 can loop
    T = sp.csr_matrix(np.array([[0, 0, 1.0], [0, 1.0, 0], [0, 0, 1.0]]))
    g = SparseGraph.from_transitions(T, 1)
    assert closed_subset(g, np.array([True, True, False])).tolist() == [False, True, False]
    kept = closed_subset(g, np.array([True, True, False]), keep=np.array([False, False, True]))
    assert kept.tolist() == [True, True, True]


def test_large_chain_is_solved_exactly():
    """A 2000-state gambler's chain: Pmax from state i is known in closed form."""
    n, p = 2000, 0.55
    S = n + 1
    rows, cols, vals = [], [], []
    for s in range(S):
        if s in (0, n):
            rows.append(s), cols.append(s), vals.append(1.0)
        else:
            rows += [s, s]
            cols += [s + 1, s - 1]
            vals += [p, 1 - p]
    T = sp.csr_matrix((vals, (rows, cols)), shape=(S, S))
    g = SparseGraph.from_transitions(T, 1)
    target = np.zeros(S, dtype=bool)
    target[n] = True
    res = max_reachability(g, target)
    r = (1 - p) / p
    i = np.arange(S)
    exact = (1 - r ** i) / (1 - r ** n)
    assert np.allclose(res.values, exact, atol=1e-10)


def test_the_properness_check_finds_a_closed_cycle_inside_a_batch():
    """A policy that cycles between two maybe states forever is improper: the check of the
    sweep-chosen policies must see it (the linear system would be singular)."""
    from ltlrl.product.reachability import _Batch

    # states 0, 1 (batch), 2 target; action 0: 0 <-> 1 for sure; action 1: 1/2 to the target
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[1, 0, 0] = 1.0
    P[0, 1, [1, 2]] = P[1, 1, [0, 2]] = 0.5
    P[2, :, 2] = 1.0
    g = SparseGraph.from_transitions(sp.csr_matrix(P.reshape(6, 3)), 2)
    values = np.array([0.0, 0.0, 1.0])
    local = np.array([0, 1, -1])
    batch = _Batch(g, np.array([0, 1]), values, local)
    assert not batch.proper(np.array([0, 0]))
    assert batch.proper(np.array([1, 0])) and batch.proper(np.array([0, 1]))
    assert batch.proper(np.array([1, 1]))
    np.testing.assert_allclose(batch.q(np.array([0.2, 0.4])),
                               [[0.4, 0.7], [0.2, 0.6]])


def test_improvement_breaks_near_ties_towards_fewer_expected_steps():
    """Among actions within tol/2 of the best, a switching state takes the one with the
    fewest expected steps left; a state whose best action is not better by tol keeps its own."""
    from ltlrl.product.reachability import _switch

    tol = 1e-12
    q = np.array([[0.5, 0.7, 0.7 - 1e-13, 0.6],     # near-tie of actions 1 and 2
                  [0.5, 0.5 + 1e-13, 0.2, 0.1],     # gain below tol: keep action 0
                  [0.9, 0.1, 0.1, 0.1]])            # current action 1, switch to 0
    tq = np.array([[1.0, 50.0, 3.0, 1.0], [9.0, 1.0, 1.0, 1.0], [5.0, 1.0, 1.0, 1.0]])
    pol = np.array([0, 0, 1])
    new = _switch(q, pol, tq, tol)
    np.testing.assert_array_equal(new, [2, 0, 0])
    assert _switch(q, new, tq, tol) is new        # nothing left to improve: the same array
    np.testing.assert_array_equal(_switch(q, pol, tq, tol, allowed=np.array([0, 1, 1], bool)),
                                  [0, 0, 0])


def test_sweeps_between_evaluations_cut_factorisations_not_accuracy(monkeypatch):
    """An open field with scattered obstacles (where plain policy iteration needed one
    factorisation per few cells of detour): the Bellman sweeps between exact evaluations
    give the same values with far fewer factorisations, and a tiny error bound."""
    import ltlrl.product.reachability as reach
    from ltlrl.envs.families import generate_map
    from ltlrl.ltl import translate
    from ltlrl.product import compose

    grid = generate_map("open", 40, seed=3, density=0.2)
    prod = compose(grid.to_mdp(), translate("F a & G !o", semantics="finite"))
    g = SparseGraph.from_transitions(prod.transitions, prod.n_actions)
    target = np.asarray(prod.accepting)
    default = max_reachability(g, target)                 # warm-up rounds, then sweeps
    monkeypatch.setattr(reach, "MPI_ROUNDS", 0)
    fast = max_reachability(g, target)                    # sweeps only
    monkeypatch.setattr(reach, "MIN_SWEEPS", 0)
    monkeypatch.setattr(reach, "MAX_SWEEPS", 0)
    plain = max_reachability(g, target)                   # plain policy iteration
    np.testing.assert_allclose(fast.values, plain.values, atol=1e-12)
    np.testing.assert_allclose(default.values, plain.values, atol=1e-12)
    assert fast.factorisations * 2 <= plain.factorisations
    assert default.factorisations <= fast.factorisations
    assert 0 < fast.error_bound < 1e-12
    vi = value_iteration(g.T, g.n_actions, target, n=20_000)
    np.testing.assert_allclose(fast.values, vi, atol=1e-9)
    np.testing.assert_allclose(evaluate_reachability(g, fast.policy, target), fast.values,
                               atol=1e-12)


@pytest.mark.parametrize("min_batch", [1, 64, 100_000])
def test_batched_policy_iteration_on_a_larger_sparse_mdp(min_batch):
    """Several hundred states with end components, self-loops and many SCCs: topological
    batches (of any size) and the sweeps between exact evaluations must
    all give the value-iteration fixpoint and a policy that achieves it."""
    rng = np.random.default_rng(77)
    S, A = 400, 3
    rows, cols, vals = [], [], []
    for r in range(S * A):
        s = r // A
        # mostly local moves (many SCCs along the index), a few long jumps and self-loops
        cand = np.unique(np.clip(s + rng.integers(-3, 6, size=3), 0, S - 1))
        if rng.random() < 0.1:
            cand = np.array([s])
        p = rng.dirichlet(np.ones(cand.size))
        rows += [r] * cand.size
        cols += cand.tolist()
        vals += p.tolist()
    T = sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))
    g = SparseGraph.from_transitions(T, A)
    target = np.zeros(S, dtype=bool)
    target[-5:] = True
    target[rng.choice(S, 8, replace=False)] = True
    res = max_reachability(g, target, min_batch=min_batch)
    vi = value_iteration(T, A, target, n=200_000)
    np.testing.assert_allclose(res.values, vi, atol=1e-8)
    np.testing.assert_allclose(evaluate_reachability(g, res.policy, target), res.values,
                               atol=1e-9)


def test_mec_decomposition_rounds_do_not_grow_with_the_width_of_a_region(monkeypatch):
    """A corridor 0 -> 1 -> ... -> n-1 -> n (n outside the states searched) has no end
    component; peeling one dead state per SCC round took n rounds, the backward pruning one."""
    import ltlrl.product.graph as graph_module

    n = 300
    T = sp.csr_matrix((np.ones(n + 1), (np.arange(n + 1), np.minimum(np.arange(n + 1) + 1, n))),
                      shape=(n + 1, n + 1))
    g = SparseGraph.from_transitions(T, 1)
    calls = []
    real = graph_module.connected_components

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(graph_module, "connected_components", counting)
    states = np.ones(n + 1, dtype=bool)
    states[n] = False
    mec, inside = maximal_end_components(g, states)
    assert np.all(mec == -1) and not inside.any()
    assert len(calls) <= 2
    # the self-loop at n is the one end component when n is searched too
    mec, inside = maximal_end_components(g, np.ones(n + 1, dtype=bool))
    assert np.flatnonzero(mec >= 0).tolist() == [n] and inside[n]


@pytest.mark.parametrize("layers_nnz", [10**9, 0])
def test_attractor_on_a_deep_chain_hand_derived(monkeypatch, layers_nnz):
    """A chain of 300 states, by the compiled search and by the layered one: state ``i`` has
    action 0 -> ``i-1`` w.p. 0.5 (else stay) and action 1 -> ``i-1`` w.p. 0.9, ``i+1`` w.p.
    0.1. Distances are ``i``; the greedy witness is action 1 (0.9 > 0.5); masks restrict
    both."""
    import ltlrl.product.graph as graph_module

    monkeypatch.setattr(graph_module, "ATTRACTOR_LAYERS_NNZ", layers_nnz)
    n = 300
    rows, cols, vals = [], [], []
    for i in range(n):
        lo, hi = max(i - 1, 0), min(i + 1, n - 1)
        rows += [2 * i, 2 * i, 2 * i + 1, 2 * i + 1]
        cols += [lo, i, lo, hi]
        vals += [0.5, 0.5, 0.9, 0.1]
    T = sp.csr_matrix((vals, (rows, cols)), shape=(2 * n, n))
    T.sum_duplicates()
    g = SparseGraph.from_transitions(T, 2)
    target = np.zeros(n, dtype=bool)
    target[0] = True
    reach, act, dist = attractor(g, target)
    assert reach.all() and dist.tolist() == list(range(n))
    assert act[0] == -1 and np.all(act[1:] >= 0)      # both actions move closer
    _, act, _ = attractor(g, target, greedy=True)
    assert np.all(act[1:] == 1)
    allowed = np.ones(2 * n, dtype=bool)
    allowed[2 * np.arange(1, n, 2) + 1] = False          # action 1 disabled in odd states
    _, act, _ = attractor(g, target, allowed=allowed, greedy=True)
    assert np.all(act[1::2] == 0) and np.all(act[2::2] == 1)
    states = np.arange(n) < 150                          # only the first 150 may be added
    reach, act, dist = attractor(g, target, states=states)
    assert reach.tolist() == states.tolist()
    assert np.all(dist[150:] == -1) and np.all(act[150:] == -1)
    # a target outside `states` still counts; nothing reaches a target no choice leads to
    reach, _, dist = attractor(g, np.arange(n) == n - 1, states=np.arange(n) >= n - 3)
    assert np.flatnonzero(reach).tolist() == [n - 3, n - 2, n - 1]
    assert dist[n - 3:].tolist() == [2, 1, 0]
    reach, _, _ = attractor(g, np.zeros(n, dtype=bool))
    assert not reach.any()


@pytest.mark.parametrize("small_batch", [0, 10**6])
def test_small_batches_by_plain_policy_iteration_agree(monkeypatch, small_batch):
    """``SMALL_BATCH``: batches up to that size skip the warm-up and the sweeps (plain
    policy iteration). Both paths give the value-iteration fixpoint on the 400-state MDP."""
    import ltlrl.product.reachability as reach

    monkeypatch.setattr(reach, "SMALL_BATCH", small_batch)
    rng = np.random.default_rng(78)
    S, A = 400, 3
    T = random_csr(rng, S, A)
    g = SparseGraph.from_transitions(T, A)
    target = np.zeros(S, dtype=bool)
    target[rng.choice(S, 6, replace=False)] = True
    res = max_reachability(g, target)
    vi = value_iteration(T, A, target, n=100_000)
    np.testing.assert_allclose(res.values, vi, atol=1e-9)
    np.testing.assert_allclose(evaluate_reachability(g, res.policy, target), res.values,
                               atol=1e-12)
    assert res.error_bound < 1e-9
