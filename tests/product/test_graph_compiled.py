"""The compiled graph searches (numba, ``ltlrl.product._graph_kernels``) return exactly the
arrays of the numpy code: both paths run on the same random sparse MDPs and are compared with
``np.array_equal`` (values and dtypes)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

pytest.importorskip("numba")

from ltlrl import _compiled  # noqa: E402
from ltlrl.product import graph as g  # noqa: E402


def random_mdp(seed: int, S: int, A: int, k: int, wide: int = 0) -> sp.csr_matrix:
    """``(S*A, S)`` with 1..k successors per choice (self-loops likely at small ``S``), states
    ``>= 0.8 S`` with no incoming choice from below (an unreachable part), probabilities
    mixing ties (uniform rows) and magnitudes 1e-9..1 (so summation order shows);
    ``wide`` choices get ``min(S, 140)`` successors (numpy's pairwise-sum halving)."""
    rng = np.random.default_rng(seed)
    rows, cols, vals = [], [], []
    cut = max(1, int(0.8 * S))
    for r in range(S * A):
        s = r // A
        hi = S if s >= cut else cut
        kk = int(rng.integers(1, min(k, hi) + 1))
        c = rng.choice(hi, kk, replace=False)
        if rng.random() < 0.3:
            v = np.full(kk, 1.0 / kk)
        else:
            v = rng.random(kk) * 10.0 ** rng.integers(-9, 1, kk)
            v /= v.sum()
        rows += [r] * kk
        cols += c.tolist()
        vals += v.tolist()
    for r in rng.choice(S * A, min(wide, S * A), replace=False):
        hi = S if r // A >= cut else cut
        kk = min(hi, 140)
        c = rng.choice(hi, kk, replace=False)
        v = rng.random(kk) * 10.0 ** rng.integers(-9, 1, kk)
        keep = np.asarray(rows) != r
        rows = np.asarray(rows)[keep].tolist() + [int(r)] * kk
        cols = np.asarray(cols)[keep].tolist() + c.tolist()
        vals = np.asarray(vals)[keep].tolist() + (v / v.sum()).tolist()
    return sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))


CASES = [(seed, S, A, k, wide) for seed, (S, A, k, wide) in enumerate(
    [(1, 1, 1, 0), (2, 2, 2, 0), (7, 3, 3, 0), (30, 2, 4, 0), (60, 4, 12, 0), (200, 3, 3, 0),
     (200, 2, 40, 3), (300, 5, 6, 2), (120, 1, 2, 0)])]


@pytest.fixture(autouse=True)
def _any_size(monkeypatch):
    """The compiled path for matrices of any size (not only ``>= MIN_ENTRIES`` entries)."""
    monkeypatch.setattr(_compiled, "MIN_ENTRIES", 0)


def both(monkeypatch, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` on the numpy path and on the compiled path."""
    monkeypatch.setitem(_compiled._STATE, "ok", False)
    ref = fn(*args, **kwargs)
    monkeypatch.setitem(_compiled._STATE, "ok", True)
    got = fn(*args, **kwargs)
    return ref, got


def assert_same(ref, got):
    if isinstance(ref, tuple):
        assert isinstance(got, tuple) and len(ref) == len(got)
        for a, b in zip(ref, got):
            assert_same(a, b)
    elif sp.issparse(ref):
        assert sp.issparse(got) and ref.shape == got.shape and ref.format == got.format
        for name in ("indptr", "indices", "data"):
            a, b = getattr(ref, name), getattr(got, name)
            assert a.dtype == b.dtype and np.array_equal(a, b), name
    else:
        a, b = np.asarray(ref), np.asarray(got)
        assert a.dtype == b.dtype and np.array_equal(a, b)


def masks(rng, S, A):
    target = rng.random(S) < 0.1
    target[rng.integers(S)] = True
    allowed = rng.random(S * A) < 0.7
    states = rng.random(S) < 0.8
    return target, allowed, states


@pytest.mark.parametrize("layers", [False, True])
@pytest.mark.parametrize("case", CASES)
def test_attractor_same_on_both_paths(monkeypatch, case, layers):
    seed, S, A, k, wide = case
    T = random_mdp(seed, S, A, k, wide)
    graph = g.SparseGraph.from_transitions(T, A)
    if layers:
        monkeypatch.setattr(g, "ATTRACTOR_LAYERS_NNZ", -1)
    rng = np.random.default_rng(100 + seed)
    for _ in range(4):
        target, allowed, states = masks(rng, S, A)
        for kw in ({}, {"allowed": allowed}, {"states": states},
                   {"allowed": allowed, "states": states}):
            for greedy in (False, True):
                for witness in (True, False):
                    ref, got = both(monkeypatch, g.attractor, graph, target, greedy=greedy,
                                    witness=witness, **kw)
                    assert_same(ref, got)
    ref, got = both(monkeypatch, g.attractor, graph, np.zeros(S, dtype=bool), greedy=True)
    assert_same(ref, got)


@pytest.mark.parametrize("layers", [False, True])
def test_greedy_ties_on_long_sums(monkeypatch, layers):
    """Exact ties between a choice whose mass is a sum of 200 terms and a one-entry choice
    holding that sum (as the numpy path adds it: ``np.add.reduceat``'s pairwise sum on the
    search-tree branch, ``np.bincount``'s running sum on the layered one): a kernel summing
    in another order breaks the tie one way (state 1) or the other (state 2)."""
    K = 200
    S, A = 3 + K, 2
    rng = np.random.default_rng(2)  # a seed where splitting the 199 terms 99+100 or
    v = rng.random(K) * 10.0 ** rng.integers(-12, 1, K)  # 96+103 gives another sum
    v /= v.sum() * 1.01
    if layers:
        m = np.bincount(np.zeros(K, dtype=np.int64), weights=v)[0]
    else:
        m = np.add.reduceat(v, [0])[0]
    targets = list(range(3, S))
    rows, cols, vals = [0, 1], [3, 3], [1.0, 1.0]           # state 0: both actions tie
    long_row = (targets + [None], v.tolist() + [1.0 - v.sum()])
    short_row = ([3, None], [m, 1.0 - m])
    for s, order in ((1, (long_row, short_row)), (2, (short_row, long_row))):
        for a, (c, p) in enumerate(order):
            rows += [s * A + a] * len(c)
            cols += [s if x is None else x for x in c]
            vals += p
    for s in targets:
        rows += [s * A, s * A + 1]
        cols += [s, s]
        vals += [1.0, 1.0]
    T = sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))
    graph = g.SparseGraph.from_transitions(T, A)
    target = np.zeros(S, dtype=bool)
    target[3:] = True
    monkeypatch.setattr(g, "ATTRACTOR_LAYERS_NNZ", -1 if layers else 10**9)
    ref, got = both(monkeypatch, g.attractor, graph, target, greedy=True)
    assert_same(ref, got)
    assert got[1][:3].tolist() == [0, 0, 0]  # ties: the lowest action


@pytest.mark.parametrize("case", CASES)
def test_closed_subset_prob_and_mecs_same_on_both_paths(monkeypatch, case):
    seed, S, A, k, wide = case
    T = random_mdp(seed, S, A, k, wide)
    graph = g.SparseGraph.from_transitions(T, A)
    rng = np.random.default_rng(200 + seed)
    for _ in range(4):
        target, allowed, states = masks(rng, S, A)
        keep = rng.random(S) < 0.1
        for kw in ({}, {"keep": keep}, {"allowed": allowed}, {"keep": keep, "allowed": allowed}):
            for rr in (False, True):
                assert_same(*both(monkeypatch, g.closed_subset, graph, states, return_rows=rr,
                                  **kw))
        assert_same(*both(monkeypatch, graph.rows_inside, states))
        assert_same(*both(monkeypatch, g.prob0_max, graph, target))
        assert_same(*both(monkeypatch, g.prob1_max, graph, target))
        assert_same(*both(monkeypatch, g.prob1_max, graph, target, positive=states | target))
        assert_same(*both(monkeypatch, g.maximal_end_components, graph))
        assert_same(*both(monkeypatch, g.maximal_end_components, graph, states))
        assert_same(*both(monkeypatch, g.maximal_end_components, graph, states, allowed))
        rows = rng.choice(S * A, size=min(S * A, 50))
        assert_same(*both(monkeypatch, g.gather_rows, T.indptr, rows))
    assert_same(*both(monkeypatch, g.gather_rows, T.indptr, np.zeros(0, dtype=np.int64)))


@pytest.mark.parametrize("case", CASES)
def test_quotient_same_on_both_paths(monkeypatch, case):
    seed, S, A, k, wide = case
    T = random_mdp(seed, S, A, k, wide)
    rng = np.random.default_rng(300 + seed)
    for _ in range(4):
        keep = rng.random(S) < 0.5
        goal = ~keep & (rng.random(S) < 0.5)
        enabled = rng.random((S, A)) < 0.7
        enabled[np.arange(S), rng.integers(A, size=S)] = True
        assert_same(*both(monkeypatch, g.quotient, T, A, keep, goal))
        assert_same(*both(monkeypatch, g.quotient, T, A, keep, goal, enabled))
    assert_same(*both(monkeypatch, g.quotient, T, A, np.zeros(S, dtype=bool),
                      np.zeros(S, dtype=bool)))


def test_quotient_sums_merged_states_in_entry_order(monkeypatch):
    """Rows of 16 entries, 15 of them merged into the goal or failure state: the merged mass
    is summed in the order the numpy path (scipy's ``sum_duplicates``) sums it."""
    rng = np.random.default_rng(9)
    S, A = 40, 2
    rows, cols, vals = [], [], []
    for r in range(S * A):
        c = np.sort(rng.choice(S, 16, replace=False))
        v = rng.random(16) * 10.0 ** rng.integers(-12, 1, 16)
        rows += [r] * 16
        cols += c.tolist()
        vals += (v / v.sum()).tolist()
    T = sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))
    keep = np.zeros(S, dtype=bool)
    keep[:3] = True
    goal = np.zeros(S, dtype=bool)
    goal[3:25] = True
    ref, got = both(monkeypatch, g.quotient, T, A, keep, goal)
    assert_same(ref, got)
    assert got[0].nnz > 0


@pytest.mark.parametrize("case", CASES)
def test_from_transitions_same_on_both_paths(monkeypatch, case):
    seed, S, A, k, wide = case
    T = random_mdp(seed, S, A, k, wide)
    T.data[::7] = 0.0                       # explicit zeros, dropped on both paths
    for M in (T, sp.csr_matrix((T.data, T.indices.astype(np.int64),
                                T.indptr.astype(np.int64)), shape=T.shape)):
        ref, got = both(monkeypatch, g.SparseGraph.from_transitions, M, A)
        assert (ref.n_states, ref.n_actions) == (got.n_states, got.n_actions)
        assert_same((ref.T, ref.entry_row, ref.rev), (got.T, got.entry_row, got.rev))
        assert got.rev.has_sorted_indices


@pytest.mark.parametrize("case", CASES[3:])
def test_mec_state_graph_has_the_numpy_structure(case):
    """The state graph handed to scipy's SCC search has the structure of the numpy path's
    ``csr_matrix((ones, (src, dst)))``: the same rows, each ascending without duplicates (so
    the same SCC labels)."""
    from ltlrl.product._graph_kernels import mec_graph_kernel

    seed, S, A, k, wide = case
    T = random_mdp(seed, S, A, k, wide)
    graph = g.SparseGraph.from_transitions(T, A)
    rows_ok = np.random.default_rng(seed).random(S * A) < 0.7
    ent = rows_ok[graph.entry_row]
    ref = sp.csr_matrix((np.ones(int(ent.sum()), dtype=np.int8),
                         (graph.entry_row[ent] // A, T.indices[ent])), shape=(S, S))
    indptr, indices = mec_graph_kernel(T.indptr, T.indices, A, rows_ok, S)
    assert np.array_equal(indptr, ref.indptr) and np.array_equal(indices, ref.indices)
