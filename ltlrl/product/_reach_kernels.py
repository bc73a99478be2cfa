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
