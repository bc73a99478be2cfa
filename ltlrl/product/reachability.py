"""Maximal reachability probabilities on sparse MDPs, solved exactly by policy iteration.

``Pmax(F target)`` is the least fixpoint of the Bellman operator
``v(s) = max_a sum_s' P(s'|s,a) v(s')`` with ``v = 1`` on the target (Baier & Katoen Thm.
10.100; thesis Sec. 2.2 for value and policy iteration). The solver

1. precomputes the states with ``Pmax = 0`` (Prob0A: no path to the target) and
   ``Pmax = 1`` (Prob1E, with an almost-sure reaching strategy);
2. on the remaining *maybe* states runs policy iteration (thesis Sec. 2.2, "Policy
   Iteration"): policy evaluation is a sparse linear solve
   ``(I - P_sigma) x = P_sigma 1_{prob1}`` (sparse LU, :func:`scipy.sparse.linalg.splu`), policy
   improvement switches an action only on a strict improvement.

Why this is sound and exact: the initial policy moves closer to the ``Pmax = 1`` states with
positive probability from every maybe state (backward BFS witness), so it leaves the maybe
states almost surely ("proper") and the linear system is non-singular. A strict-improvement
step keeps a policy proper (a closed class of the new policy inside the maybe states would,
averaged over its stationary distribution, contradict the strict improvement of one of its
states). Policy values increase monotonically, so the loop terminates after finitely many
steps at a policy whose value ``v`` is a fixpoint of the Bellman operator. Since ``v`` is
achieved, ``v <= Pmax``; since the least fixpoint is ``Pmax``, ``v >= Pmax``. Hence ``v =
Pmax`` and the final policy is optimal; there is no "iterate until the change is small".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from scipy.sparse.csgraph import connected_components

from .graph import SparseGraph, attractor, gather_rows, prob1_max

__all__ = ["ReachabilityResult", "max_reachability", "evaluate_reachability"]

#: A policy switch needs an improvement of more than this (guards against round-off cycles).
IMPROVEMENT_TOLERANCE = 1e-12
#: A policy-iteration step whose values increase by no more than this anywhere is round-off
#: (a genuine switch with improvement ``d`` raises the value of its state by at least ``d``).
NOISE_LEVEL = 1e-11


@dataclass(frozen=True)
class ReachabilityResult:
    """``values`` ``(S,)`` = ``Pmax(F target)`` from each state; ``policy`` ``(S,)`` an optimal
    memoryless action per state (``0`` where every action is as good: target, ``Pmax = 0``);
    ``prob0``/``prob1`` the precomputed masks; ``iterations`` the policy-iteration steps."""

    values: np.ndarray
    policy: np.ndarray
    prob0: np.ndarray
    prob1: np.ndarray
    iterations: int


def _policy_system(graph: SparseGraph, states: np.ndarray, policy: np.ndarray,
                   values: np.ndarray, local: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """``(I - P_sigma[B, B], P_sigma[B, not B] values)`` for the states ``B`` (``local`` maps
    them to ``0..m-1`` and everything else to ``-1``)."""
    T = graph.T
    A = graph.n_actions
    m = states.size
    rows = states * A + policy[states]
    pos, owner = gather_rows(T.indptr, rows)
    cols = T.indices[pos]
    vals = T.data[pos]
    inner = local[cols] >= 0
    outer = ~inner
    b = np.bincount(owner[outer], weights=vals[outer] * values[cols[outer]], minlength=m)
    M = sp.csr_matrix((vals[inner], (owner[inner], local[cols[inner]])), shape=(m, m))
    return (sp.identity(m, format="csr") - M).tocsc(), b


def _factor(system: sp.csc_matrix):
    # I - P_sigma of a proper policy is a non-singular M-matrix: LU without pivoting exists
    # and is stable, so keep the diagonal pivots (DiagPivotThresh=0) and order for them with
    # minimum degree on A^T + A, which suits the (nearly) structurally symmetric systems of
    # MDPs with reversible moves better than the default COLAMD.
    return spla.splu(system, permc_spec="MMD_AT_PLUS_A",
                     options={"SymmetricMode": True, "DiagPivotThresh": 0.0})


def _solve_policy(graph: SparseGraph, states: np.ndarray, policy: np.ndarray,
                  values: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Values of ``states`` under ``policy`` given the (fixed) ``values`` of all other states.

    Solves ``(I - P_sigma[B, B]) x = P_sigma[B, not B] values`` with a sparse LU
    (:func:`scipy.sparse.linalg.splu`).
    """
    system, b = _policy_system(graph, states, policy, values, local)
    x = np.atleast_1d(np.asarray(_factor(system).solve(b), dtype=np.float64))
    if not np.all(np.isfinite(x)):  # cannot happen for a proper policy
        raise RuntimeError("policy evaluation produced non-finite values (improper policy)")
    return np.clip(x, 0.0, 1.0)


def _topological_batches(graph: SparseGraph, maybe_states: np.ndarray, local: np.ndarray,
                         min_batch: int) -> list[np.ndarray]:
    """Maybe states grouped into batches that can be solved one after the other.

    Strongly connected components of the maybe states (all choices), levelled by the longest
    path to a bottom component in the condensation (level 0 first); consecutive levels are
    merged until a batch holds ``min_batch`` states. Every choice of a batch leads only into
    the batch itself, earlier batches or the precomputed states.
    """
    T, A = graph.T, graph.n_actions
    m = maybe_states.size
    rows = (maybe_states[:, None] * A + np.arange(A)[None, :]).ravel()
    pos, owner = gather_rows(T.indptr, rows)
    dst = local[T.indices[pos]]
    src = owner // A
    inner = dst >= 0
    src, dst = src[inner], dst[inner]
    G = sp.csr_matrix((np.ones(src.size, dtype=np.int8), (src, dst)), shape=(m, m))
    n_scc, scc = connected_components(G, directed=True, connection="strong")
    if n_scc == 1:
        return [maybe_states]
    ea, eb = scc[src], scc[dst]
    cross = ea != eb
    code = np.unique(ea[cross] * n_scc + eb[cross])
    ea, eb = code // n_scc, code % n_scc
    outdeg = np.bincount(ea, minlength=n_scc)
    preds = sp.csr_matrix((np.ones(ea.size, dtype=np.int8), (eb, ea)), shape=(n_scc, n_scc))
    level = np.full(n_scc, -1, dtype=np.int64)
    frontier = np.flatnonzero(outdeg == 0)
    lv = 0
    while frontier.size:
        level[frontier] = lv
        ppos, _ = gather_rows(preds.indptr, frontier)
        p = preds.indices[ppos]
        outdeg -= np.bincount(p, minlength=n_scc)
        p = np.unique(p)
        frontier = p[(outdeg[p] == 0) & (level[p] < 0)]
        lv += 1
    state_level = level[scc]
    order = np.argsort(state_level, kind="stable")
    sizes = np.bincount(state_level, minlength=lv)
    batches = []
    start = acc = 0
    for size in sizes.tolist():
        acc += size
        if acc - start >= min_batch:
            batches.append(maybe_states[order[start:acc]])
            start = acc
    if acc > start:
        batches.append(maybe_states[order[start:acc]])
    return batches


def _initial_policy(graph: SparseGraph, prob1: np.ndarray, positive: np.ndarray
                    ) -> np.ndarray:
    """A proper starting policy for policy iteration: backward BFS from the ``Pmax = 1``
    states, first through choices that cannot fall into a ``Pmax = 0`` state, then through
    all choices for the states not reached that way. Every maybe state gets an action that
    moves closer with positive probability, so the maybe states are left almost surely."""
    safe_rows = graph.rows_inside(positive)
    reach1, act1, _ = attractor(graph, prob1, allowed=safe_rows, states=positive, greedy=True)
    _, act2, _ = attractor(graph, reach1, states=positive, greedy=True)
    return np.where(reach1, act1, act2)


def max_reachability(graph: SparseGraph, target: np.ndarray, *, max_iter: int = 10_000,
                     min_batch: int = 2048) -> ReachabilityResult:
    """``Pmax(F target)`` and an optimal memoryless policy (see the module docstring).

    The maybe states are solved in topological order of their strongly connected components
    (batches of at least ``min_batch`` states, like Storm's topological solver), each batch by
    policy iteration given the final values of the batches it leads to.

    Args:
        graph: :class:`~ltlrl.product.graph.SparseGraph` of the MDP (``S`` states).
        target: bool ``(S,)``.
    """
    S, A = graph.n_states, graph.n_actions
    target = np.asarray(target, dtype=bool)
    if target.shape != (S,):
        raise ValueError(f"Expected a target mask of shape ({S},), got {target.shape}")
    positive, _, _ = attractor(graph, target)
    prob1, reach_action = prob1_max(graph, target, positive=positive)
    prob0 = ~positive
    maybe = positive & ~prob1
    values = np.zeros(S, dtype=np.float64)
    values[prob1] = 1.0
    policy = np.zeros(S, dtype=np.int64)
    sel = prob1 & ~target
    policy[sel] = reach_action[sel]
    iterations = 0
    if maybe.any():
        maybe_states = np.flatnonzero(maybe)
        # proper initial policy: move towards the Pmax = 1 states
        init_action = _initial_policy(graph, prob1, positive)
        policy[maybe_states] = init_action[maybe_states]
        local = np.full(S, -1, dtype=np.int64)
        local[maybe_states] = np.arange(maybe_states.size)
        batches = _topological_batches(graph, maybe_states, local, min_batch)
        T = graph.T
        for batch in batches:
            local[:] = -1
            local[batch] = np.arange(batch.size)
            rows = (batch[:, None] * A + np.arange(A)[None, :]).ravel()
            T_batch = T[rows]
            idx = np.arange(batch.size)
            steps = 0
            pure = False  # was the last switch a plain policy-iteration step?
            while True:
                steps += 1
                previous = values[batch]
                values[batch] = _solve_policy(graph, batch, policy, values, local)
                if pure and np.max(values[batch] - previous) <= NOISE_LEVEL:
                    break  # the last switches were round-off: values did not increase
                q = (T_batch @ values).reshape(batch.size, A)
                current = q[idx, policy[batch]]
                best = q.argmax(axis=1)
                better = q[idx, best] > current + IMPROVEMENT_TOLERANCE
                if not better.any() or steps >= max_iter:
                    break
                policy[batch[better]] = best[better]
                pure = True
            iterations = max(iterations, steps)
    return ReachabilityResult(values=values, policy=policy, prob0=prob0, prob1=prob1,
                              iterations=iterations)


def evaluate_reachability(graph: SparseGraph, policy: np.ndarray, target: np.ndarray
                          ) -> np.ndarray:
    """Probability of reaching ``target`` from each state under a memoryless ``policy``.

    Exact: states that cannot reach the target in the induced Markov chain get 0, the rest
    solve the (then non-singular) linear system.
    """
    S, A = graph.n_states, graph.n_actions
    target = np.asarray(target, dtype=bool)
    policy = np.asarray(policy, dtype=np.int64)
    allowed = np.zeros(S * A, dtype=bool)
    allowed[np.arange(S) * A + policy] = True
    reach, _, _ = attractor(graph, target, allowed=allowed)
    values = np.zeros(S, dtype=np.float64)
    values[target] = 1.0
    rest = np.flatnonzero(reach & ~target)
    if rest.size:
        local = np.full(S, -1, dtype=np.int64)
        local[rest] = np.arange(rest.size)
        values[rest] = _solve_policy(graph, rest, policy, values.copy(), local)
    return values
