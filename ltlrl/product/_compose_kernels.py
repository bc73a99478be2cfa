"""Compiled kernels of :func:`ltlrl.product.compose` (numba, see :mod:`ltlrl._compiled`).

They build exactly the arrays of the numpy path -- the same product state numbering, the same
CSR arrays -- in one pass per product state instead of whole-array passes over all candidate
pairs:

- :func:`product_full` numbers the states as ``_reachable_full`` does, i.e. in the order of
  :func:`scipy.sparse.csgraph.breadth_first_order` on the all-pairs graph. scipy sorts that
  graph's rows (its ``astype`` sums duplicates), so this is a queue search that visits each
  state's successors in increasing *internal* number ``c * S + s`` (``c = q * V + v``). All
  successors of the state at the head of the queue are numbered once it is processed, so
  its CSR rows are written right then, while its MDP rows are in cache;
- :func:`bfs_frontier` numbers them as ``_reachable_frontier`` does: layer by layer, each
  layer's new states in increasing key ``s * Q * V + c``; :func:`assemble` then writes the
  rows (the frontier path is for products too large to bound the entries by ``Q * V * nnz``);
- rows ``i * A + a`` get their columns in increasing order, which is what ``sort_indices``
  gives: the columns of a row are distinct (the MDP's rows are canonical, and distinct MDP
  successors are distinct product states);
- :func:`sorted_keys` is ``argsort`` of the (distinct) keys by one scan of the key -> id table.

``product_full`` and ``assemble`` sort by insertion (short lists: at most :data:`SHORT`
entries per MDP state); ``product_full_long`` and ``assemble_long`` are the same with
``np.argsort``, for dense MDPs. They are kept as separate kernels, not one with a flag, so
that the common case never compiles numba's sort (``np.sort`` in a graph kernel cost ~6 s of
cold compile, ``ltlrl/product/_graph_kernels.py``); most MDPs never need the long ones.

Arguments: numpy arrays and ints. ``dv`` is the C-contiguous ``(Q, S)`` int64 table
``delta * V + viol`` (the ``c`` part of the key of the pair entered from ``q`` at ``s'``);
``V`` (copies per pair) is 1 or 2. No integer division in the hot loops (it is slow), no
array slices in them (each costs reference counting).
"""

from __future__ import annotations

import numpy as np

from .._compiled import kernel

__all__ = ["SHORT", "assemble", "assemble_long", "bfs_frontier", "product_full",
           "product_full_long", "sorted_keys"]


#: The kernels with insertion sorts serve MDPs with at most this many stored entries per
#: state (all actions); denser ones take the ``*_long`` kernels (``np.argsort``).
SHORT = 32


@kernel
def product_full(t_indptr, t_indices, t_data, A, S, Q, V, dv, k0, indptr, indices, data):
    """Numbering and CSR rows of the ``_reachable_full`` product (insertion sorts: for MDPs
    with at most :data:`SHORT` entries per state; :func:`product_full_long` otherwise).

    ``indptr`` must hold ``S * Q * V * A + 1`` entries and ``indices``/``data`` ``Q * V *
    nnz(T)`` (bounds); the first ``n * A + 1`` and ``nnz`` are filled. Returns ``(order,
    state, c, pid, nnz)``: keys in breadth-first order, their MDP states and ``c`` parts,
    the key -> id table (``-1``: unreached) and the number of stored entries.
    """
    QV = Q * V
    n_keys = S * QV
    pid = np.full(n_keys, -1, dtype=np.int64)
    order = np.empty(n_keys, dtype=np.int64)
    state = np.empty(n_keys, dtype=np.int64)
    cpart = np.empty(n_keys, dtype=np.int64)
    width = 1
    for s in range(S):
        w = t_indptr[(s + 1) * A] - t_indptr[s * A]
        if w > width:
            width = w
    bx = np.empty(width, dtype=np.int64)     # successors' internal numbers, sorted, distinct
    bt = np.empty(width, dtype=np.int64)     # their MDP states
    bc = np.empty(width, dtype=np.int64)     # their c parts
    ek = np.empty(width, dtype=np.int64)     # key of each entry of the state's MDP rows
    pid[k0] = 0
    order[0] = k0
    state[0] = k0 // QV
    cpart[0] = k0 - state[0] * QV
    n = 1
    head = 0
    pos = 0
    indptr[0] = 0
    while head < n:
        s = state[head]
        q = (cpart[head] >> 1) if V == 2 else cpart[head]
        lo = t_indptr[s * A]
        hi = t_indptr[(s + 1) * A]
        m = 0
        for p in range(lo, hi):
            t = np.int64(t_indices[p])
            c = dv[q, t]
            ek[p - lo] = t * QV + c
            x = c * S + t
            j = m
            while j > 0 and bx[j - 1] > x:
                j -= 1
            if j > 0 and bx[j - 1] == x:
                continue
            for r in range(m, j, -1):
                bx[r] = bx[r - 1]
                bt[r] = bt[r - 1]
                bc[r] = bc[r - 1]
            bx[j] = x
            bt[j] = t
            bc[j] = c
            m += 1
        for j in range(m):                   # scipy's visiting order
            key = bt[j] * QV + bc[j]
            if pid[key] < 0:
                pid[key] = n
                order[n] = key
                state[n] = bt[j]
                cpart[n] = bc[j]
                n += 1
        for a in range(A):                   # all successors numbered: write the rows
            r = s * A + a
            start = pos
            for p in range(t_indptr[r], t_indptr[r + 1]):
                col = pid[ek[p - lo]]
                d = t_data[p]
                j = pos
                while j > start and indices[j - 1] > col:
                    indices[j] = indices[j - 1]
                    data[j] = data[j - 1]
                    j -= 1
                indices[j] = col
                data[j] = d
                pos += 1
            indptr[head * A + a + 1] = pos
        head += 1
    return order[:n].copy(), state[:n].copy(), cpart[:n].copy(), pid, pos


@kernel
def product_full_long(t_indptr, t_indices, t_data, A, S, Q, V, dv, k0, indptr, indices,
                      data):
    """:func:`product_full` for any number of entries per state (sorts by ``np.argsort``)."""
    QV = Q * V
    n_keys = S * QV
    pid = np.full(n_keys, -1, dtype=np.int64)
    order = np.empty(n_keys, dtype=np.int64)
    state = np.empty(n_keys, dtype=np.int64)
    cpart = np.empty(n_keys, dtype=np.int64)
    width = 1
    for s in range(S):
        w = t_indptr[(s + 1) * A] - t_indptr[s * A]
        if w > width:
            width = w
    ex = np.empty(width, dtype=np.int64)
    ek = np.empty(width, dtype=np.int64)
    cols = np.empty(width, dtype=np.int64)
    pid[k0] = 0
    order[0] = k0
    state[0] = k0 // QV
    cpart[0] = k0 - state[0] * QV
    n = 1
    head = 0
    pos = 0
    indptr[0] = 0
    while head < n:
        s = state[head]
        q = (cpart[head] >> 1) if V == 2 else cpart[head]
        lo = t_indptr[s * A]
        hi = t_indptr[(s + 1) * A]
        w = hi - lo
        for p in range(lo, hi):
            t = np.int64(t_indices[p])
            c = dv[q, t]
            ek[p - lo] = t * QV + c
            ex[p - lo] = c * S + t
        perm = np.argsort(ex[:w])
        for k in range(w):
            e = perm[k]
            if k > 0 and ex[e] == ex[perm[k - 1]]:
                continue
            key = ek[e]
            if pid[key] < 0:
                pid[key] = n
                order[n] = key
                state[n] = np.int64(t_indices[lo + e])
                cpart[n] = ex[e] // S
                n += 1
        for a in range(A):
            r0 = t_indptr[s * A + a]
            r1 = t_indptr[s * A + a + 1]
            for p in range(r0, r1):
                cols[p - r0] = pid[ek[p - lo]]
            rperm = np.argsort(cols[:r1 - r0])
            for k in range(r1 - r0):
                indices[pos + k] = cols[rperm[k]]
                data[pos + k] = t_data[r0 + rperm[k]]
            pos += r1 - r0
            indptr[head * A + a + 1] = pos
        head += 1
    return order[:n].copy(), state[:n].copy(), cpart[:n].copy(), pid, pos


@kernel
def bfs_frontier(t_indptr, t_indices, A, S, Q, V, dv, k0):
    """``(order, state, c, pid, nnz)`` as :func:`product_full` returns them, numbered layer
    by layer, each layer's new states by increasing key (no rows written)."""
    QV = Q * V
    n_keys = S * QV
    pid = np.full(n_keys, -1, dtype=np.int64)
    order = np.empty(n_keys, dtype=np.int64)
    state = np.empty(n_keys, dtype=np.int64)
    cpart = np.empty(n_keys, dtype=np.int64)
    pid[k0] = 0
    order[0] = k0
    lo = 0
    hi = 1
    nnz = 0
    while lo < hi:
        for i in range(lo, hi):              # decode the layer's keys (one division each)
            s = order[i] // QV
            state[i] = s
            cpart[i] = order[i] - s * QV
        m = hi
        for i in range(lo, hi):
            s = state[i]
            q = (cpart[i] >> 1) if V == 2 else cpart[i]
            a0 = t_indptr[s * A]
            a1 = t_indptr[(s + 1) * A]
            nnz += a1 - a0
            for p in range(a0, a1):
                t = np.int64(t_indices[p])
                k2 = t * QV + dv[q, t]
                if pid[k2] == -1:
                    pid[k2] = -2
                    order[m] = k2
                    m += 1
        layer = order[hi:m]
        layer.sort()
        for j in range(hi, m):
            pid[order[j]] = j
        lo = hi
        hi = m
    return order[:hi].copy(), state[:hi].copy(), cpart[:hi].copy(), pid, nnz


@kernel
def assemble(t_indptr, t_indices, t_data, A, Q, V, dv, state, cpart, pid,
             indptr, indices, data):
    """Fill ``indptr (n*A+1,)``, ``indices``/``data (nnz,)`` with the CSR rows of the states
    ``(state, cpart)`` numbered by ``pid``, each row's columns in increasing order
    (insertion sorts: rows of at most :data:`SHORT` entries; :func:`assemble_long`
    otherwise)."""
    QV = Q * V
    n = state.size
    pos = 0
    indptr[0] = 0
    for i in range(n):
        s = state[i]
        q = (cpart[i] >> 1) if V == 2 else cpart[i]
        for a in range(A):
            r = s * A + a
            start = pos
            for p in range(t_indptr[r], t_indptr[r + 1]):
                t = np.int64(t_indices[p])
                col = pid[t * QV + dv[q, t]]
                d = t_data[p]
                j = pos
                while j > start and indices[j - 1] > col:
                    indices[j] = indices[j - 1]
                    data[j] = data[j - 1]
                    j -= 1
                indices[j] = col
                data[j] = d
                pos += 1
            indptr[i * A + a + 1] = pos


@kernel
def assemble_long(t_indptr, t_indices, t_data, A, Q, V, dv, state, cpart, pid,
                  indptr, indices, data):
    """:func:`assemble` for rows of any length (sorts by ``np.argsort``)."""
    QV = Q * V
    n = state.size
    width = 1
    for r in range(t_indptr.size - 1):
        w = t_indptr[r + 1] - t_indptr[r]
        if w > width:
            width = w
    cols = np.empty(width, dtype=np.int64)
    pos = 0
    indptr[0] = 0
    for i in range(n):
        s = state[i]
        q = (cpart[i] >> 1) if V == 2 else cpart[i]
        for a in range(A):
            r0 = t_indptr[s * A + a]
            r1 = t_indptr[s * A + a + 1]
            for p in range(r0, r1):
                t = np.int64(t_indices[p])
                cols[p - r0] = pid[t * QV + dv[q, t]]
            rperm = np.argsort(cols[:r1 - r0])
            for k in range(r1 - r0):
                indices[pos + k] = cols[rperm[k]]
                data[pos + k] = t_data[r0 + rperm[k]]
            pos += r1 - r0
            indptr[i * A + a + 1] = pos


@kernel
def sorted_keys(pid, n):
    """``(keys[argsort(keys)], argsort(keys))`` for the reached keys of ``pid``."""
    keys = np.empty(n, dtype=np.int64)
    ids = np.empty(n, dtype=np.int64)
    c = 0
    for key in range(pid.size):
        if pid[key] >= 0:
            keys[c] = key
            ids[c] = pid[key]
            c += 1
    return keys, ids
