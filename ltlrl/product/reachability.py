"""Maximal reachability probabilities on sparse MDPs, solved exactly by policy iteration.

``Pmax(F target)`` is the least fixpoint of the Bellman operator
``v(s) = max_a sum_s' P(s'|s,a) v(s')`` with ``v = 1`` on the target (Baier & Katoen Ch. 10;
thesis Sec. 2.2 for value and policy iteration). The solver

1. precomputes the states with ``Pmax = 0`` (Prob0A: no path to the target) and
   ``Pmax = 1`` (Prob1E, with an almost-sure reaching strategy);
2. cuts the remaining *maybe* states into strongly connected components, levelled
   topologically, and solves them batch by batch (like Storm's topological solver), the
   values of later batches being final;
3. in each batch runs policy iteration (thesis Sec. 2.2, "Policy Iteration"): policy
   evaluation is a sparse linear solve ``(I - P_sigma) x = b`` (sparse LU,
   :func:`scipy.sparse.linalg.splu`; a Sherman-Morrison-Woodbury update of the last LU when
   only a few actions changed); policy improvement switches an action only on a strict
   improvement. A few rounds of monotone *modified* policy iteration (cheap approximate
   evaluations by sweeps, Puterman Sec. 6.5) first bring the policy close to optimal, so that
   usually a single factorisation per batch remains.

Why this is sound and exact: the initial policy moves closer to the ``Pmax = 1`` states with
positive probability from every maybe state (backward BFS witness), so it leaves the maybe
states almost surely ("proper") and the linear system is non-singular. A strict-improvement
step keeps a policy proper (a closed class of the new policy inside the maybe states would,
averaged over its stationary distribution, contradict the strict improvement of one of its
states); the same argument holds for the modified rounds because their values ``x`` satisfy
``x <= T_sigma x``. Policy values increase monotonically, so the loop terminates after finitely
many steps at a policy whose value ``v`` is a fixpoint of the Bellman operator. Since ``v`` is
achieved, ``v <= Pmax``; since the least fixpoint is ``Pmax``, ``v >= Pmax``. Hence ``v =
Pmax`` and the final policy is optimal; there is no "iterate until the change is small" (the
modified rounds only choose the starting policy; the exact loop decides).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from scipy.sparse.csgraph import connected_components

from .graph import SparseGraph, attractor, gather_rows, prob1_max

__all__ = ["ReachabilityResult", "max_reachability", "evaluate_reachability",
           "BoundedReachabilityResult", "max_bounded_reachability",
           "evaluate_bounded_reachability", "check_horizon", "action_dtype"]

#: A policy switch needs an improvement of more than this (guards against round-off cycles).
IMPROVEMENT_TOLERANCE = 1e-12
#: A policy-iteration step whose values increase by no more than this anywhere is round-off
#: (a genuine switch with improvement ``d`` raises the value of its state by at least ``d``).
NOISE_LEVEL = 1e-11
#: Policy-iteration steps that change at most this many actions of a batch reuse the last
#: LU factorisation (Sherman-Morrison-Woodbury), see ``_BatchSolver``.
WOODBURY_MAX_ROWS = 32
#: Modified policy iteration before the exact loop (``_modified_policy_iteration``).
#: ``MPI_ROUNDS`` rounds at most, each with ``max(MPI_SWEEPS, sqrt(batch size) / 2)``
#: evaluation sweeps; stop when at most ``MPI_STOP_FRACTION`` of the batch switches.
MPI_ROUNDS = 50
MPI_SWEEPS = 20
MPI_STOP_FRACTION = 0.002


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
    M, b = _policy_matrix(graph, states, policy, values, local)
    return (sp.identity(states.size, format="csr") - M).tocsc(), b


def _policy_matrix(graph: SparseGraph, states: np.ndarray, policy: np.ndarray,
                   values: np.ndarray, local: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(P_sigma[B, B], P_sigma[B, not B] values)`` as CSR and a vector."""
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
    counts = np.bincount(owner[inner], minlength=m)
    indptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    # entries come row by row (owner is sorted), so CSR can be formed directly
    M = sp.csr_matrix((vals[inner], local[cols[inner]], indptr), shape=(m, m))
    return M, b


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


class _BatchSolver:
    """Exact policy evaluation on one batch, reusing a factorisation when few rows change.

    Policy iteration ends with steps that switch a handful of actions. The new system
    ``A1 = A0 + U V^T`` then differs from the factorised ``A0`` in ``k`` rows only, and the
    Sherman-Morrison-Woodbury identity solves it with ``k + 1`` solves of the old LU and a
    ``k x k`` dense system. The answer is used only if its residual is at round-off level;
    otherwise (or when more than ``WOODBURY_MAX_ROWS`` rows changed) the system is
    factorised afresh.
    """

    def __init__(self, graph: SparseGraph, batch: np.ndarray, local: np.ndarray) -> None:
        self.graph, self.batch, self.local = graph, batch, local
        self.base = None  # (lu, A0 as CSR, the policy A0 belongs to)
        self.factorisations = 0

    def solve(self, policy: np.ndarray, values: np.ndarray) -> np.ndarray:
        system, b = _policy_system(self.graph, self.batch, policy, values, self.local)
        x = None
        if self.base is not None:
            lu, A0, pol0 = self.base
            changed = np.flatnonzero(policy[self.batch] != pol0)
            if changed.size == 0:
                x = lu.solve(b)
            elif changed.size <= WOODBURY_MAX_ROWS:
                x = self._woodbury(lu, A0, system, b, changed)
        if x is None:
            lu = _factor(system)
            self.factorisations += 1
            self.base = (lu, system.tocsr(), policy[self.batch].copy())
            x = lu.solve(b)
        x = np.atleast_1d(np.asarray(x, dtype=np.float64))
        if not np.all(np.isfinite(x)):  # cannot happen for a proper policy
            raise RuntimeError("policy evaluation produced non-finite values (improper policy)")
        return np.clip(x, 0.0, 1.0)

    @staticmethod
    def _woodbury(lu, A0: sp.csr_matrix, system: sp.csc_matrix, b: np.ndarray,
                  changed: np.ndarray) -> np.ndarray | None:
        m, k = system.shape[0], changed.size
        A1 = system.tocsr()
        D = (A1[changed] - A0[changed]).toarray()          # V^T, (k, m)
        U = np.zeros((m, k))
        U[changed, np.arange(k)] = 1.0
        Z = lu.solve(U)                                     # A0^{-1} U, (m, k)
        y = lu.solve(b)
        C = np.eye(k) + D @ Z
        try:
            x = y - Z @ np.linalg.solve(C, D @ y)
        except np.linalg.LinAlgError:
            return None
        scale = max(1.0, float(np.abs(b).max(initial=0.0)))
        if not np.all(np.isfinite(x)) or np.abs(A1 @ x - b).max() > 1e-14 * scale:
            return None
        return x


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


def _modified_policy_iteration(graph: SparseGraph, batch: np.ndarray, T_batch: sp.csr_matrix,
                               policy: np.ndarray, values: np.ndarray,
                               local: np.ndarray) -> None:
    """Cheap rounds before exact policy iteration (monotone modified policy iteration).

    Each round evaluates the current policy approximately by a few sweeps
    ``x <- P_sigma x + b`` started from the previous ``x`` and switches actions that are
    strictly better for ``x``. Started from ``x = 0`` (so ``x <= T_sigma x``), the sweeps
    increase ``x`` monotonically and ``x <= T_sigma' x`` holds after every switch, so, exactly
    as for policy iteration, a closed class of a new policy inside the batch would contradict
    a strict improvement: every policy stays proper. ``x`` stays a lower bound of the policy
    values. Only the starting policy of the exact policy iteration changes (and its
    optimality check decides); the rounds stop when few actions switch.
    """
    A = graph.n_actions
    m = batch.size
    idx = np.arange(m)
    x = values[batch].copy()
    full = values.copy()
    sweeps = max(MPI_SWEEPS, int(np.sqrt(m) / 2))
    for _ in range(MPI_ROUNDS):
        M, b = _policy_matrix(graph, batch, policy, values, local)
        for _ in range(sweeps):
            y = M @ x
            y += b
            np.maximum(y, x, out=x)
        full[batch] = x
        q = (T_batch @ full).reshape(m, A)
        best = q.argmax(axis=1)
        better = q[idx, best] > q[idx, policy[batch]] + IMPROVEMENT_TOLERANCE
        n_better = int(better.sum())
        policy[batch[better]] = best[better]
        if n_better <= MPI_STOP_FRACTION * m:
            break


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
        local[maybe_states] = -1
        T = graph.T
        for batch in batches:
            local[batch] = np.arange(batch.size)
            rows = (batch[:, None] * A + np.arange(A)[None, :]).ravel()
            T_batch = T[rows]
            idx = np.arange(batch.size)
            if MPI_ROUNDS:
                _modified_policy_iteration(graph, batch, T_batch, policy, values, local)
            steps = 0
            pure = False  # was the last switch a plain policy-iteration step?
            solver = _BatchSolver(graph, batch, local)
            while True:
                steps += 1
                previous = values[batch]
                values[batch] = solver.solve(policy, values)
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
            local[batch] = -1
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


# ---------------------------------------------------------------- step-bounded reachability


def check_horizon(horizon: object) -> int:
    """``horizon`` as an ``int`` if it is a positive integer (a number of steps), else a
    ``ValueError`` naming what was given (``0``, negative numbers, floats such as ``3.0`` and
    ``bool`` are refused)."""
    if isinstance(horizon, (bool, np.bool_)) or not isinstance(horizon, (int, np.integer)):
        raise ValueError(f"Expected horizon to be a positive int (a number of steps), got "
                         f"{horizon!r} of type {type(horizon).__name__}")
    if horizon < 1:
        raise ValueError(f"Expected horizon to be a positive int (a number of steps), got "
                         f"{int(horizon)}")
    return int(horizon)


def action_dtype(n_actions: int) -> np.dtype:
    """The smallest signed integer dtype holding the actions ``0..n_actions-1`` (``int8`` up
    to 127 actions): the dtype of time-dependent policies ``(T, S)``, which can be large."""
    for dtype in (np.int8, np.int16, np.int32):
        if n_actions - 1 <= np.iinfo(dtype).max:
            return np.dtype(dtype)
    return np.dtype(np.int64)


@dataclass(frozen=True, eq=False)
class BoundedReachabilityResult:
    """Result of :func:`max_bounded_reachability`.

    Attributes:
        values: float ``(S,)``: ``Pmax(F<=T target)`` from each state at step 0.
        policy: int ``(T, S)`` (dtype :func:`action_dtype`): row ``t`` is an optimal action at
            step ``t``, i.e. with ``T - t`` steps left; ``0`` where every action is as good
            (target, and states that cannot reach the target in time).
        prob0: bool ``(S,)``: the states that cannot reach the target at all (value 0 for
            every horizon).
        horizon: ``T``.
    """

    values: np.ndarray
    policy: np.ndarray
    prob0: np.ndarray
    horizon: int


def _bounded_backward(graph: SparseGraph, target: np.ndarray, active: np.ndarray,
                      horizon: int, choose) -> np.ndarray:
    """Backward induction on the ``m`` non-target states ``active`` that can reach ``target``.

    For ``k = 1..T`` steps left, ``Q`` ``(m, A)`` holds ``sum_s' P(s'|s,a) v_{k-1}(s')`` and
    ``choose(t, Q)`` (``t = T - k``: the step) returns the new values ``(m,)`` of ``active``;
    the target keeps value 1 and every other state 0. Returns ``v_T`` ``(S,)``.
    """
    A = graph.n_actions
    values = target.astype(np.float64)
    m = active.size
    if m == 0:
        return values
    rows = (active[:, None] * A + np.arange(A)[None, :]).ravel()
    P = graph.T[rows]                    # (m*A, S) CSR: the choices of the active states
    for k in range(1, horizon + 1):
        q = (P @ values).reshape(m, A)   # from v_{k-1}; assigned only after the product
        values[active] = choose(horizon - k, q)
    np.clip(values, 0.0, 1.0, out=values)
    return values


def _target_and_active(graph: SparseGraph, target: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(target, positive, active)``: the checked mask, the states that can reach it
    (:func:`~ltlrl.product.graph.attractor`) and the non-target ones among them."""
    S = graph.n_states
    target = np.asarray(target, dtype=bool)
    if target.shape != (S,):
        raise ValueError(f"Expected a target mask of shape ({S},), got {target.shape}")
    positive, _, _ = attractor(graph, target)
    return target, positive, np.flatnonzero(positive & ~target)


def max_bounded_reachability(graph: SparseGraph, target: np.ndarray, horizon: int
                             ) -> BoundedReachabilityResult:
    """``Pmax(F<=T target)`` for ``T = horizon`` and an optimal time-dependent policy.

    Finite-horizon backward induction (see the module docstring): ``T`` sparse matrix-vector
    products of the active rows of the CSR ``(S*A, S)`` transition matrix (row ``s*A + a``)
    with the current values, each followed by a max over actions (ties: the lowest action).

    Args:
        graph: :class:`~ltlrl.product.graph.SparseGraph` of the MDP (``S`` states, ``A``
            actions).
        target: bool ``(S,)``.
        horizon: ``T``, a positive int (:func:`check_horizon`).
    """
    horizon = check_horizon(horizon)
    target, positive, active = _target_and_active(graph, target)
    policy = np.zeros((horizon, graph.n_states), dtype=action_dtype(graph.n_actions))

    def best(t: int, q: np.ndarray) -> np.ndarray:
        a = q.argmax(axis=1)
        policy[t, active] = a
        return q[np.arange(q.shape[0]), a]

    values = _bounded_backward(graph, target, active, horizon, best)
    return BoundedReachabilityResult(values=values, policy=policy, prob0=~positive,
                                     horizon=horizon)


def _check_time_policy(policy: np.ndarray, S: int, A: int) -> np.ndarray:
    """A ``(T, S)`` int or ``(T, S, A)`` stochastic policy, checked; a broadcast stationary
    policy (stride 0 over time) is checked through its first row only."""
    policy = np.asarray(policy)
    if policy.ndim not in (2, 3) or policy.shape[1:] not in ((S,), (S, A)) or \
            policy.shape[0] < 1:
        raise ValueError(f"Expected a policy of shape (T, {S}) or (T, {S}, {A}) with T >= 1, "
                         f"got {policy.shape}")
    rows = policy[:1] if policy.strides[0] == 0 else policy
    if policy.ndim == 2:
        if not np.issubdtype(policy.dtype, np.integer):
            raise ValueError(f"Expected integer actions in a (T, {S}) policy, got dtype "
                             f"{policy.dtype}")
        if rows.min() < 0 or rows.max() >= A:
            raise ValueError(f"Expected actions in [0, {A}), got values in "
                             f"[{rows.min()}, {rows.max()}]")
        return policy
    if not np.issubdtype(policy.dtype, np.floating) and \
            not np.issubdtype(policy.dtype, np.integer):
        raise ValueError(f"Expected action probabilities, got dtype {policy.dtype}")
    if not np.all(np.isfinite(rows)) or rows.min() < 0:
        raise ValueError("Expected non-negative finite action probabilities")
    sums = rows.sum(axis=2)
    bad = np.abs(sums - 1.0) > 1e-9
    if bad.any():
        t, s = (int(x[0]) for x in np.nonzero(bad))
        raise ValueError(f"Expected the action probabilities of every state to sum to 1, got "
                         f"{sums[t, s]!r} for state {s}")
    return policy


def evaluate_bounded_reachability(graph: SparseGraph, policy: np.ndarray, target: np.ndarray
                                  ) -> np.ndarray:
    """Probability of reaching ``target`` within ``T`` steps under a time-dependent policy.

    Args:
        graph: :class:`~ltlrl.product.graph.SparseGraph` (``S`` states, ``A`` actions).
        policy: int ``(T, S)`` (row ``t``: the action at step ``t``, i.e. with ``T - t`` steps
            left) or float ``(T, S, A)`` (row ``t``: a distribution over the actions of each
            state at step ``t``; rows sum to 1). ``T`` is the horizon. A stationary policy is
            ``np.broadcast_to(pi, (T,) + pi.shape)`` (no copy, checked once).
        target: bool ``(S,)``.

    Returns:
        float ``(S,)``: the probability from each state at step 0 (the backward recursion of
        :func:`max_bounded_reachability` with the policy's actions instead of the max).
    """
    S, A = graph.n_states, graph.n_actions
    policy = _check_time_policy(policy, S, A)
    target, _, active = _target_and_active(graph, target)
    idx = np.arange(active.size)
    if policy.ndim == 2:
        def follow(t: int, q: np.ndarray) -> np.ndarray:
            return q[idx, policy[t, active]]
    else:
        def follow(t: int, q: np.ndarray) -> np.ndarray:
            return np.einsum("ma,ma->m", q, policy[t, active])
    return _bounded_backward(graph, target, active, policy.shape[0], follow)
