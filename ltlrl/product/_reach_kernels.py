"""Compiled kernels of the reachability solver (used when :func:`ltlrl._compiled.use`).

Plain loops over the MDP's CSR arrays (``indptr``, ``indices``, ``data`` of the transition
matrix ``(S*A, S)``, row ``s*A + a``: the rows of a state are contiguous).
"""

from __future__ import annotations

import numpy as np

from ltlrl._compiled import kernel

__all__ = ["gauss_seidel_mpi"]


@kernel
def gauss_seidel_mpi(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                     n_actions: int, order: np.ndarray, policy: np.ndarray, x: np.ndarray,
                     switch_tol: float, stop_change: float, max_sweeps: int,
                     full_every: int = 1) -> tuple[int, int]:
    """Monotone modified policy iteration by Gauss-Seidel sweeps over the states ``order``
    (``(k,)``), in place on ``policy`` (``(S,)`` int) and ``x`` (``(S,)`` float64: the final
    values outside ``order``, ``0`` on it); ``indptr, indices, data``: the MDP's CSR
    ``(S*A, S)`` (row ``s*A + a``).

    At state ``s`` a sweep computes the Q-values ``Q_a(x)`` with the current ``x``
    (Gauss-Seidel: the states already visited in this sweep count with their new values),
    switches ``policy[s]`` to the first best action if that beats the current action by more
    than ``switch_tol``, and sets ``x[s] = max(x[s], Q_policy[s](x))``. Invariant (as for the
    numpy warm-up, :func:`ltlrl.product.reachability._warm_up`): ``x <= T_policy x`` and the
    policy proper -- a closed class of the policy after a strict switch would, averaged over its
    stationary distribution, contradict the strict improvement of the switched state -- so the
    exact loop may start from ``policy``. Stops after a sweep with no switch whose largest
    change of ``x`` is at most ``stop_change``, or after ``max_sweeps``. Returns
    ``(sweeps, switches)``.
    """
    switches = 0
    sweeps = 0
    for sweep in range(max_sweeps):
        sweeps += 1
        change = 0.0
        switched = 0
        full = sweep % full_every == full_every - 1
        if not full:
            # a policy sweep: only the current action's row
            for k in range(order.shape[0]):
                s = order[k]
                r = s * n_actions + policy[s]
                q = 0.0
                for e in range(indptr[r], indptr[r + 1]):
                    q += data[e] * x[indices[e]]
                if q > x[s]:
                    x[s] = q
            continue
        for k in range(order.shape[0]):
            s = order[k]
            cur = policy[s]
            best_q = -1.0
            best_a = 0
            cur_q = 0.0
            r = s * n_actions
            for a in range(n_actions):
                q = 0.0
                for e in range(indptr[r + a], indptr[r + a + 1]):
                    q += data[e] * x[indices[e]]
                if q > best_q:
                    best_q = q
                    best_a = a
                if a == cur:
                    cur_q = q
            if best_q > cur_q + switch_tol:
                policy[s] = best_a
                cur_q = best_q
                switched += 1
            if cur_q > x[s]:
                d = cur_q - x[s]
                if d > change:
                    change = d
                x[s] = cur_q
        switches += switched
        if switched == 0 and change <= stop_change:
            break
    return sweeps, switches


@kernel
def gauss_seidel_bellman(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                         c: np.ndarray, n_actions: int, order: np.ndarray, y: np.ndarray,
                         sweeps: int) -> None:
    """``sweeps`` Gauss-Seidel Bellman sweeps ``y[i] <- max(y[i], max_a Q_a(y))`` in place on
    the batch values ``y`` ``(m,)``, visiting the local states ``order``; ``indptr, indices,
    data``: the batch's CSR ``Ti`` ``(A*m, m)`` (action-major, row ``a*m + i``), ``c``
    ``(A*m,)`` the value each choice collects outside the batch. From ``y`` with
    ``y <= T y`` the values rise monotonically and stay below ``Pmax``, as for the numpy
    sweeps of :func:`ltlrl.product.reachability._solve_batch` (Jacobi), only faster."""
    m = y.shape[0]
    for _ in range(sweeps):
        for k in range(order.shape[0]):
            i = order[k]
            best = y[i]
            for a in range(n_actions):
                r = a * m + i
                q = c[r]
                for e in range(indptr[r], indptr[r + 1]):
                    q += data[e] * y[indices[e]]
                if q > best:
                    best = q
            y[i] = best


@kernel
def scc_levels(indptr: np.ndarray, indices: np.ndarray, n_actions: int, states: np.ndarray,
               local: np.ndarray) -> np.ndarray:
    """The level of each of the ``states`` (``(m,)``; ``local`` maps them to ``0..m-1``,
    everything else to ``-1``) in the condensation of their state graph (all choices,
    successors among ``states``): ``0`` for the states of a bottom strongly connected
    component, else ``1 +`` the largest level of the components it leads to (the longest path
    to a bottom component). Iterative Tarjan: a component is complete after every component
    it leads to, so its level is known when it is emitted. Returns int64 ``(m,)``."""
    m = states.shape[0]
    index = np.full(m, -1, np.int64)
    low = np.zeros(m, np.int64)
    on_stack = np.zeros(m, np.bool_)
    comp = np.full(m, -1, np.int64)
    comp_level = np.zeros(m, np.int64)
    stack = np.empty(m, np.int64)
    call_v = np.empty(m, np.int64)
    call_e = np.empty(m, np.int64)
    sp_ = 0
    n_index = 0
    n_comp = 0
    for root in range(m):
        if index[root] >= 0:
            continue
        depth = -1
        nxt = root  # the state to enter next (a new frame), -1: none
        while True:
            if nxt >= 0:
                depth += 1
                call_v[depth] = nxt
                call_e[depth] = indptr[states[nxt] * n_actions]
                index[nxt] = n_index
                low[nxt] = n_index
                n_index += 1
                stack[sp_] = nxt
                sp_ += 1
                on_stack[nxt] = True
                nxt = -1
            v = call_v[depth]
            end = indptr[states[v] * n_actions + n_actions]
            e = call_e[depth]
            while e < end:
                w = local[indices[e]]
                e += 1
                if w < 0:
                    continue
                if index[w] < 0:
                    call_e[depth] = e
                    nxt = w
                    break
                if on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
            if nxt >= 0:
                continue
            if low[v] == index[v]:
                # emit the component of v: its level from the components it leads to
                top = sp_
                while True:
                    top -= 1
                    u = stack[top]
                    comp[u] = n_comp
                    on_stack[u] = False
                    if u == v:
                        break
                lv = 0
                for k in range(top, sp_):
                    u = stack[k]
                    for f in range(indptr[states[u] * n_actions],
                                   indptr[states[u] * n_actions + n_actions]):
                        w = local[indices[f]]
                        if (w >= 0 and comp[w] >= 0 and comp[w] != n_comp
                                and comp_level[comp[w]] + 1 > lv):
                            lv = comp_level[comp[w]] + 1
                comp_level[n_comp] = lv
                sp_ = top
                n_comp += 1
            depth -= 1
            if depth < 0:
                break
            p = call_v[depth]
            if low[v] < low[p]:
                low[p] = low[v]
    return comp_level[comp]


@kernel
def gauss_seidel_chain(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                       order: np.ndarray, rhs: np.ndarray, y: np.ndarray, sweeps: int) -> None:
    """``sweeps`` Gauss-Seidel sweeps for ``(I - M) y = rhs`` in place on ``y`` ``(m,)``:
    ``y[i] <- rhs[i] + sum_j M[i, j] y[j]`` for ``i`` in ``order``; ``indptr, indices, data``:
    the CSR ``M`` ``(m, m)`` of a policy's moves inside a batch."""
    for _ in range(sweeps):
        for k in range(order.shape[0]):
            i = order[k]
            v = rhs[i]
            for e in range(indptr[i], indptr[i + 1]):
                v += data[e] * y[indices[e]]
            y[i] = v
