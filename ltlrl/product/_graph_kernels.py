"""Compiled loops (numba, via :func:`ltlrl._compiled.kernel`) for :mod:`ltlrl.product.graph`.

Each kernel returns exactly the arrays of the numpy code it stands for (the same reach masks,
distances, witness choices and tie rules, the same floating-point sums in the same order);
:mod:`ltlrl.product.graph` calls them when :func:`ltlrl._compiled.use` (numba installed, a large enough matrix) and keeps its
numpy paths otherwise. Inputs: CSR arrays (``indptr``, ``indices``, ``data``) of the
transition matrix ``T`` ``(S*A, S)`` and of its reverse ``rev`` ``(S, S*A)``, bool masks, and
flags (``use_allowed``, ...) for optional masks (an empty array when unused); ``T``'s data must
be float64 (the callers fall back to numpy otherwise).

Floating-point sums: ``np.add.reduceat`` adds a segment as ``a[0] + pairwise(a[1:])`` (numpy's
pairwise summation: plain loop below 8 terms, 8 accumulators up to 128, halving above);
``np.bincount(..., weights=)`` adds in order from ``0.0``. The kernels reproduce both.
"""

from __future__ import annotations

import numpy as np

from ltlrl._compiled import kernel

__all__ = ["attractor_bfs", "attractor_witness", "attractor_layers", "closed_subset_kernel",
           "rows_inside_kernel", "gather_rows_kernel", "mec_graph_kernel",
           "mec_prune_kernel", "quotient_kernel", "transpose_kernel"]


@kernel
def gather_rows_kernel(indptr, rows):
    """``graph.gather_rows``: ``(pos, owner)`` of the stored entries of ``rows``."""
    total = 0
    for i in range(rows.size):
        r = rows[i]
        total += indptr[r + 1] - indptr[r]
    pos = np.empty(total, np.int64)
    owner = np.empty(total, np.int64)
    k = 0
    for i in range(rows.size):
        r = rows[i]
        for p in range(indptr[r], indptr[r + 1]):
            pos[k] = p
            owner[k] = i
            k += 1
    return pos, owner


@kernel
def rows_inside_kernel(T_ptr, T_idx, inside):
    """``SparseGraph.rows_inside``: choices all of whose successors lie in ``inside``."""
    n_rows = T_ptr.size - 1
    out = np.ones(n_rows, np.bool_)
    for r in range(n_rows):
        for p in range(T_ptr[r], T_ptr[r + 1]):
            if not inside[T_idx[p]]:
                out[r] = False
                break
    return out


@kernel
def attractor_bfs(rev_ptr, rev_idx, A, target, allowed, use_allowed, states, use_states):
    """Reach mask and distances of ``attractor`` (breadth-first search from the targets over
    the allowed choices of states in ``states``)."""
    S = target.size
    reach = target.copy()
    distance = np.full(S, -1, np.int64)
    queue = np.empty(S, np.int64)
    head = 0
    tail = 0
    for s in range(S):
        if target[s]:
            distance[s] = 0
            queue[tail] = s
            tail += 1
    while head < tail:
        t = queue[head]
        head += 1
        d = distance[t] + 1
        for p in range(rev_ptr[t], rev_ptr[t + 1]):
            r = rev_idx[p]
            if use_allowed and not allowed[r]:
                continue
            s = r // A
            if reach[s]:
                continue
            if use_states and not states[s]:
                continue
            reach[s] = True
            distance[s] = d
            queue[tail] = s
            tail += 1
    return reach, distance


@kernel
def attractor_witness(T_ptr, T_idx, T_data, A, distance, allowed, use_allowed, greedy):
    """Witness choices of ``attractor``'s search-tree branch: per reached non-target state
    the lowest allowed action with a successor one closer, or (``greedy``) the one with the
    largest mass on such successors (the numpy code's ``np.add.reduceat`` sum; ties: the
    lowest action)."""
    S = distance.size
    action = np.full(S, -1, np.int64)
    width = 1
    for r in range(T_ptr.size - 1):
        if T_ptr[r + 1] - T_ptr[r] > width:
            width = T_ptr[r + 1] - T_ptr[r]
    buf = np.empty(width, T_data.dtype)
    # frames of the pairwise summation (segments > 128 terms, halved recursively)
    f_lo = np.empty(128, np.int64)
    f_n = np.empty(128, np.int64)
    f_st = np.empty(128, np.int64)
    vals = np.empty(128, T_data.dtype)
    for s in range(S):
        d = distance[s]
        if d <= 0:
            continue
        best = -1
        best_m = 0.0
        for a in range(A):
            r = s * A + a
            if use_allowed and not allowed[r]:
                continue
            if not greedy:
                hit = False
                for p in range(T_ptr[r], T_ptr[r + 1]):
                    if distance[T_idx[p]] == d - 1:
                        hit = True
                        break
                if hit:
                    best = a
                    break
                continue
            n = 0
            for p in range(T_ptr[r], T_ptr[r + 1]):
                if distance[T_idx[p]] == d - 1:
                    buf[n] = T_data[p]
                    n += 1
            if n == 0:
                continue
            m = buf[0]
            if n > 1:
                # m += pairwise(buf[1:n])
                top = 0
                f_lo[0] = 1
                f_n[0] = n - 1
                f_st[0] = 0
                nv = 0
                while top >= 0:
                    lo = f_lo[top]
                    ln = f_n[top]
                    if ln < 8:
                        acc = 0.0
                        for i in range(ln):
                            acc += buf[lo + i]
                        vals[nv] = acc
                        nv += 1
                        top -= 1
                    elif ln <= 128:
                        r0 = buf[lo]
                        r1 = buf[lo + 1]
                        r2 = buf[lo + 2]
                        r3 = buf[lo + 3]
                        r4 = buf[lo + 4]
                        r5 = buf[lo + 5]
                        r6 = buf[lo + 6]
                        r7 = buf[lo + 7]
                        i = 8
                        stop = ln - (ln % 8)
                        while i < stop:
                            r0 += buf[lo + i]
                            r1 += buf[lo + i + 1]
                            r2 += buf[lo + i + 2]
                            r3 += buf[lo + i + 3]
                            r4 += buf[lo + i + 4]
                            r5 += buf[lo + i + 5]
                            r6 += buf[lo + i + 6]
                            r7 += buf[lo + i + 7]
                            i += 8
                        acc = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
                        while i < ln:
                            acc += buf[lo + i]
                            i += 1
                        vals[nv] = acc
                        nv += 1
                        top -= 1
                    else:
                        n2 = ln // 2
                        n2 -= n2 % 8
                        if f_st[top] == 0:
                            f_st[top] = 1
                            top += 1
                            f_lo[top] = lo
                            f_n[top] = n2
                            f_st[top] = 0
                        elif f_st[top] == 1:
                            f_st[top] = 2
                            top += 1
                            f_lo[top] = lo + n2
                            f_n[top] = ln - n2
                            f_st[top] = 0
                        else:
                            nv -= 1
                            vals[nv - 1] = vals[nv - 1] + vals[nv]
                            top -= 1
                m += vals[0]
            if best < 0 or m > best_m:
                best = a
                best_m = m
        action[s] = best
    return action


@kernel
def attractor_layers(rev_ptr, rev_idx, T_ptr, T_idx, T_data, A, target, allowed, use_allowed,
                     states, use_states, greedy):
    """``graph._attractor_layers``: the same search layer by layer, the same witnesses (the
    last candidate of a state in frontier order; ``greedy``: the first candidate with the
    largest mass into the reached set, summed as ``np.bincount`` does) and the same frontier
    orders."""
    S = target.size
    reach = target.copy()
    action = np.full(S, -1, np.int64)
    distance = np.full(S, -1, np.int64)
    frontier = np.empty(S, np.int64)
    nf = 0
    for s in range(S):
        if reach[s]:
            distance[s] = 0
            frontier[nf] = s
            nf += 1
    cap = rev_idx.size
    cand_r = np.empty(cap, np.int64)
    cand_s = np.empty(cap, np.int64)
    stamp = np.full(S, -1, np.int64)
    best_r = np.empty(S, np.int64)
    best_m = np.empty(S, np.float64)
    new = np.empty(S, np.int64)
    # a choice with several successors in the frontier is a candidate several times: its
    # mass (the same sum each time) is computed once per level
    row_level = np.full(T_ptr.size - 1 if greedy else 0, -1, np.int64)
    row_mass = np.empty(T_ptr.size - 1 if greedy else 0, np.float64)
    level = 0
    while nf > 0:
        level += 1
        nc = 0
        for i in range(nf):
            t = frontier[i]
            for p in range(rev_ptr[t], rev_ptr[t + 1]):
                r = rev_idx[p]
                if use_allowed and not allowed[r]:
                    continue
                s = r // A
                if reach[s]:
                    continue
                if use_states and not states[s]:
                    continue
                cand_r[nc] = r
                cand_s[nc] = s
                nc += 1
        if nc == 0:
            break
        nn = 0
        if greedy:
            for k in range(nc):
                r = cand_r[k]
                s = cand_s[k]
                if row_level[r] == level:
                    m = row_mass[r]
                else:
                    m = 0.0
                    for p in range(T_ptr[r], T_ptr[r + 1]):
                        if reach[T_idx[p]]:
                            m += T_data[p]
                    row_level[r] = level
                    row_mass[r] = m
                if stamp[s] != level:
                    stamp[s] = level
                    best_r[s] = r
                    best_m[s] = m
                    new[nn] = s
                    nn += 1
                elif m > best_m[s]:
                    best_r[s] = r
                    best_m[s] = m
            # new[:nn] in ascending order (distinct values; no np.sort: it takes seconds to
            # compile): insertion sort for short levels, heapsort otherwise
            if nn <= 16:
                for i in range(1, nn):
                    x = new[i]
                    j = i - 1
                    while j >= 0 and new[j] > x:
                        new[j + 1] = new[j]
                        j -= 1
                    new[j + 1] = x
            else:
                start = nn // 2 - 1
                end = nn
                while end > 1:
                    if start >= 0:
                        root = start
                        start -= 1
                    else:
                        end -= 1
                        x = new[0]
                        new[0] = new[end]
                        new[end] = x
                        root = 0
                    while True:
                        child = 2 * root + 1
                        if child >= end:
                            break
                        if child + 1 < end and new[child] < new[child + 1]:
                            child += 1
                        if new[root] < new[child]:
                            x = new[root]
                            new[root] = new[child]
                            new[child] = x
                            root = child
                        else:
                            break
            for i in range(nn):
                s = new[i]
                action[s] = best_r[s] % A
        else:
            for k in range(nc):
                stamp[cand_s[k]] = k
            for k in range(nc):
                s = cand_s[k]
                if stamp[s] == k:
                    new[nn] = s
                    nn += 1
                    action[s] = cand_r[k] % A
        for i in range(nn):
            s = new[i]
            distance[s] = level
            reach[s] = True
            frontier[i] = s
        nf = nn
    return reach, action, distance


@kernel
def closed_subset_kernel(T_ptr, T_idx, rev_ptr, rev_idx, A, states, keep, allowed,
                         use_allowed):
    """``graph.closed_subset``: ``(W, rows)`` -- the greatest subset of ``states | keep``
    where every state outside ``keep`` keeps a choice inside it, and the surviving choices
    (allowed, of a state in ``W``, all successors in ``W``)."""
    S = states.size
    W = states | keep
    n_rows = S * A
    alive = np.zeros(n_rows, np.bool_)
    count = np.zeros(S, np.int64)
    for s in range(S):
        if not W[s]:
            continue
        for a in range(A):
            r = s * A + a
            if use_allowed and not allowed[r]:
                continue
            ok = True
            for p in range(T_ptr[r], T_ptr[r + 1]):
                if not W[T_idx[p]]:
                    ok = False
                    break
            if ok:
                alive[r] = True
                count[s] += 1
    queue = np.empty(S, np.int64)
    tail = 0
    for s in range(S):
        if keep[s]:
            count[s] = A + 1
        elif W[s] and count[s] == 0:
            W[s] = False
            queue[tail] = s
            tail += 1
    head = 0
    while head < tail:
        t = queue[head]
        head += 1
        for p in range(rev_ptr[t], rev_ptr[t + 1]):
            r = rev_idx[p]
            if not alive[r]:
                continue
            alive[r] = False
            s = r // A
            count[s] -= 1
            if count[s] == 0 and W[s]:
                W[s] = False
                queue[tail] = s
                tail += 1
    for s in range(S):
        if not W[s]:
            for a in range(A):
                alive[s * A + a] = False
    return W, alive


@kernel
def mec_graph_kernel(T_ptr, T_idx, A, rows_ok, S):
    """CSR ``(indptr, indices)`` (int32) of the state graph of the choices ``rows_ok``, each
    row ascending without duplicates (the structure ``csr_matrix((ones, (src, dst)))``
    builds): the deduplicated edges transposed twice (counting sorts, no comparison sort)."""
    mark = np.full(S, -1, np.int64)
    cnt = np.zeros(S + 1, np.int64)
    for s in range(S):
        for a in range(A):
            r = s * A + a
            if not rows_ok[r]:
                continue
            for p in range(T_ptr[r], T_ptr[r + 1]):
                t = T_idx[p]
                if mark[t] != s:
                    mark[t] = s
                    cnt[t + 1] += 1
    for t in range(S):
        cnt[t + 1] += cnt[t]
    E = cnt[S]
    rev = np.empty(E, np.int64)          # rev[cnt[t]:cnt[t+1]]: the sources of t, ascending
    fill = cnt[:S].copy()
    out_deg = np.zeros(S + 1, np.int64)
    mark[:] = -1
    for s in range(S):
        for a in range(A):
            r = s * A + a
            if not rows_ok[r]:
                continue
            for p in range(T_ptr[r], T_ptr[r + 1]):
                t = T_idx[p]
                if mark[t] != s:
                    mark[t] = s
                    rev[fill[t]] = s
                    fill[t] += 1
                    out_deg[s + 1] += 1
    indptr = np.zeros(S + 1, np.int32)
    for s in range(S):
        out_deg[s + 1] += out_deg[s]
        indptr[s + 1] = out_deg[s + 1]
    indices = np.empty(E, np.int32)
    for t in range(S):                   # targets ascending: each row comes out sorted
        for q in range(cnt[t], cnt[t + 1]):
            s = rev[q]
            indices[out_deg[s]] = t
            out_deg[s] += 1
    return indptr, indices


@kernel
def mec_prune_kernel(T_ptr, T_idx, A, rows_ok, alive, scc):
    """One round of ``maximal_end_components``: drop the choices with a successor in another
    SCC, then the states left without choices. Returns ``(rows_ok, new_alive, any_bad)``
    (``rows_ok`` before the ``& repeat(new_alive)`` of the numpy code)."""
    S = alive.size
    out = rows_ok.copy()
    new_alive = np.zeros(S, np.bool_)
    any_bad = False
    for s in range(S):
        c = scc[s]
        has = False
        for a in range(A):
            r = s * A + a
            if not out[r]:
                continue
            for p in range(T_ptr[r], T_ptr[r + 1]):
                if scc[T_idx[p]] != c:
                    out[r] = False
                    any_bad = True
                    break
            if out[r]:
                has = True
        new_alive[s] = alive[s] and has
    return out, new_alive, any_bad


@kernel
def quotient_kernel(T_ptr, T_idx, T_data, src, local, n, A):
    """``graph.quotient``'s matrix: row ``i`` from source row ``src[i]``, kept successors in
    order, then the goal mass (column ``n``) and the other mass (column ``n + 1``) summed in
    entry order; then ``2A`` absorbing rows. Returns ``(ok, indptr, indices, data)`` (int32
    indices); ``ok`` false (and empty arrays) if a source row is unsorted, holds a duplicate
    or more than 16 entries (then scipy's summation order is not entry order: the caller
    takes the numpy path)."""
    n_rows = src.size + 2 * A
    total = 2 * A
    for i in range(src.size):
        r = src[i]
        if T_ptr[r + 1] - T_ptr[r] > 16:
            return False, np.zeros(1, np.int32), np.zeros(0, np.int32), np.zeros(0, np.float64)
        for p in range(T_ptr[r] + 1, T_ptr[r + 1]):
            if T_idx[p] <= T_idx[p - 1]:
                return (False, np.zeros(1, np.int32), np.zeros(0, np.int32),
                        np.zeros(0, np.float64))
        total += T_ptr[r + 1] - T_ptr[r]
    indptr = np.zeros(n_rows + 1, np.int32)
    indices = np.empty(total, np.int32)
    data = np.empty(total, np.float64)
    k = 0
    for i in range(src.size):
        r = src[i]
        g = 0.0
        o = 0.0
        has_g = False
        has_o = False
        for p in range(T_ptr[r], T_ptr[r + 1]):
            c = local[T_idx[p]]
            v = T_data[p]
            if c < n:
                indices[k] = c
                data[k] = v
                k += 1
            elif c == n:
                if has_g:
                    g += v
                else:
                    g = v
                    has_g = True
            else:
                if has_o:
                    o += v
                else:
                    o = v
                    has_o = True
        if has_g:
            indices[k] = n
            data[k] = g
            k += 1
        if has_o:
            indices[k] = n + 1
            data[k] = o
            k += 1
        indptr[i + 1] = k
    for j in range(2 * A):
        indices[k] = n if j < A else n + 1
        data[k] = 1.0
        k += 1
        indptr[src.size + j + 1] = k
    return True, indptr, indices[:k].copy(), data[:k].copy()


@kernel
def transpose_kernel(T_ptr, T_idx, n_cols):
    """``SparseGraph.from_transitions``' reverse graph: ``(rev_ptr, rev_idx, entry_row)`` --
    the CSR transpose of ``T``'s pattern (int32; per row ascending, as scipy's ``csr_tocsc``
    builds it) and the row of every stored entry (int64)."""
    n_rows = T_ptr.size - 1
    nnz = T_ptr[n_rows]
    entry_row = np.empty(nnz, np.int64)
    rev_ptr = np.zeros(n_cols + 1, np.int32)
    for p in range(nnz):
        rev_ptr[T_idx[p] + 1] += 1
    for c in range(n_cols):
        rev_ptr[c + 1] += rev_ptr[c]
    fill = rev_ptr[:n_cols].copy()
    rev_idx = np.empty(nnz, np.int32)
    for r in range(n_rows):
        for p in range(T_ptr[r], T_ptr[r + 1]):
            entry_row[p] = r
            c = T_idx[p]
            rev_idx[fill[c]] = r
            fill[c] += 1
    return rev_ptr, rev_idx, entry_row
