"""Graph algorithms on sparse MDPs: attractors, Prob0/Prob1, SCCs, maximal end components.

Every function works on the transition matrix alone: a scipy.sparse CSR matrix ``T`` of
shape ``(S*A, S)`` with row ``s*A + a`` holding ``P(. | s, a)`` (the layout of
:class:`~ltlrl.product.LabelledMDP` and :class:`~ltlrl.product.ProductMDP`). Only the sparsity
pattern matters (entries must be strictly positive; explicit zeros are dropped).

The algorithms are the standard ones of probabilistic model checking (Baier & Katoen,
*Principles of Model Checking*, Sec. 10.6; de Alfaro 1997 for end components), written as
frontier searches on CSR row slices so that each edge is looked at a bounded number of times
and no Python loop runs per transition:

- :func:`attractor` -- the states that can reach a target with positive probability using only
  some allowed choices, with a witness choice that moves strictly closer (backward BFS);
- :func:`closed_subset` -- the states that can stay inside a set (until they reach ``keep``);
- :func:`prob0_max` / :func:`prob1_max` -- ``Pmax = 0`` and ``Pmax = 1`` for reachability
  (Prob0A and the nested fixpoint Prob1E), the latter with an almost-sure reaching strategy;
- :func:`maximal_end_components` -- the MEC decomposition by repeated SCC refinement
  (strongly connected components via :func:`scipy.sparse.csgraph.connected_components`);
- :func:`make_absorbing` -- the choices of some states turned into self-loops (a reach-avoid
  problem as plain reachability);
- :func:`quotient` -- the MDP restricted to some states, every other state merged into one
  of two absorbing states (a target reached, a failure), for reachability on what is left;
- :func:`transition_graph` / :func:`hop_distances` -- the state graph ``(S, S)`` of an MDP and
  the number of moves from every state to a target set on paths that avoid a blocked set
  (a multi-source BFS), used by the shaping heuristics.

With numba (:func:`ltlrl._compiled.use`: installed, and at least ``MIN_ENTRIES`` stored
entries) :func:`attractor`, :func:`closed_subset`,
:func:`maximal_end_components` (all but its SCC step, still scipy's), :func:`quotient`,
:func:`gather_rows`, :meth:`SparseGraph.from_transitions` (its transpose) and
:meth:`SparseGraph.rows_inside` run as compiled loops (:mod:`ltlrl.product._graph_kernels`)
that return exactly the arrays of the numpy code (the same witnesses and tie rules, the same
sums in the same order; ``tests/product/test_graph_compiled.py``); ``LTLRL_NO_NUMBA=1`` or no
numba: the numpy code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.sparse.csgraph import breadth_first_order, connected_components

from ltlrl import _compiled

if TYPE_CHECKING:
    from ltlrl.product.contract import MDPLike

__all__ = [
    "SparseGraph",
    "attractor",
    "prob0_max",
    "prob1_max",
    "closed_subset",
    "maximal_end_components",
    "gather_rows",
    "mask_choices",
    "enabled_actions",
    "make_absorbing",
    "quotient",
    "transition_graph",
    "hop_distances",
]


_NONE = np.zeros(0, dtype=bool)


def _compiled_csr(T: sp.csr_matrix) -> bool:
    """Use the compiled kernels on ``T``: numba available and float64 data (the kernels'
    sums are float64 sums)."""
    return T.data.dtype == np.float64 and _compiled.use(T.nnz)


def mask_choices(T: sp.spmatrix, n_actions: int, enabled: np.ndarray | None
                 ) -> sp.csr_matrix:
    """``T`` (CSR ``(S*A, S)``) with the row of every disabled choice ``(s, a)``
    (``enabled[s, a]`` false) replaced by the row of the first enabled action of ``s``.

    A duplicate of an enabled choice changes no maximum or minimum over choices, so every
    planner solves the masked problem exactly on the result; a policy that picks a replaced
    row is mapped back by :func:`enabled_actions`. ``enabled=None``: ``T`` unchanged."""
    if enabled is None:
        return sp.csr_matrix(T)
    S = T.shape[1]
    first = np.asarray(enabled).argmax(axis=1)
    src = (np.arange(S)[:, None] * n_actions + np.where(enabled, np.arange(n_actions)[None, :],
                                                          first[:, None])).ravel()
    return sp.csr_matrix(T)[src]


def enabled_actions(policy: np.ndarray, enabled: np.ndarray | None,
                    states: np.ndarray | None = None) -> np.ndarray:
    """``policy`` (actions, ``(..., S)``) with each disabled action replaced by the first
    enabled action of its state (the choice :func:`mask_choices` copied into it)."""
    if enabled is None:
        return policy
    policy = np.asarray(policy)
    S = enabled.shape[0]
    st = np.broadcast_to(np.arange(S) if states is None else states, policy.shape)
    first = enabled.argmax(axis=1)
    ok = enabled[st, policy]
    return np.where(ok, policy, first[st]).astype(policy.dtype)


def gather_rows(indptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the stored entries of ``rows`` in a CSR matrix, without a Python loop.

    Returns ``(pos, owner)``: ``pos`` indexes ``indices``/``data``, ``owner[k]`` is the index
    into ``rows`` that entry ``pos[k]`` belongs to. Entries come row by row, in ``rows`` order.
    """
    rows = np.asarray(rows, dtype=np.int64)
    if _compiled.use(int(indptr[-1])):
        from ltlrl.product._graph_kernels import gather_rows_kernel
        return gather_rows_kernel(np.asarray(indptr), rows)
    starts = indptr[rows].astype(np.int64)
    lens = indptr[rows + 1].astype(np.int64) - starts
    total = int(lens.sum())
    if total == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    owner = np.repeat(np.arange(rows.size, dtype=np.int64), lens)
    offsets = np.cumsum(lens) - lens  # start of each row's block in the output
    pos = np.arange(total, dtype=np.int64) - np.repeat(offsets - starts, lens)
    return pos, owner


def _positions(indptr: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``gather_rows(indptr, rows)[0]`` without the owner array (cheaper)."""
    starts = indptr[rows].astype(np.int64)
    lens = indptr[rows + 1].astype(np.int64) - starts
    total = int(lens.sum())
    if total == 0:
        return np.empty(0, np.int64)
    offsets = np.cumsum(lens) - lens
    return np.arange(total, dtype=np.int64) - np.repeat(offsets - starts, lens)


@dataclass(frozen=True, eq=False)
class SparseGraph:
    """The sparsity pattern of an MDP in the forms the algorithms need.

    Attributes:
        n_states: ``S``; n_actions: ``A``.
        T: CSR ``(S*A, S)`` (the transition matrix, canonical: no explicit zeros).
        entry_row: int array ``(nnz,)``, the row (choice) of each stored entry of ``T``.
        rev: CSR ``(S, S*A)``: row ``t`` lists the choices ``s*A + a`` with ``P(t|s,a) > 0``.
    """

    n_states: int
    n_actions: int
    T: sp.csr_matrix
    entry_row: np.ndarray
    rev: sp.csr_matrix

    @classmethod
    def from_transitions(cls, T: sp.spmatrix, n_actions: int) -> SparseGraph:
        T = sp.csr_matrix(T)
        if T.nnz and np.any(T.data <= 0):
            T = T.copy()
            T.data[T.data < 0] = 0.0
            T.eliminate_zeros()
        n_rows, n_states = T.shape
        if n_rows != n_states * n_actions:
            raise ValueError(f"Expected a matrix of shape (S*A, S) = ({n_states * n_actions}, "
                             f"{n_states}), got {T.shape}")
        if (_compiled.use(T.nnz) and T.indptr.dtype == np.int32
                and T.indices.dtype == np.int32 and max(T.nnz, n_rows) < np.iinfo(np.int32).max):
            # (scipy's transpose keeps int32 indices here; its csr_tocsc is the bulk of the
            # numpy path's time)
            from ltlrl.product._graph_kernels import transpose_kernel
            rev_ptr, rev_idx, entry_row = transpose_kernel(T.indptr, T.indices, n_states)
            rev = sp.csr_matrix((np.ones(T.nnz, dtype=np.int8), rev_idx, rev_ptr),
                                shape=(n_states, n_rows))
            rev.has_sorted_indices = True
            return cls(n_states, n_actions, T, entry_row, rev)
        entry_row = np.repeat(np.arange(n_rows, dtype=np.int64), np.diff(T.indptr))
        pattern = sp.csr_matrix((np.ones(T.nnz, dtype=np.int8), T.indices, T.indptr),
                                shape=T.shape)
        rev = pattern.T.tocsr()
        rev.sort_indices()
        return cls(n_states, n_actions, T, entry_row, rev)

    @property
    def n_rows(self) -> int:
        return self.n_states * self.n_actions

    def rows_inside(self, inside: np.ndarray) -> np.ndarray:
        """Bool mask ``(S*A,)``: choices all of whose successors lie in ``inside``."""
        if _compiled.use(self.T.nnz):
            from ltlrl.product._graph_kernels import rows_inside_kernel
            return rows_inside_kernel(self.T.indptr, self.T.indices,
                                      np.asarray(inside, dtype=bool))
        outside = ~inside[self.T.indices]
        bad = np.bincount(self.entry_row[outside], minlength=self.n_rows) > 0
        return ~bad


#: :func:`attractor` searches graphs with more stored entries than this layer by layer
#: (:func:`_attractor_layers`), smaller ones by one compiled search: the compiled search costs
#: a few passes over all entries, the layered one ~50 us of numpy calls per layer (a
#: 116 000-state product: 29 ms layered, 34 ms compiled; csma2-2, 1038 states and ~90 layers:
#: 5 ms layered, 0.4 ms compiled).
ATTRACTOR_LAYERS_NNZ = 200_000


def attractor(graph: SparseGraph, target: np.ndarray, *, allowed: np.ndarray | None = None,
              states: np.ndarray | None = None, greedy: bool = False, witness: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Backward breadth-first search: who can reach ``target`` with positive probability.

    Only choices with ``allowed[s*A + a]`` are used and only states in ``states`` are added
    (both default to everything). Returns ``(reach, action, distance)``, arrays ``(S,)``:
    ``reach`` (bool; includes ``target``), ``action`` (int; for a reached non-target state an
    allowed action with a successor at distance ``distance - 1``; ``-1`` elsewhere) and
    ``distance`` (int; 0 on target, ``-1`` if not reached). Following ``action`` moves closer to
    the target with positive probability from every reached state. ``greedy=True`` picks,
    among the candidate actions of a state, one with the largest probability of moving
    closer (a better starting policy for policy iteration; ties: the lowest action).
    ``witness=False``: skip the witnesses (``action`` all ``-1``; only ``reach`` and
    ``distance`` wanted -- one pass over the reached states' choices less).

    Graphs with up to ``ATTRACTOR_LAYERS_NNZ`` stored entries: one breadth-first search in
    compiled code
    (:func:`scipy.sparse.csgraph.breadth_first_order` on the reversed state graph of the
    allowed choices, from a virtual node linked to every target state), distances from the
    search tree by pointer jumping, witnesses by one pass over the stored entries: no Python
    loop per search layer (deep, small models -- a chain of 100 levels -- cost ~ one layer).
    Larger graphs: one numpy pass per layer (:func:`_attractor_layers`). With numba both run
    as compiled loops (the same results).
    """
    if _compiled_csr(graph.T):
        return _attractor_compiled(graph, target, allowed, states, greedy, witness)
    if graph.T.nnz > ATTRACTOR_LAYERS_NNZ:
        return _attractor_layers(graph, target, allowed, states, greedy)
    S, A = graph.n_states, graph.n_actions
    target = np.asarray(target, dtype=bool)
    reach = target.copy()
    action = np.full(S, -1, dtype=np.int64)
    distance = np.full(S, -1, dtype=np.int64)
    distance[reach] = 0
    if not reach.any() or S == 0:
        return reach, action, distance
    rev = graph.rev                     # row t: the choices s*A + a with P(t | s, a) > 0
    choice = rev.indices.astype(np.int64)
    keep = None
    if allowed is not None:
        keep = np.asarray(allowed, dtype=bool)[choice]
    if states is not None:
        in_states = np.asarray(states, dtype=bool)[choice // A]
        keep = in_states if keep is None else keep & in_states
    if keep is None:
        indptr, src = rev.indptr, choice // A
    else:
        cum = np.zeros(choice.size + 1, dtype=np.int64)
        np.cumsum(keep, out=cum[1:])
        indptr, src = cum[rev.indptr], choice[keep] // A
    roots = np.flatnonzero(target)
    indptr = np.concatenate([indptr, [indptr[-1] + roots.size]])
    G = sp.csr_matrix((np.ones(src.size + roots.size), np.concatenate([src, roots]), indptr),
                      shape=(S + 1, S + 1))
    order, pred = breadth_first_order(G, S, directed=True, return_predecessors=True)
    found = order[1:]
    found = found[~target[found]]
    if not found.size:
        return reach, action, distance
    reach[found] = True
    # distances: depth in the search tree (the virtual root at depth -1), by pointer jumping
    up = np.full(S + 1, S, dtype=np.int64)
    up[found] = pred[found]
    depth = np.zeros(S + 1, dtype=np.int64)
    depth[found] = 1
    live = found
    while live.size:
        nxt = up[live]
        depth[live] += depth[nxt]
        up[live] = up[nxt]
        live = live[up[live] != S]
    roots_depth = depth  # targets: depth 0 (one hop from the virtual root, not counted)
    distance[found] = roots_depth[found]
    if not witness:
        return reach, action, distance
    # witnesses: allowed choices of reached non-target states with a successor one closer
    T = graph.T
    found = np.sort(found)
    rows = (found[:, None] * A + np.arange(A)[None, :]).ravel()
    if allowed is not None:
        rows = rows[np.asarray(allowed, dtype=bool)[rows]]
    pos, owner = gather_rows(T.indptr, rows)
    rows_all = rows[owner]
    succ_d = distance[T.indices[pos]]
    cand = (succ_d >= 0) & (succ_d == distance[rows_all // A] - 1)
    cand_rows = rows_all[cand]
    if greedy:
        # (entries come row by row: cand_rows is sorted)
        head = np.concatenate(([True], cand_rows[1:] != cand_rows[:-1]))
        r = cand_rows[head]
        mass = np.add.reduceat(T.data[pos[cand]], np.flatnonzero(head)) if r.size else r
        mass_of = np.zeros(S * A)
        mass_of[r] = mass
        mass = mass_of
        st = r // A
        # per state the largest mass, lowest action first among ties: sort by (state, -mass)
        o = np.lexsort((r % A, -mass[r], st))
        r, st = r[o], st[o]
        first = np.concatenate(([True], st[1:] != st[:-1]))
        action[st[first]] = r[first] % A
    else:
        st = cand_rows // A
        first = np.concatenate(([True], st[1:] != st[:-1]))   # rows ascend: lowest action
        action[st[first]] = cand_rows[first] % A
    return reach, action, distance


def _attractor_compiled(graph: SparseGraph, target: np.ndarray, allowed: np.ndarray | None,
                        states: np.ndarray | None, greedy: bool, witness: bool
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`attractor` by the compiled kernels: the search-tree branch's results up to
    ``ATTRACTOR_LAYERS_NNZ`` entries, :func:`_attractor_layers`' above (their witnesses
    differ; each is reproduced exactly)."""
    from ltlrl.product import _graph_kernels as gk

    S, A = graph.n_states, graph.n_actions
    T, rev = graph.T, graph.rev
    target = np.asarray(target, dtype=bool)
    al = _NONE if allowed is None else np.asarray(allowed, dtype=bool)
    st = _NONE if states is None else np.asarray(states, dtype=bool)
    if T.nnz > ATTRACTOR_LAYERS_NNZ:
        return gk.attractor_layers(rev.indptr, rev.indices, T.indptr, T.indices, T.data, A,
                                   target, al, allowed is not None, st, states is not None,
                                   greedy)
    reach, distance = gk.attractor_bfs(rev.indptr, rev.indices, A, target, al,
                                       allowed is not None, st, states is not None)
    if not witness or S == 0:
        return reach, np.full(S, -1, dtype=np.int64), distance
    action = gk.attractor_witness(T.indptr, T.indices, T.data, A, distance, al,
                                  allowed is not None, greedy)
    return reach, action, distance


def _attractor_layers(graph: SparseGraph, target: np.ndarray, allowed: np.ndarray | None,
                      states: np.ndarray | None, greedy: bool
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`attractor` by one numpy pass per search layer over the frontier's entries (the
    search touches each entry once; the cost per layer is ~50 us of numpy calls, so this wins
    on large graphs, the compiled search on deep small ones)."""
    S, A = graph.n_states, graph.n_actions
    reach = np.asarray(target, dtype=bool).copy()
    if states is not None:
        states = np.asarray(states, dtype=bool)
    action = np.full(S, -1, dtype=np.int64)
    distance = np.full(S, -1, dtype=np.int64)
    distance[reach] = 0
    frontier = np.flatnonzero(reach)
    rev_ptr, rev_idx = graph.rev.indptr, graph.rev.indices
    stamp = np.empty(S, dtype=np.int64)
    level = 0
    while frontier.size:
        level += 1
        rows = rev_idx[_positions(rev_ptr, frontier)].astype(np.int64)
        if allowed is not None:
            rows = rows[allowed[rows]]
        src = rows // A
        keep = ~reach[src]
        if states is not None:
            keep &= states[src]
        rows, src = rows[keep], src[keep]
        if not rows.size:
            break
        if greedy:
            # among the candidate choices of a state take the one with the largest
            # probability of entering the already reached set (a better witness)
            pos, owner = gather_rows(graph.T.indptr, rows)
            hit = reach[graph.T.indices[pos]]
            mass = np.bincount(owner[hit], weights=graph.T.data[pos][hit], minlength=rows.size)
            order = np.lexsort((-mass, src))
            rows, src = rows[order], src[order]
            first = np.flatnonzero(np.concatenate(([True], src[1:] != src[:-1])))
            new = src[first]
            action[new] = rows[first] % A
        else:
            # one candidate per state without sorting: the last write to stamp[s] wins,
            # and exactly one position of each state then holds its own index
            k = np.arange(src.size)
            stamp[src] = k
            win = stamp[src] == k
            new = src[win]
            action[new] = rows[win] % A
        distance[new] = level
        reach[new] = True
        frontier = new
    return reach, action, distance


def prob0_max(graph: SparseGraph, target: np.ndarray) -> np.ndarray:
    """Bool mask of the states with ``Pmax(F target) = 0`` (no path to ``target``; Prob0A)."""
    reach, _, _ = attractor(graph, target, witness=False)
    return ~reach


def closed_subset(graph: SparseGraph, states: np.ndarray, keep: np.ndarray | None = None,
                  *, allowed: np.ndarray | None = None, return_rows: bool = False
                  ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Greatest ``W`` within ``states`` where every state outside ``keep`` has a choice with
    all successors in ``W`` (the states that can stay in ``states`` forever, or until they
    reach ``keep``, which is never removed). Backward propagation of dead choices, each edge
    looked at once. ``allowed`` (bool ``(S*A,)``): only these choices count;
    ``return_rows``: also return the surviving choices (bool ``(S*A,)``: allowed, of a state
    in ``W``, all successors in ``W``)."""
    S, A = graph.n_states, graph.n_actions
    if _compiled.use(graph.T.nnz):
        from ltlrl.product._graph_kernels import closed_subset_kernel
        W, rows = closed_subset_kernel(
            graph.T.indptr, graph.T.indices, graph.rev.indptr, graph.rev.indices, A,
            np.asarray(states, dtype=bool),
            np.zeros(S, dtype=bool) if keep is None else np.asarray(keep, dtype=bool),
            _NONE if allowed is None else np.asarray(allowed, dtype=bool), allowed is not None)
        return (W, rows) if return_rows else W
    W = np.asarray(states, dtype=bool).copy()
    keep = np.zeros(S, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    W |= keep
    row_alive = graph.rows_inside(W) & np.repeat(W, A)
    if allowed is not None:
        row_alive &= np.asarray(allowed, dtype=bool)
    alive_count = row_alive.reshape(S, A).sum(axis=1)
    alive_count[keep] = A + 1  # never reaches 0
    frontier = np.flatnonzero(W & (alive_count == 0))
    W[frontier] = False
    rev_ptr, rev_idx = graph.rev.indptr, graph.rev.indices
    row_stamp = np.empty(S * A, dtype=np.int64)
    state_stamp = np.empty(S, dtype=np.int64)
    while frontier.size:
        rows = rev_idx[_positions(rev_ptr, frontier)].astype(np.int64)
        rows = rows[row_alive[rows]]
        k = np.arange(rows.size)
        row_stamp[rows] = k
        rows = rows[row_stamp[rows] == k]          # each newly dead choice once
        row_alive[rows] = False
        src = rows // A
        np.subtract.at(alive_count, src, 1)
        dead = src[(alive_count[src] == 0) & W[src]]
        k = np.arange(dead.size)
        state_stamp[dead] = k
        dead = dead[state_stamp[dead] == k]        # each newly dead state once
        W[dead] = False
        frontier = dead
    if return_rows:
        return W, row_alive & np.repeat(W, A)
    return W


def prob1_max(graph: SparseGraph, target: np.ndarray, *, positive: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """States with ``Pmax(F target) = 1`` and a memoryless strategy achieving it (Prob1E).

    Greatest fixpoint ``U`` of ``U = {s : s can reach target inside U using only choices whose
    successors all lie in U}`` (Baier & Katoen Sec. 10.6). ``positive`` (optional): the states
    with ``Pmax > 0`` if already known. Returns ``(prob1, action)``: ``action[s]`` for
    ``s`` in ``prob1 \\ target`` keeps the run inside ``prob1`` and moves it closer to the
    target with positive probability, hence reaches the target almost surely; ``-1``
    elsewhere.
    """
    target = np.asarray(target, dtype=bool)
    if positive is None:
        positive, _, _ = attractor(graph, target, witness=False)
    U = np.asarray(positive, dtype=bool) | target
    while True:
        # first drop, in one pass, the states that cannot even stay in U (the target counts
        # as a place to stay); then those that cannot reach the target inside U
        U = closed_subset(graph, U, keep=target)
        allowed = graph.rows_inside(U)
        R, action, _ = attractor(graph, target, allowed=allowed, states=U, greedy=True)
        if np.array_equal(R, U):
            return U, action
        U = R


def maximal_end_components(graph: SparseGraph, states: np.ndarray | None = None,
                           allowed: np.ndarray | None = None
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Maximal end components of the sub-MDP on ``states`` with choices ``allowed``.

    An end component is a set of states ``C`` with, for each state, a non-empty set of
    choices whose successors all lie in ``C``, such that the graph they span is strongly
    connected (de Alfaro 1997; Baier & Katoen Sec. 10.6). The decomposition repeats: compute the
    SCCs of the graph of the remaining choices; drop every choice with a successor outside its
    state's SCC (or outside ``states``); drop states left without choices; until nothing
    changes.

    Returns ``(mec, inside)``: ``mec`` int ``(S,)`` -- the MEC index ``0..k-1`` of each state,
    ``-1`` for states in no end component; ``inside`` bool ``(S*A,)`` -- the choices that stay in
    their MEC (the choices of the end component).
    """
    S, A = graph.n_states, graph.n_actions
    T = graph.T
    alive = np.ones(S, dtype=bool) if states is None else np.asarray(states, dtype=bool).copy()
    rows_ok = np.repeat(alive, A)
    if allowed is not None:
        rows_ok &= np.asarray(allowed, dtype=bool)
    if _compiled.use(T.nnz):
        return _mecs_compiled(graph, alive, rows_ok)
    src_of_entry = graph.entry_row // A
    dst_of_entry = T.indices.astype(np.int64)
    while True:
        # choices with a successor outside the alive states go, and with them, in one
        # backward pass, the states left without choices and the choices into them (without
        # it every round of the loop would peel one layer: rounds ~ the width of a region)
        alive, rows_ok = closed_subset(graph, alive, allowed=rows_ok, return_rows=True)
        ent = rows_ok[graph.entry_row]
        G = sp.csr_matrix((np.ones(int(ent.sum()), dtype=np.int8),
                           (src_of_entry[ent], dst_of_entry[ent])), shape=(S, S))
        _, scc = connected_components(G, directed=True, connection="strong")
        leaves = ent & (scc[src_of_entry] != scc[dst_of_entry])
        bad_rows = np.bincount(graph.entry_row[leaves], minlength=S * A) > 0
        rows_ok &= ~bad_rows
        new_alive = alive & (np.bincount(np.flatnonzero(rows_ok) // A, minlength=S) > 0)
        if not bad_rows.any() and np.array_equal(new_alive, alive):
            break
        alive = new_alive
        rows_ok &= np.repeat(alive, A)
    return _mec_labels(alive, scc), rows_ok


def _mec_labels(alive: np.ndarray, scc: np.ndarray) -> np.ndarray:
    """MEC index ``0..k-1`` of each state (``(S,)``; ``-1`` where not ``alive``): the SCC
    labels of the surviving states, renumbered in increasing order."""
    mec = np.full(alive.size, -1, dtype=np.int64)
    if alive.any():
        _, relabel = np.unique(scc[alive], return_inverse=True)
        mec[alive] = relabel
    return mec


def _mecs_compiled(graph: SparseGraph, alive: np.ndarray, rows_ok: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`maximal_end_components`' loop with compiled steps (scipy's SCCs on the same
    CSR structure, so the same labels)."""
    from ltlrl.product._graph_kernels import mec_graph_kernel, mec_prune_kernel

    S, A = graph.n_states, graph.n_actions
    T = graph.T
    while True:
        alive, rows_ok = closed_subset(graph, alive, allowed=rows_ok, return_rows=True)
        indptr, indices = mec_graph_kernel(T.indptr, T.indices, A, rows_ok, S)
        # (float64 data: what scipy's csgraph converts to; the SCCs see only the structure)
        G = sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=(S, S))
        _, scc = connected_components(G, directed=True, connection="strong")
        rows_ok, new_alive, any_bad = mec_prune_kernel(T.indptr, T.indices, A, rows_ok, alive,
                                                       scc)
        if not any_bad and np.array_equal(new_alive, alive):
            break
        alive = new_alive
        rows_ok &= np.repeat(alive, A)
    return _mec_labels(alive, scc), rows_ok


def make_absorbing(T: sp.spmatrix, n_actions: int, states: np.ndarray) -> sp.csr_matrix:
    """``T`` (CSR ``(S*A, S)``) with every choice of the ``states`` (bool ``(S,)``) replaced
    by a self-loop of probability 1, so that a run entering them stays there.

    Reaching ``target`` before ``avoid`` in ``T`` is reaching ``target`` in
    ``make_absorbing(T, A, avoid)``; the other rows are unchanged (canonical CSR)."""
    T = sp.csr_matrix(T)
    states = np.asarray(states, dtype=bool)
    if not states.any():
        return T
    rows = np.repeat(states, n_actions)
    kept = sp.diags((~rows).astype(np.float64)) @ T
    idx = np.flatnonzero(rows)
    loops = sp.csr_matrix((np.ones(idx.size), (idx, idx // n_actions)), shape=T.shape)
    out = sp.csr_matrix(kept + loops)
    out.eliminate_zeros()
    out.sort_indices()
    return out


def quotient(T: sp.spmatrix, n_actions: int, keep: np.ndarray, goal: np.ndarray,
             enabled: np.ndarray | None = None) -> tuple[sp.csr_matrix, np.ndarray]:
    """The MDP ``T`` (CSR ``(S*A, S)``) restricted to the ``keep`` states (bool ``(S,)``,
    ``n`` of them), with every ``goal`` state (bool ``(S,)``, disjoint from ``keep``) merged
    into one absorbing state ``n`` and every other state into one absorbing state ``n + 1``.

    ``Pmax(F goal)`` from a kept state is ``Pmax(F {n})`` in the quotient whenever the
    states neither kept nor goal have ``Pmax = 0`` (e.g. the product states of an
    automaton's rejecting sink), and the same memoryless policies are optimal; solving the
    quotient never touches the rows of the merged states. ``enabled`` (bool ``(S, A)`` or
    ``None``): disabled choices are replaced by the first enabled one (as
    :func:`mask_choices`). Returns ``(Q, states)``: ``Q`` CSR ``((n+2)*A, n+2)`` (canonical,
    duplicates summed) and ``states`` ``(n,)`` the original index of each kept state.
    """
    T = sp.csr_matrix(T)
    keep = np.asarray(keep, dtype=bool)
    goal = np.asarray(goal, dtype=bool)
    S, A = T.shape[1], n_actions
    states = np.flatnonzero(keep)
    n = states.size
    local = np.full(S, n + 1, dtype=np.int64)
    local[goal] = n
    local[states] = np.arange(n)
    acts = np.arange(A)
    if enabled is None:
        src = (states[:, None] * A + acts[None, :]).ravel()
    else:
        en = np.asarray(enabled, dtype=bool)[states]
        first = en.argmax(axis=1)
        src = (states[:, None] * A + np.where(en, acts[None, :], first[:, None])).ravel()
    shape = ((n + 2) * A, n + 2)
    # (int32: the index dtype scipy gives the numpy path's matrix when its entries fit)
    if _compiled_csr(T) and max(shape[0], T.nnz + 2 * A) < np.iinfo(np.int32).max:
        from ltlrl.product._graph_kernels import quotient_kernel
        ok, indptr, indices, data = quotient_kernel(T.indptr, T.indices, T.data,
                                                    src.astype(np.int64), local, n, A)
        if ok:
            Q = sp.csr_matrix((data, indices, indptr), shape=shape)
            Q.has_canonical_format = True
            return Q, states
    pos, owner = gather_rows(T.indptr, src)
    rows = np.concatenate([owner, np.arange(n * A, (n + 2) * A)])
    cols = np.concatenate([local[T.indices[pos]], np.repeat([n, n + 1], A)])
    vals = np.concatenate([T.data[pos], np.ones(2 * A)])
    Q = sp.csr_matrix((vals, (rows, cols)), shape=((n + 2) * A, n + 2))
    Q.sum_duplicates()
    return Q, states


def transition_graph(mdp: MDPLike) -> sp.csr_matrix:
    """The support graph ``(N, N)`` (CSR, 0/1) of an MDP-like ``mdp``: an edge ``i -> j``
    iff some action moves ``i`` to ``j`` with positive probability."""
    T = sp.csr_matrix(mdp.transitions)
    n, a = mdp.n_states, mdp.n_actions
    coo = T.tocoo()
    keep = coo.data > 0
    rows = coo.row[keep] // a
    g = sp.csr_matrix((np.ones(int(keep.sum()), dtype=np.float64), (rows, coo.col[keep])),
                      shape=(n, n))
    g.sum_duplicates()
    g.data[:] = 1.0
    return g


def hop_distances(graph: sp.csr_matrix, targets: np.ndarray,
                  blocked: np.ndarray | None = None) -> np.ndarray:
    """Hop distance ``(N,)`` from every node to the nearest ``targets`` node (bool ``(N,)``)
    in the directed ``graph`` (``(N, N)``, e.g. :func:`transition_graph`), on paths whose
    every node after the first (the targets excepted) is not ``blocked``; ``inf`` where no
    target is reachable, ``0`` on the targets."""
    n = graph.shape[0]
    targets = np.asarray(targets, dtype=bool)
    idx = np.flatnonzero(targets)
    if idx.size == 0:
        return np.full(n, np.inf)
    g = graph
    if blocked is not None and np.any(blocked):
        stop = np.asarray(blocked, dtype=bool) & ~targets
        keep = sp.diags((~stop).astype(np.float64))
        g = sp.csr_matrix(g @ keep)  # drop the edges into stopped nodes
        g.eliminate_zeros()
    # distances *to* the targets: search from the targets on the reversed graph
    return csgraph.dijkstra(g.T.tocsr(), directed=True, indices=idx, unweighted=True,
                            min_only=True)
