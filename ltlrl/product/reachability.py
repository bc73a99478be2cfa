"""Maximal reachability probabilities on sparse MDPs, solved exactly by policy iteration.

``Pmax(F target)`` is the least fixpoint of the Bellman operator
``v(s) = max_a sum_s' P(s'|s,a) v(s')`` with ``v = 1`` on the target (Baier & Katoen Ch. 10;
thesis Sec. 2.2 for value and policy iteration). The solver

1. precomputes the states with ``Pmax = 0`` (Prob0A: no path to the target) and
   ``Pmax = 1`` (Prob1E, with an almost-sure reaching strategy);
2. cuts the remaining *maybe* states into strongly connected components, levelled
   topologically, and solves them batch by batch (like Storm's topological solver), the
   values of later batches being final;
3. in each batch, after a few cheap rounds of monotone *modified* policy iteration
   (approximate evaluations by sweeps from 0, Puterman Sec. 6.5) that choose the starting
   policy, runs *optimistic* policy iteration: policy evaluation is an exact sparse linear
   solve ``(I - P_sigma) x = b`` (sparse LU, :func:`scipy.sparse.linalg.splu`, one step of
   iterative refinement at the end); the improvement step first runs ``K`` Bellman sweeps
   ``y <- max(y, T y)`` from the exact values (``K`` chosen so that the sweeps cost about one
   factorisation) and switches the actions that are strictly better for ``y``, near-ties
   broken towards fewer expected steps. Plain policy iteration moves the "better route"
   front by a few cells per factorisation on grid-like models (an open field with scattered
   obstacles needed 25 steps per batch); the sweeps move it ``K`` cells. A sweep-chosen
   policy is kept only if it is proper, well conditioned and raises the values everywhere
   (one repair first: where it lowered values, the plain step's actions); otherwise the
   plain step is taken (and, after ``MAX_REJECTIONS``, only plain steps). A batch of at most
   ``SMALL_BATCH`` states skips the warm-up and the sweeps (plain policy iteration: on small
   models numpy's per-call cost, not the factorisations, dominates).

Why this is sound and exact: the initial policy moves closer to the ``Pmax = 1`` states with
positive probability from every maybe state (backward BFS witness), so it leaves the maybe
states almost surely ("proper") and the linear system is non-singular. A plain
strict-improvement step keeps a policy proper (a closed class of the new policy inside the
maybe states would, averaged over its stationary distribution, contradict the strict
improvement of one of its states); a step chosen from the sweeps is checked to be proper (every
state of the batch reaches an exit of the batch in the graph of the new policy) and replaced
by the plain step if not. The sweeps start from the values ``x`` of a policy and ``x <= T x``,
so ``y`` stays between ``x`` and ``Pmax``. The loop stops only at a policy whose exact values
``v`` admit no strict improvement, i.e. a fixpoint of the Bellman operator (up to
``IMPROVEMENT_TOLERANCE``). Since ``v`` is achieved, ``v <= Pmax``; since the least fixpoint
is ``Pmax``, ``v >= Pmax``. Hence ``v = Pmax`` and the final policy is optimal; there is no
"iterate until the change is small" (the sweeps only choose the next policy; the exact loop
decides). :attr:`ReachabilityResult.error_bound` bounds the round-off of the final linear
solves: ``max_s E[steps in the batch] * |b - (I - P_sigma) x|_inf`` plus the largest
improvement left below the tolerance times the same expected time, over all batches. (One
exception to exactness: should a plain step's system be numerically singular -- expected
steps beyond ``MAX_EXPECTED_STEPS`` -- the loop stops at the last policy, and the improvement
it leaves enters ``error_bound`` in the same way; not observed on the benchmark maps.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from scipy.sparse.csgraph import connected_components

from ltlrl._compiled import use as use_compiled

from .graph import SparseGraph, attractor, gather_rows, prob1_max

__all__ = ["ReachabilityResult", "max_reachability", "evaluate_reachability",
           "BoundedReachabilityResult", "max_bounded_reachability",
           "evaluate_bounded_reachability", "check_horizon", "action_dtype"]

#: A policy switch needs an improvement of more than this (guards against round-off cycles).
IMPROVEMENT_TOLERANCE = 1e-12
#: A policy-iteration step whose values increase by no more than this anywhere is round-off
#: (a genuine switch with improvement ``d`` raises the value of its state by at least ``d``).
NOISE_LEVEL = 1e-11
#: Bellman sweeps between two exact evaluations (optimistic policy iteration): about
#: ``SWEEP_COST_RATIO * flops(LU) / nnz(choices of the batch)`` sweeps -- a sweep costs a
#: product with the batch's choices, a factorisation about its multiply-adds
#: (``_lu_flops``) -- clipped to ``[MIN_SWEEPS, MAX_SWEEPS]``.
SWEEP_COST_RATIO = 2.0  # (4.0 before: the same factorisations, ~2x the sweeps)
MIN_SWEEPS = 10
MAX_SWEEPS = 400
#: Modified policy iteration before the first factorisation (``_warm_up``): a first round of
#: ``max(MPI_SWEEPS, MPI_FIRST_SWEEPS * sqrt(batch size))`` evaluation sweeps (long enough for
#: the values to cross the batch: its width on grid-like models), then rounds of
#: ``MPI_SWEEPS`` sweeps from the previous values; at most ``MPI_ROUNDS`` rounds; stop when at
#: most ``MPI_STOP_FRACTION`` of the batch switches. (Before: every round
#: ``max(20, sqrt(m) / 2)`` sweeps, 50 rounds; the long first round and short later rounds
#: need 2-3x fewer factorisations on the detour map: 12 -> 4 at 200x200.)
MPI_ROUNDS = 400
MPI_SWEEPS = 30
MPI_FIRST_SWEEPS = 2.0
MPI_STOP_FRACTION = 0.001
#: ... and at most this many sweeps in all (on a 240 000-state batch 50 rounds of 245 sweeps
#: cost 15 factorisations).
MPI_TOTAL_SWEEPS = 5000
#: Compiled warm-up (numba installed, :func:`_warm_up_compiled`): Gauss-Seidel sweeps until one
#: switches nothing and changes no value by more than this. (Chosen on the seed-0 maps at
#: 100x100: looser stops -- 1e-7 to 1e-4, with switches only for gains above 1e-9 to 1e-5 --
#: leave near-ties on the plateaus of values ~1 to the exact loop: 3 -> 38 factorisations on
#: rooms 100x100 thesis, 2.9x the time over 18 cells; no sweep limit by switch stability helped.)
GS_STOP_CHANGE = 1e-10
#: ... every ``GS_FULL_EVERY``-th sweep a full one (all actions, switches, the stop test), the
#: others policy sweeps (the current action's row only: 1/A of the work); at most
#: ``GS_MAX_SWEEPS`` sweeps.
GS_FULL_EVERY = 4
GS_MAX_SWEEPS = 5000
#: After the compiled warm-up the first evaluation is tried without a factorisation
#: (:func:`_evaluate_iterative`): Gauss-Seidel sweeps on the policy's chain in rounds of
#: ``ITER_SWEEPS``, at most ``ITER_MAX_SWEEPS`` in all, until the certified error is at most
#: ``ITER_BOUND`` (about what the factorisation's round-off bound is on these batches:
#: 1e-10 - 2e-9 at 100x100 - 200x200), giving up when a round shrinks it less than 4x; the
#: expected times are bounded once their residual is below ``ITER_TIME_RESIDUAL``. If the
#: policy then admits no improvement the batch is done, otherwise (or if the bound is not
#: reached) it is factorised as before.
ITER_SWEEPS = 16
ITER_MAX_SWEEPS = 192
ITER_BOUND = 1e-10
ITER_TIME_RESIDUAL = 0.9
#: A policy whose expected number of steps in a batch exceeds this is treated as numerically
#: improper (its linear system as singular): a sweep-chosen policy like that is replaced by
#: the plain policy-iteration step.
MAX_EXPECTED_STEPS = 1e9
#: A sweep-chosen switch needs an improvement (for the swept values) of more than this: near-ties
#: of values that the sweeps have not resolved can close near-cycles of huge expected time.
SWEEP_SWITCH_TOLERANCE = 1e-12
#: A sweep-chosen policy that lowers some values is repaired once (the plain step's actions
#: where it lowered them) before it is rejected.
REPAIR_CANDIDATES = True
#: A sweep-chosen policy whose longest expected time in the batch exceeds this multiple of the
#: current policy's is rejected as it is (no repair): it is nearly closed somewhere -- a
#: near-tie on a plateau of values ~1 that the sweeps resolved the wrong way. (Chosen on a
#: layout not used for the other settings, rooms 100x100 seed 1, thesis task: 24 -> 15
#: factorisations, each repaired candidate had ~1.6e6 expected steps against ~200; no change
#: on the other 44 cells at 100x100 or 24 at 200x200.)
CANDIDATE_TIME_RATIO = 100.0
#: A batch of at most this many states is solved by plain policy iteration (no warm-up, no
#: sweeps): its factorisations cost ~0.1 ms, the sweeps' numpy calls more (small models).
SMALL_BATCH = 256
#: After this many rejected sweep-chosen policies a batch continues with plain steps only.
MAX_REJECTIONS = 1


@dataclass(frozen=True)
class ReachabilityResult:
    """``values`` ``(S,)`` = ``Pmax(F target)`` from each state; ``policy`` ``(S,)`` an optimal
    memoryless action per state (``0`` where every action is as good: target, ``Pmax = 0``);
    ``prob0``/``prob1`` the precomputed masks; ``iterations`` the policy-iteration steps
    (the most over the batches); ``factorisations`` the sparse LU factorisations (all
    batches); ``error_bound`` a bound on ``|values - Pmax|`` from the round-off of the final
    linear solves (see the module docstring; ``0.0`` when there are no maybe states)."""

    values: np.ndarray
    policy: np.ndarray
    prob0: np.ndarray
    prob1: np.ndarray
    iterations: int
    factorisations: int = 0
    error_bound: float = 0.0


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
    if m <= min_batch:  # every level would be merged into one batch anyway
        return [maybe_states]
    if use_compiled(T.nnz):
        from ._reach_kernels import scc_levels

        state_level = scc_levels(T.indptr, T.indices, A, maybe_states, local)
        return _merge_levels(maybe_states, state_level, min_batch)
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
    return _merge_levels(maybe_states, level[scc], min_batch)


def _merge_levels(maybe_states: np.ndarray, state_level: np.ndarray, min_batch: int
                  ) -> list[np.ndarray]:
    """The maybe states by increasing level, consecutive levels merged until a batch holds
    ``min_batch`` states (states of one level in their order in ``maybe_states``)."""
    order = np.argsort(state_level, kind="stable")
    sizes = np.bincount(state_level)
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


class _Batch:
    """One batch of maybe states with the values outside it fixed.

    ``Ti`` CSR ``(A*m, m)``, action-major: row ``a*m + i`` is the choice ``a`` of the
    ``i``-th state of the batch, restricted to successors inside the batch (action-major so
    that the max over actions reduces contiguous rows); ``c`` ``(A*m,)``: the probability
    mass each choice sends outside, weighted by the (final) values there; ``exits`` bool
    ``(A*m,)``: choices with a successor outside the batch.
    """

    def __init__(self, graph: SparseGraph, batch: np.ndarray, values: np.ndarray,
                 local: np.ndarray) -> None:
        A = graph.n_actions
        m = batch.size
        self.m, self.A, self.batch = m, A, batch
        rows = (np.arange(A)[:, None] + batch[None, :] * A).ravel()
        T = graph.T
        pos, owner = gather_rows(T.indptr, rows)
        cols = T.indices[pos]
        vals = T.data[pos]
        loc = local[cols]
        inner = loc >= 0
        outer = ~inner
        self.c = np.bincount(owner[outer], weights=vals[outer] * values[cols[outer]],
                             minlength=m * A)
        self.exits = np.bincount(owner[outer], minlength=m * A) > 0
        counts = np.bincount(owner[inner], minlength=m * A)
        indptr = np.zeros(m * A + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        self.Ti = sp.csr_matrix((vals[inner], loc[inner], indptr), shape=(m * A, m))
        self.idx = np.arange(m)

    def q(self, x: np.ndarray) -> np.ndarray:
        """Q-values ``(m, A)`` (a transposed view) for batch values ``x`` ``(m,)``."""
        q = self.Ti @ x
        q += self.c
        return q.reshape(self.A, self.m).T

    def q_time(self, t: np.ndarray) -> np.ndarray:
        """Expected steps left in the batch after each choice ``(m, A)``, given the expected
        steps ``t`` ``(m,)`` of the states (``1 + P t`` without the exits' zero)."""
        q = self.Ti @ t
        return q.reshape(self.A, self.m).T

    def bellman(self, x: np.ndarray) -> np.ndarray:
        """``max_a Q(x)`` ``(m,)``: one Bellman sweep."""
        q = self.Ti @ x
        q += self.c
        return np.max(q.reshape(self.A, self.m), axis=0)

    def _rows(self, pol: np.ndarray) -> np.ndarray:
        return pol * self.m + self.idx

    def system(self, pol: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
        """``(I - P_sigma[B, B], P_sigma[B, not B] values)`` for local actions ``pol``."""
        rows = self._rows(pol)
        M = self.Ti[rows]
        return (sp.identity(self.m, format="csr") - M).tocsc(), self.c[rows]

    def proper(self, pol: np.ndarray) -> bool:
        """Whether every state of the batch reaches an exit under ``pol`` (graph search)."""
        rows = self._rows(pol)
        Mt = self.Ti[rows].T.tocsr()  # row j: the predecessors of j under pol
        reached = self.exits[rows].copy()
        frontier = np.flatnonzero(reached)
        while frontier.size:
            prev = Mt.indices[gather_rows(Mt.indptr, frontier)[0]]
            prev = np.unique(prev[~reached[prev]])
            reached[prev] = True
            frontier = prev
        return bool(reached.all())


def _lu_flops(lu) -> float:
    """Multiply-adds of the factorisation ``lu``, ``sum_k nnz(L[:, k]) * nnz(U[k, :])``: a
    deterministic measure of its cost (the time of SuperLU grows with it, not with the fill)."""
    col_l = np.diff(lu.L.tocsc().indptr).astype(np.float64)
    row_u = np.diff(lu.U.tocsr().indptr).astype(np.float64)
    return float(col_l @ row_u)


def _evaluate(B: _Batch, pol: np.ndarray):
    """Exact evaluation of local policy ``pol``: ``(x, t, lu, system, b)`` with ``x`` the
    values and ``t`` the expected number of steps in the batch (``(I - P_sigma) t = 1``),
    or ``None`` if the system is numerically singular (``t`` not finite, below 1, or
    beyond ``MAX_EXPECTED_STEPS``)."""
    system, b = B.system(pol)
    lu = _factor(system)
    sol = np.asarray(lu.solve(np.column_stack([b, np.ones(B.m)])), dtype=np.float64)
    x, t = sol[:, 0], sol[:, 1]
    if not (np.all(np.isfinite(sol)) and t.min() >= 1.0 - 1e-9
            and t.max() <= MAX_EXPECTED_STEPS):
        return None
    return np.clip(x, 0.0, 1.0), t, lu, system, b


def _warm_up_compiled(graph: SparseGraph, batch: np.ndarray, policy: np.ndarray,
                      values: np.ndarray, local_order: np.ndarray) -> np.ndarray:
    """:func:`_warm_up` by compiled Gauss-Seidel sweeps on the MDP's own rows
    (:func:`~ltlrl.product._reach_kernels.gauss_seidel_mpi`; the same invariant: the policy
    stays proper, ``x <= T_sigma x``): the states ``batch[local_order]`` are visited nearest
    to the target first, so one sweep carries the values across the batch; every
    ``GS_FULL_EVERY``-th sweep is a full one; stops when a full sweep switches nothing and
    changes no value by more than ``GS_STOP_CHANGE``, or after ``GS_MAX_SWEEPS`` sweeps.
    Returns the batch's new actions ``(m,)``."""
    from ._reach_kernels import gauss_seidel_mpi

    T, A = graph.T, graph.n_actions
    # in place on the solver's arrays (no copy per batch): the batch's entries of ``values``
    # (still 0) and ``policy`` are overwritten when the batch is solved
    pol = policy if policy.dtype == np.int64 else policy.astype(np.int64)
    values[batch] = 0.0
    gauss_seidel_mpi(T.indptr, T.indices, T.data, A, batch[local_order], pol, values,
                     IMPROVEMENT_TOLERANCE, GS_STOP_CHANGE, GS_MAX_SWEEPS, GS_FULL_EVERY)
    return pol[batch].astype(policy.dtype)


def _evaluate_iterative(B: _Batch, pol: np.ndarray, x: np.ndarray, local_order: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, float, float] | None:
    """Evaluation of the local policy ``pol`` without a factorisation, from values ``x``
    ``(m,)`` close to its own (the compiled warm-up's): ``(v, t, tau_max, bound)`` with
    ``|v - v_pol| <= bound`` componentwise, ``t`` (a lower estimate of) the expected steps
    in the batch and ``tau_max`` a certified upper bound of their maximum, or ``None`` if
    the sweeps below do not certify ``bound <= ITER_BOUND`` within ``ITER_MAX_SWEEPS`` (then
    the caller factorises).

    With ``M`` the policy's moves inside the batch and ``c`` what it collects outside:
    compiled Gauss-Seidel sweeps give ``t ~ (I - M)^{-1} 1`` from below, with residual
    ``d = 1 + M t - t`` in ``[0, 1)``; ``tau = (t + 1) / (1 - max d)`` is checked to satisfy
    ``1 + M tau <= tau`` (then ``(I - M)^{-1} 1 <= tau``: the expected time is bounded);
    then sweeps for the correction ``(I - M) e = r`` of the residual ``r = c + M x - x``,
    and with ``r2`` the residual left, ``|v_pol - (x + e)| = |(I - M)^{-1} r2| <=
    max(tau) * max|r2|``. Both checks are one product with ``M``."""
    from ._reach_kernels import gauss_seidel_chain

    rows = B._rows(pol)
    M = B.Ti[rows]
    c = B.c[rows]
    m = B.m
    ip, ix, dat = M.indptr, M.indices, M.data
    ones = np.ones(m)
    t = np.zeros(m)
    done = 0
    sweeps = ITER_SWEEPS
    while True:
        gauss_seidel_chain(ip, ix, dat, local_order, ones, t, sweeps)
        done += sweeps
        # t <= (I - M)^{-1} 1 with residual d = 1 + M t - t in [0, 1):
        # tau = (t + 1) / (1 - max d) has 1 + M tau <= tau (checked, not assumed)
        d_max = float(np.max(1.0 + M @ t - t))
        if d_max < ITER_TIME_RESIDUAL:
            tau = (t + 1.0) / (1.0 - d_max)
            if np.all(1.0 + M @ tau <= tau):
                break
        if done >= ITER_MAX_SWEEPS:
            return None
        sweeps = done  # double
    tau_max = float(tau.max()) * (1 + 1e-9)
    r = c + M @ x - x
    e = np.zeros(m)
    last = np.inf
    while True:
        gauss_seidel_chain(ip, ix, dat, local_order, r, e, ITER_SWEEPS)
        done += ITER_SWEEPS
        r2 = r + M @ e - e
        bound = tau_max * float(np.max(np.abs(r2)))
        if bound <= ITER_BOUND:
            break
        if done >= ITER_MAX_SWEEPS or bound > 0.25 * last:
            return None  # (slower than 4x per round: the factorisation is cheaper)
        last = bound
    return np.clip(x + e, 0.0, 1.0), t, tau_max, bound


def _warm_up(B: _Batch, pol: np.ndarray) -> np.ndarray:
    """Cheap rounds before the first factorisation (monotone modified policy iteration).

    Each round evaluates the current policy approximately by sweeps
    ``x <- max(x, P_sigma x + b)`` started from the previous ``x`` (first ``0``;
    ``MPI_FIRST_SWEEPS * sqrt(m)`` sweeps in the first round, ``MPI_SWEEPS`` afterwards) and
    switches actions that are strictly better for ``x``. Started from ``x = 0`` (so
    ``x <= T_sigma x``), the sweeps increase ``x`` monotonically and ``x <= T_sigma' x`` holds
    after every switch, so, exactly as for policy iteration, a closed class of a new policy
    inside the batch would contradict a strict improvement: every policy stays proper. Only
    the starting policy of the exact loop changes; the rounds stop when at most
    ``MPI_STOP_FRACTION`` of the batch switches. On layouts with few route choices (the
    scaled chapter-4 worlds) this alone gives an optimal policy."""
    m = B.m
    x = np.zeros(m)
    pol = pol.copy()
    used = 0
    for r in range(MPI_ROUNDS):
        sweeps = max(MPI_SWEEPS, int(MPI_FIRST_SWEEPS * np.sqrt(m))) if r == 0 else MPI_SWEEPS
        sweeps = max(1, min(sweeps, MPI_TOTAL_SWEEPS - used))
        used += sweeps
        rows = B._rows(pol)
        M, b = B.Ti[rows], B.c[rows]
        for _ in range(sweeps):
            y = M @ x
            y += b
            np.maximum(y, x, out=x)
        # Q-values action-major (A, m), contiguous: a max over the rows and two takes are
        # several times cheaper than argmax / fancy indexing on the (m, A) view
        qa = B.q(x).T
        qmax = qa.max(axis=0)
        best = np.full(m, B.A - 1, dtype=pol.dtype)
        for a in range(B.A - 2, -1, -1):      # the first best action, as argmax
            best[qa[a] == qmax] = a
        better = qmax > qa.ravel()[B._rows(pol)] + IMPROVEMENT_TOLERANCE
        pol[better] = best[better]
        if int(better.sum()) <= MPI_STOP_FRACTION * m or used >= MPI_TOTAL_SWEEPS:
            break
    return pol


def _switch(q: np.ndarray, pol: np.ndarray, tq: np.ndarray, tol: float,
            allowed: np.ndarray | None = None) -> np.ndarray:
    """Policy improvement on Q-values ``q`` ``(m, A)``: a state switches iff its best action
    beats its current one by more than ``tol`` (and ``allowed``); it then takes, among the
    actions within ``tol / 2`` of the best (still strictly better than the current one), one
    with the fewest expected steps ``tq`` ``(m, A)`` left in the batch. Near-ties are common
    (two routes of equal value); picking the slower one can build near-cycles whose linear
    systems are numerically singular."""
    m = q.shape[0]
    idx = np.arange(m)
    qmax = q.max(axis=1)
    better = qmax > q[idx, pol] + tol
    if allowed is not None:
        better &= allowed
    if not better.any():
        return pol
    rows = np.flatnonzero(better)
    qs = q[rows]
    near = qs >= qmax[rows, None] - 0.5 * tol
    choice = np.where(near, tq[rows], np.inf).argmin(axis=1)
    new = pol.copy()
    new[rows] = choice
    return new


def _solve_batch(graph: SparseGraph, batch: np.ndarray, policy: np.ndarray,
                 values: np.ndarray, local: np.ndarray, max_iter: int,
                 order_key: np.ndarray | None = None) -> tuple[int, int, float]:
    """Optimistic policy iteration on one batch (see the module docstring); writes the
    batch's entries of ``values`` and ``policy``. Returns ``(steps, factorisations,
    error_bound)``."""
    B = _Batch(graph, batch, values, local)
    m, idx = B.m, B.idx
    pol = policy[batch].copy()
    small = m <= SMALL_BATCH
    # compiled kernels (numba): Gauss-Seidel sweeps in order of distance to the target
    local_order = None
    if order_key is not None and not small and use_compiled(graph.T.nnz):
        local_order = np.argsort(order_key[batch], kind="stable").astype(np.int64)
    if MPI_ROUNDS and not small:
        if local_order is not None:
            pol = _warm_up_compiled(graph, batch, policy, values, local_order)
        else:
            pol = _warm_up(B, pol)
    if local_order is not None:
        # values of the warm-up (still in ``values``): evaluate without a factorisation and
        # stop here if the policy admits no improvement
        it = _evaluate_iterative(B, pol, values[batch].copy(), local_order)
        if it is not None:
            x, t, tau_max, bound = it
            q = B.q(x)
            if _switch(q, pol, B.q_time(t), IMPROVEMENT_TOLERANCE) is pol:
                left = max(0.0, float(np.max(q.max(axis=1) - q[idx, pol])))
                values[batch] = x
                policy[batch] = pol
                return 1, 0, bound + tau_max * left * (1 + 1e-6)
    steps = factorisations = 0
    sweeps = 0 if small else None
    force_plain = was_plain = False
    rejected = 0
    ev = _evaluate(B, pol)
    factorisations += 1
    if ev is None:  # cannot happen for the proper initial policy unless it is ill-conditioned
        raise RuntimeError("policy evaluation of the initial policy is numerically singular "
                           f"(expected times beyond {MAX_EXPECTED_STEPS:g} steps)")
    x, t, lu, system, b = ev
    previous = np.zeros(m)
    while True:
        steps += 1
        q = B.q(x)
        tq = B.q_time(t)
        plain = _switch(q, pol, tq, IMPROVEMENT_TOLERANCE)
        increased = steps == 1 or np.max(x - previous) > NOISE_LEVEL
        if plain is pol or steps >= max_iter or (was_plain and not increased):
            break  # (a plain step that did not raise the values switched on round-off)
        # after a sweep-chosen step that raised nothing, take a plain step
        force_plain = not increased
        if sweeps is None:
            sweeps = int(np.clip(SWEEP_COST_RATIO * _lu_flops(lu) / max(B.Ti.nnz + m, 1),
                                 MIN_SWEEPS, MAX_SWEEPS))
        ev = None
        if not force_plain and sweeps > 0:
            y = x.copy()
            if local_order is not None:
                from ._reach_kernels import gauss_seidel_bellman

                Ti = B.Ti
                gauss_seidel_bellman(Ti.indptr, Ti.indices, Ti.data, B.c, B.A, local_order,
                                     y, sweeps)
            else:
                for _ in range(sweeps):
                    np.maximum(y, B.bellman(y), out=y)
            # only where the sweeps raised the value or a plain step switches: a switch among
            # states the sweeps left alone is a near-tie
            qy = B.q(y)
            cand = _switch(qy, pol, tq, SWEEP_SWITCH_TOLERANCE)
            if cand is not pol and B.proper(cand):
                ev = _evaluate(B, cand)
                factorisations += 1
                if ev is not None and ev[1].max() > CANDIDATE_TIME_RATIO * t.max():
                    ev = None  # nearly closed: a near-tie the sweeps resolved the wrong way
                if ev is not None and np.min(ev[0] - x) < -NOISE_LEVEL and REPAIR_CANDIDATES:
                    # worse somewhere (a nearly closed region): keep the candidate where it
                    # raised the values and take the plain step elsewhere, once
                    worse = ev[0] < x - NOISE_LEVEL
                    cand = np.where(worse, plain, cand)
                    ev = _evaluate(B, cand) if B.proper(cand) else None
                    factorisations += ev is not None
                if ev is not None and np.min(ev[0] - x) < -NOISE_LEVEL:
                    ev = None  # not an improvement everywhere: keep policy iteration monotone
                if ev is not None:
                    pol = cand
                else:
                    # the sweeps mislead: on near-ties (flat values) the greedy policy of the
                    # swept values can be nearly closed, its tiny slack times a huge expected
                    # time a real loss; after MAX_REJECTIONS of them, plain steps only
                    rejected += 1
                    if rejected >= MAX_REJECTIONS:
                        sweeps = 0
        if ev is None:
            ev = _evaluate(B, plain)
            factorisations += 1
            if ev is None:
                break  # numerically singular: keep the last policy, its gap is in the bound
            pol = plain
        was_plain = pol is plain
        previous = x
        x, t, lu, system, b = ev
    # one step of iterative refinement, then the round-off bound of the final solve
    r = b - system @ x
    x = np.clip(x + np.asarray(lu.solve(r), dtype=np.float64), 0.0, 1.0)
    r = b - system @ x
    q = B.q(x)
    left = max(0.0, float(np.max(q.max(axis=1) - q[idx, pol])))
    bound = float(t.max()) * (float(np.max(np.abs(r))) + left) * (1 + 1e-6)
    values[batch] = x
    policy[batch] = pol
    return steps, factorisations, bound


def max_reachability(graph: SparseGraph, target: np.ndarray, *, max_iter: int = 10_000,
                     min_batch: int = 2048) -> ReachabilityResult:
    """``Pmax(F target)`` and an optimal memoryless policy (see the module docstring).

    The maybe states are solved in topological order of their strongly connected components
    (batches of at least ``min_batch`` states, like Storm's topological solver), each batch by
    optimistic policy iteration given the final values of the batches it leads to.

    Args:
        graph: :class:`~ltlrl.product.graph.SparseGraph` of the MDP (``S`` states).
        target: bool ``(S,)``.
        max_iter: at most this many policy evaluations per batch.
        min_batch: merge consecutive topological levels until a batch has this many states.
    """
    S = graph.n_states
    target = np.asarray(target, dtype=bool)
    if target.shape != (S,):
        raise ValueError(f"Expected a target mask of shape ({S},), got {target.shape}")
    positive, _, distance = attractor(graph, target, witness=False)
    prob1, reach_action = prob1_max(graph, target, positive=positive)
    prob0 = ~positive
    maybe = positive & ~prob1
    values = np.zeros(S, dtype=np.float64)
    values[prob1] = 1.0
    policy = np.zeros(S, dtype=np.int64)
    sel = prob1 & ~target
    policy[sel] = reach_action[sel]
    iterations = factorisations = 0
    bound = 0.0
    if maybe.any():
        maybe_states = np.flatnonzero(maybe)
        # proper initial policy: move towards the Pmax = 1 states
        init_action = _initial_policy(graph, prob1, positive)
        policy[maybe_states] = init_action[maybe_states]
        local = np.full(S, -1, dtype=np.int64)
        local[maybe_states] = np.arange(maybe_states.size)
        batches = _topological_batches(graph, maybe_states, local, min_batch)
        local[maybe_states] = -1
        for batch in batches:
            local[batch] = np.arange(batch.size)
            steps, n_lu, err = _solve_batch(graph, batch, policy, values, local, max_iter,
                                            distance)
            local[batch] = -1
            iterations = max(iterations, steps)
            factorisations += n_lu
            # an error in the values a batch leads to is carried into it at most 1:1
            bound += err
    return ReachabilityResult(values=values, policy=policy, prob0=prob0, prob1=prob1,
                              iterations=iterations, factorisations=factorisations,
                              error_bound=bound)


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
    reach, _, _ = attractor(graph, target, allowed=allowed, witness=False)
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
    positive, _, _ = attractor(graph, target, witness=False)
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
