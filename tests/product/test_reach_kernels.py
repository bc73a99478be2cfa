"""The compiled (numba) kernels of the reachability solver against the numpy path.

The kernels only choose the policy the exact loop starts from (and the sweeps of its
improvement steps), so the laws checked are those the module docstring relies on: the warm-up
keeps the policy proper and its values below ``T_sigma x`` and ``Pmax``; the solver's answer
with the kernels equals the one without (both exact: same values to the error bound, both
policies optimal).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from ltlrl import _compiled
from ltlrl.envs.families import generate_map
from ltlrl.product import reachability as R
from ltlrl.product._reach_kernels import gauss_seidel_bellman, gauss_seidel_mpi
from ltlrl.product.graph import SparseGraph, attractor, prob1_max

requires_kernels = pytest.mark.skipif(
    not _compiled.available(), reason="needs numba (pip install 'ltlrl[fast]'), not switched "
    "off by LTLRL_NO_NUMBA")


@pytest.fixture(autouse=True)
def _any_size(monkeypatch):
    """The compiled path for problems of any size (not only ``>= MIN_ENTRIES`` entries)."""
    monkeypatch.setattr(_compiled, "MIN_ENTRIES", 0)


def random_graph(rng: np.random.Generator, S: int, A: int, k: int = 3,
                 p_trap: float = 0.3) -> tuple[SparseGraph, np.ndarray]:
    """A random sparse MDP (1..k successors per choice, local moves so that values vary
    smoothly; a few trap states) and a random target set."""
    rows, cols, vals = [], [], []
    for r in range(S * A):
        s = r // A
        kk = int(rng.integers(1, k + 1))
        c = np.unique((s + rng.integers(-8, 9, size=kk)) % S)
        rows += [r] * c.size
        cols += c.tolist()
        vals += rng.dirichlet(np.ones(c.size)).tolist()
    T = sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))
    traps = rng.random(S) < p_trap
    T = T.tolil()
    for s in np.flatnonzero(traps):
        for a in range(A):
            T.rows[s * A + a] = [int(s)]
            T.data[s * A + a] = [1.0]
    target = (rng.random(S) < 0.03) & ~traps
    target[0] = True
    return SparseGraph.from_transitions(T.tocsr(), A), target


def grid_graph(family: str, n: int, seed: int) -> tuple[SparseGraph, np.ndarray]:
    """``F a & G !o`` on a generated map as plain reachability (obstacles absorbing)."""
    options = {"maze": {"regions": 3, "obstacles": 0.05}, "open": {"density": 0.1}}
    world = generate_map(family, n, seed=seed, **options.get(family, {}))
    mdp = world.to_mdp()
    labels = mdp.labels if hasattr(mdp, "labels") else None
    a = np.array(["a" in set(lab) for lab in labels])
    o = np.array(["o" in set(lab) for lab in labels])
    T = mdp.transitions.tolil()
    A = mdp.n_actions
    for s in np.flatnonzero(o | a):
        for act in range(A):
            T.rows[s * A + act] = [int(s)]
            T.data[s * A + act] = [1.0]
    return SparseGraph.from_transitions(T.tocsr(), A), a


def bellman(graph: SparseGraph, x: np.ndarray) -> np.ndarray:
    """``Q`` ``(S, A)`` for values ``x``."""
    return (graph.T @ x).reshape(graph.n_states, graph.n_actions)


def warm_up_case(graph: SparseGraph, target: np.ndarray):
    positive, _, distance = attractor(graph, target, witness=False)
    prob1, sure = prob1_max(graph, target, positive=positive)
    maybe = np.flatnonzero(positive & ~prob1)
    policy = R._initial_policy(graph, prob1, positive).astype(np.int64)
    policy[prob1 & ~target] = sure[prob1 & ~target]  # the almost-sure strategy there
    policy[policy < 0] = 0
    x = prob1.astype(np.float64)
    order = maybe[np.argsort(distance[maybe], kind="stable")].astype(np.int64)
    return maybe, policy, x, order, prob1


CASES = [("random", 600, 3, seed) for seed in range(4)] + [
    ("maze", 25, 4, 0), ("rooms", 24, 4, 1), ("open", 30, 4, 2)]


def case_graph(kind, size, A, seed):
    if kind == "random":
        return random_graph(np.random.default_rng(seed), size, A)
    return grid_graph(kind, size, seed)


@requires_kernels
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}-{c[3]}")
@pytest.mark.parametrize("max_sweeps,full_every", [(1, 1), (5, 1), (1000, 1), (7, 4),
                                                  (1000, 4)])
def test_warm_up_keeps_policy_proper_and_below_pmax(case, max_sweeps, full_every):
    graph, target = case_graph(*case)
    maybe, policy, x, order, prob1 = warm_up_case(graph, target)
    assert maybe.size > 100
    ref = R.max_reachability(graph, target)
    sweeps, switches = gauss_seidel_mpi(graph.T.indptr, graph.T.indices, graph.T.data,
                                        graph.n_actions, order, policy, x, 1e-12, 1e-10,
                                        max_sweeps, full_every)
    assert 1 <= sweeps <= max_sweeps
    # x <= T_sigma x (the invariant), x <= Pmax, and the policy is proper: its exact values
    # are at least x
    q = bellman(graph, x)
    assert np.all(x[maybe] <= q[maybe, policy[maybe]] + 1e-14)
    assert np.all(x <= ref.values + 1e-12)
    values = R.evaluate_reachability(graph, policy, target)
    assert np.all(values[maybe] >= x[maybe] - 1e-10)
    assert np.all(values[maybe] > 0)
    assert np.all(values <= ref.values + 1e-10)


@requires_kernels
def test_bellman_sweeps_match_python_loop():
    graph, target = random_graph(np.random.default_rng(7), 400, 3)
    maybe, policy, x, order, prob1 = warm_up_case(graph, target)
    local = np.full(graph.n_states, -1, dtype=np.int64)
    local[maybe] = np.arange(maybe.size)
    values = prob1.astype(np.float64)
    B = R._Batch(graph, maybe, values, local)
    lorder = np.random.default_rng(1).permutation(maybe.size).astype(np.int64)
    y = np.zeros(maybe.size)
    gauss_seidel_bellman(B.Ti.indptr, B.Ti.indices, B.Ti.data, B.c, B.A, lorder, y, 3)
    ref = np.zeros(maybe.size)
    Ti = B.Ti.tocsr()
    m = maybe.size
    for _ in range(3):
        for i in lorder:
            best = ref[i]
            for a in range(B.A):
                r = a * m + i
                lo, hi = Ti.indptr[r], Ti.indptr[r + 1]
                best = max(best, B.c[r] + float(Ti.data[lo:hi] @ ref[Ti.indices[lo:hi]]))
            ref[i] = best
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-15)


@requires_kernels
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}-{c[3]}")
def test_solver_same_answer_with_and_without_kernels(case, monkeypatch):
    graph, target = case_graph(*case)
    compiled = R.max_reachability(graph, target, min_batch=300)
    monkeypatch.setitem(_compiled._STATE, "ok", False)
    plain = R.max_reachability(graph, target, min_batch=300)
    tol = compiled.error_bound + plain.error_bound + 1e-12
    np.testing.assert_allclose(compiled.values, plain.values, rtol=0, atol=tol)
    for res in (compiled, plain):
        achieved = R.evaluate_reachability(graph, res.policy, target)
        np.testing.assert_allclose(achieved, res.values, rtol=0, atol=tol + 1e-10)


def test_kernel_without_numba_names_the_extra(monkeypatch):
    monkeypatch.setitem(_compiled._STATE, "ok", False)
    k = _compiled.kernel(lambda x: x)
    with pytest.raises(RuntimeError, match=r"ltlrl\[fast\]"):
        k(1)


def test_small_problems_stay_on_numpy(monkeypatch):
    """Below ``MIN_ENTRIES`` stored entries :func:`ltlrl._compiled.use` says no without asking
    whether numba is there (so a small problem never imports it)."""
    monkeypatch.setattr(_compiled, "MIN_ENTRIES", 1000)
    monkeypatch.setitem(_compiled._STATE, "ok", True)
    assert _compiled.use(1000) and not _compiled.use(999)
    monkeypatch.setitem(_compiled._STATE, "ok", False)
    assert not _compiled.use(10**9)


def layered_graph(rng: np.random.Generator, S: int, A: int) -> SparseGraph:
    """Many strongly connected components: each state moves to one of the next few states
    and, rarely, back (cycles within short windows)."""
    rows, cols, vals = [], [], []
    for r in range(S * A):
        s = r // A
        c = np.unique(np.minimum(S - 1, s + rng.integers(0, 6, size=2)))
        if rng.random() < 0.15:
            c = np.unique(np.append(c, max(0, s - int(rng.integers(1, 4)))))
        rows += [r] * c.size
        cols += c.tolist()
        vals += rng.dirichlet(np.ones(c.size)).tolist()
    return SparseGraph.from_transitions(sp.csr_matrix((vals, (rows, cols)),
                                                      shape=(S * A, S)), A)


@requires_kernels
@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("min_batch", [1, 40, 300])
def test_topological_batches_same_as_scipy(seed, min_batch, monkeypatch):
    """The compiled SCC levelling (iterative Tarjan) gives exactly the numpy path's batches."""
    rng = np.random.default_rng(seed)
    graph = layered_graph(rng, 900, 2) if seed % 2 else random_graph(rng, 900, 3)[0]
    maybe = np.flatnonzero(rng.random(graph.n_states) < 0.8)
    local = np.full(graph.n_states, -1, dtype=np.int64)
    local[maybe] = np.arange(maybe.size)
    compiled = R._topological_batches(graph, maybe, local, min_batch)
    monkeypatch.setitem(_compiled._STATE, "ok", False)
    plain = R._topological_batches(graph, maybe, local, min_batch)
    assert len(compiled) == len(plain)
    if seed % 2 and min_batch == 1:
        assert len(plain) > 5  # the layered graphs have many levels
    for a, b in zip(compiled, plain):
        np.testing.assert_array_equal(a, b)


STORM_TASKS = [
    # (ltlrl spec, semantics, Storm formula): as in benchmarks/bench_planning_families.py
    ("F a & G !o", "finite", "!o U (a & !o)"),
    ("(F(a & F c) | F(b & F c)) & G !o", "finite",
     "(!o U (a & !o & (!o U (c & !o)))) | (!o U (b & !o & (!o U (c & !o))))"),
    ("!o U (b & X !o)", "infinite", "!o U (b & X !o)"),
    ("G F a & G F b", "infinite", "G F a & G F b"),
]


@requires_kernels
@pytest.mark.requires_storm
@pytest.mark.parametrize("family,seed", [("open", 3), ("rooms", 4), ("maze", 5)])
@pytest.mark.parametrize("task", STORM_TASKS, ids=lambda t: t[0])
def test_compiled_pipeline_against_storm(family, seed, task):
    """The whole compiled pipeline (product, graph searches, warm-up, evaluation without a
    factorisation, batches) on generated maps it was not tuned on, against Storm (its
    topological solver at absolute precision 1e-12, as in the benchmarks; its sound engine
    does not finish on these slippery grids): the initial state's Pmax to 1e-9."""
    from ltlrl.product import max_satisfaction
    from ltlrl.product.storm import storm_pmax, to_stormpy

    spec, semantics, formula = task
    options = {"maze": {"regions": 3, "obstacles": 0.05}, "open": {"density": 0.1}}
    mdp = generate_map(family, 40, seed=seed, **options.get(family, {})).to_mdp()
    sat = max_satisfaction(mdp, spec, semantics=semantics)
    ref = float(storm_pmax(to_stormpy(mdp), formula))
    assert abs(sat.probability - ref) <= 1e-9
    assert sat.error_bound < 1e-8


@requires_kernels
def test_evaluation_without_factorisation_used_and_falls_back(monkeypatch):
    """On an easy batch the first evaluation needs no factorisation; when its bound cannot be
    reached (an impossible ``ITER_BOUND``) the solver factorises and gives the same values."""
    graph, target = grid_graph("rooms", 30, 1)
    calls = []
    real = R._evaluate_iterative

    def spy(*args):
        out = real(*args)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(R, "_evaluate_iterative", spy)
    easy = R.max_reachability(graph, target)
    assert calls and all(calls) and easy.factorisations == 0
    calls.clear()
    monkeypatch.setattr(R, "ITER_BOUND", 0.0)
    hard = R.max_reachability(graph, target)
    assert calls and not any(calls) and hard.factorisations >= 1
    tol = easy.error_bound + hard.error_bound + 1e-12
    np.testing.assert_allclose(easy.values, hard.values, rtol=0, atol=tol)


@pytest.mark.requires_storm
def test_storm_exact_engine_refuses_a_float_model():
    from ltlrl.product.storm import storm_pmax, to_stormpy

    mdp = generate_map("open", 5, seed=0).to_mdp()
    with pytest.raises(ValueError, match="rational"):
        storm_pmax(to_stormpy(mdp), "F a", engine="exact")
