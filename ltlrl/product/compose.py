"""Product of a labelled MDP with a deterministic automaton (the reachable part).

This is the augmented state space ``S x Q`` of thesis chapter 4 (Sec. 4.4: ``z = (s, q)``
with the task automaton ``(Q, Sigma, delta, q0, F)`` of Sec. 4.3), restricted to the pairs a
run can reach.

Convention (Storm / PRISM; Baier & Katoen Ch. 10, with the first label read): the
automaton reads the label of every state the path visits, the first one included, so

- the initial product state is ``(s0, step(q0, L(s0)))``,
- ``(s, q) --a--> (s', step(q, L(s')))`` with probability ``P(s' | s, a)``.

With ``violation="stay"`` a step whose label would send the automaton into a rejecting sink
keeps the automaton state instead (the thesis's soft obstacles, chapter 4: the agent may cross
an obstacle at a penalty). Such a step enters a *violating copy* ``(s', q, violated)`` of the
product state, so that :attr:`ProductMDP.violating` marks exactly the states entered by a
violating step (a state ``(s', q)`` can be entered both by a violating and by a regular step,
e.g. for ``G(a -> X !a)``); the copy behaves like ``(s', q)`` afterwards.

Construction (vectorised numpy, no Python loop per state or transition): the automaton
successors come from ``automaton.transition_table`` over the MDP's distinct labels, giving a
``(|Q|, S)`` table of ``step(q, L(s'))``. Small products (see :data:`FULL_PRODUCT_LIMIT`) are
built over all pairs at once and pruned to the part reachable from the initial pair with one
breadth-first search (:func:`scipy.sparse.csgraph.breadth_first_order`); larger ones by a
breadth-first search by frontier, where each layer takes the CSR row slices of all frontier
states at once, so that only reachable pairs are touched. Either way states are numbered in
breadth-first order from the initial state.

With numba (:func:`ltlrl._compiled.use`: installed, and at least ``MIN_ENTRIES`` stored
entries) both searches run as compiled loops
(:mod:`ltlrl.product._compose_kernels`) that touch only reachable pairs and write the CSR rows
as they go; they give bit-identical products (same numbering, same arrays), 2-4x faster.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from scipy.sparse.csgraph import breadth_first_order

from .. import _compiled
from .graph import gather_rows
from .mdp import LabelledMDP

__all__ = ["ProductMDP", "compose"]

_VIOLATION_MODES = ("sink", "stay")


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class ProductMDP:
    """The reachable product ``M x A`` of a labelled MDP and a deterministic automaton.

    Attributes:
        n_states: number ``S_p`` of reachable product states.
        n_actions: ``A`` (the MDP's actions).
        transitions: CSR ``(S_p*A, S_p)``; row ``i*A + a`` is ``P(. | i, a)``.
        mdp_state, automaton_state: int arrays ``(S_p,)``: product state ``i`` is
            ``(mdp_state[i], automaton_state[i])``.
        initial: index of ``(s0, step(q0, L(s0)))``.
        accepting: bool ``(S_p,)``: the automaton state is an accepting sink (every word from
            there is accepted); for a finite-semantics automaton (``acceptance == "finite"``)
            every accepting automaton state.
        rejecting: bool ``(S_p,)``: the automaton state is a rejecting sink.
        violating: bool ``(S_p,)``: states entered by a step whose label violates the task
            (equals ``rejecting`` for ``violation="sink"``; the violating copies for
            ``"stay"``).
        automaton: the automaton; mdp: the labelled MDP; violation: ``"sink"`` or ``"stay"``.

    States are numbered in breadth-first order from ``initial`` (so ``initial == 0``).
    """

    n_states: int
    n_actions: int
    transitions: sp.csr_matrix
    mdp_state: np.ndarray
    automaton_state: np.ndarray
    initial: int
    accepting: np.ndarray
    rejecting: np.ndarray
    violating: np.ndarray
    automaton: Any
    mdp: LabelledMDP
    violation: str
    _sorted_keys: np.ndarray = field(repr=False)
    _sorted_ids: np.ndarray = field(repr=False)

    def index(self, s: int, q: int, *, violated: bool = False) -> int:
        """Product index of ``(s, q)``, or ``-1`` if that pair is not reachable.

        ``violated=True`` asks for the violating copy (only ``violation="stay"`` has them).
        """
        S, Q = self.mdp.n_states, self.automaton.n_states
        if not (0 <= int(s) < S and 0 <= int(q) < Q):
            raise ValueError(f"Expected 0 <= s < {S} and 0 <= q < {Q}, got s={s}, q={q}")
        V = 2 if self.violation == "stay" else 1
        if violated and V == 1:
            return -1
        key = (int(s) * Q + int(q)) * V + int(bool(violated))
        k = int(np.searchsorted(self._sorted_keys, key))
        if k < self._sorted_keys.size and self._sorted_keys[k] == key:
            return int(self._sorted_ids[k])
        return -1

    @property
    def enabled(self) -> np.ndarray | None:
        """Bool ``(S_p, A)``: the MDP's enabled actions of each product state's MDP state
        (:attr:`LabelledMDP.enabled`), or ``None`` when every action is enabled."""
        mask = getattr(self.mdp, "enabled", None)
        if mask is None:
            return None
        out = mask[self.mdp_state]
        out.flags.writeable = False
        return out

    @property
    def labels(self) -> tuple[frozenset[str], ...]:
        """``L(mdp_state[i])`` for every product state."""
        labs = self.mdp.labels
        return tuple(labs[s] for s in self.mdp_state)

    def __repr__(self) -> str:
        return (f"ProductMDP(n_states={self.n_states}, n_actions={self.n_actions}, "
                f"transitions={self.transitions.nnz} nonzeros, automaton states="
                f"{self.automaton.n_states}, violation={self.violation!r})")


def _automaton_masks(automaton: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(accepting, rejecting)`` bool arrays over automaton states (see ProductMDP)."""
    Q = int(automaton.n_states)
    acc = np.zeros(Q, dtype=bool)
    if automaton.acceptance == "finite":
        for q in range(Q):
            acc[q] = bool(automaton.graph.nodes[q].get("accepting", False))
    else:
        acc[list(automaton.accepting_sinks())] = True
    rej = np.zeros(Q, dtype=bool)
    rej[list(automaton.rejecting_sinks())] = True
    return acc, rej


#: Products with at most this many candidate entries (``nnz(T) * |Q|``, twice that with
#: ``violation="stay"``) are built over all pairs at once and pruned to the reachable part
#: with one breadth-first search in C (scipy.sparse.csgraph); larger ones by the frontier
#: search, which only ever touches reachable pairs.
FULL_PRODUCT_LIMIT = 6_000_000


def _csr(data, indices, indptr, shape) -> sp.csr_matrix:
    big = max(shape[0], shape[1], indices.size) >= 2**31 - 1
    dtype = np.int64 if big else np.int32
    P = sp.csr_matrix((data, indices.astype(dtype), indptr.astype(dtype)), shape=shape)
    P.has_sorted_indices = False
    P.sort_indices()
    return P


def _reachable_full(T, A, S, Q, V, delta, viol, k0):
    """All pairs at once, then the reachable part in breadth-first order from ``k0``.

    Internally pairs are numbered ``(q * V + v) * S + s`` so that the candidate entries are
    ``|Q| * V`` plain copies of ``T``'s entries (no gather); the returned keys use the
    ``(s * Q + q) * V + v`` numbering of :func:`compose`.
    """
    nnz = int(T.nnz)
    QV = Q * V
    K = S * QV
    t = np.tile(T.indices.astype(np.int64), QV)               # successor MDP state
    flat = np.repeat(np.arange(QV, dtype=np.int64) // V * S, nnz)
    flat += t                                                  # q_src * S + t
    succ = delta.ravel()[flat]                                 # successor automaton state
    succ *= V
    if V > 1:
        succ += viol.ravel()[flat]
    del flat
    succ *= S
    succ += t                                                  # successor pair, internal
    del t
    state_ptr = T.indptr[::A].astype(np.int64)                 # (S+1,) entries per MDP state
    full_ptr = np.empty(K + 1, dtype=np.int64)
    full_ptr[:-1] = (np.arange(QV, dtype=np.int64)[:, None] * nnz
                     + state_ptr[None, :-1]).ravel()
    full_ptr[-1] = QV * nnz
    s0, rest = k0 // QV, k0 % QV
    start = rest * S + s0
    G = sp.csr_matrix((np.ones(succ.size, dtype=np.int8), succ, full_ptr), shape=(K, K))
    order = np.asarray(breadth_first_order(G, start, directed=True,
                                           return_predecessors=False), dtype=np.int64)
    n = order.size
    pid = np.full(K, -1, dtype=np.int64)
    pid[order] = np.arange(n)
    pos, _ = gather_rows(full_ptr, order)
    s_of = order % S
    row_len = np.diff(T.indptr).astype(np.int64).reshape(S, A)
    indptr = np.zeros(n * A + 1, dtype=np.int64)
    np.cumsum(row_len[s_of].ravel(), out=indptr[1:])
    P = _csr(T.data[pos % nnz].astype(np.float64), pid[succ[pos]], indptr, (n * A, n))
    qv = order // S
    keys = s_of * QV + qv
    return keys, P


def _reachable_frontier(T, A, S, Q, V, delta, viol, k0):
    """Breadth-first search by frontier: each layer takes the CSR row slices of all frontier
    states at once; only reachable pairs are ever touched."""
    n_keys = S * Q * V
    pid = np.full(n_keys, -1, dtype=np.int64)
    pid[k0] = 0
    n = 1
    frontier = np.array([k0], dtype=np.int64)
    layer_keys = [frontier]
    layer_succ = []
    layer_data = []
    layer_lens = []
    row_len = np.diff(T.indptr).astype(np.int64)
    actions = np.arange(A, dtype=np.int64)
    while frontier.size:
        s = frontier // (Q * V)
        q = (frontier // V) % Q
        rows = (s[:, None] * A + actions[None, :]).ravel()
        pos, owner = gather_rows(T.indptr, rows)
        t = T.indices[pos].astype(np.int64)
        qs = q[owner // A]
        k2 = (t * Q + delta[qs, t]) * V + viol[qs, t]
        layer_succ.append(k2)
        layer_data.append(T.data[pos])
        layer_lens.append(row_len[rows])
        fresh = np.unique(k2[pid[k2] < 0])
        pid[fresh] = np.arange(n, n + fresh.size)
        n += fresh.size
        frontier = fresh
        if fresh.size:
            layer_keys.append(fresh)
    keys = np.concatenate(layer_keys)
    indptr = np.zeros(n * A + 1, dtype=np.int64)
    np.cumsum(np.concatenate(layer_lens), out=indptr[1:])
    P = _csr(np.concatenate(layer_data).astype(np.float64), pid[np.concatenate(layer_succ)],
             indptr, (n * A, n))
    return keys, P


def _reachable_compiled(T, A, S, Q, V, delta, viol, k0, *, full):
    """The compiled kernels' version of ``_reachable_full`` (``full=True``) or
    ``_reachable_frontier``: the same keys and CSR matrix, plus each state's MDP state and
    ``q * V + v`` part and the sorted keys with their ids (``keys[argsort(keys)]``,
    ``argsort(keys)``)."""
    from . import _compose_kernels as ck

    dv = np.ascontiguousarray(delta * V + viol, dtype=np.int64)
    width = int(np.diff(T.indptr[::A]).max(initial=0))    # stored entries per MDP state
    long = width > ck.SHORT
    limit = 2**31 - 1
    if full:
        # Rows written during the search into buffers sized by the bounds n <= S*Q*V,
        # nnz <= Q*V*nnz(T), then shrunk in place (realloc; untouched pages cost nothing).
        cap_rows, cap_nnz = S * Q * V * A + 1, Q * V * int(T.nnz)
        dtype = np.int64 if max(cap_rows, cap_nnz) >= limit else np.int32
        indptr = np.empty(cap_rows, dtype=dtype)
        indices = np.empty(cap_nnz, dtype=dtype)
        data = np.empty(cap_nnz, dtype=np.float64)
        kern = ck.product_full_long if long else ck.product_full
        keys, state, cpart, pid, nnz = kern(T.indptr, T.indices, T.data, A, S, Q, V, dv, k0,
                                            indptr, indices, data)
        n = keys.size
        for arr, size in ((indptr, n * A + 1), (indices, nnz), (data, nnz)):
            arr.resize(size, refcheck=False)
        if dtype == np.int64 and max(n * A, n, int(nnz)) < limit:
            indptr, indices = indptr.astype(np.int32), indices.astype(np.int32)
    else:
        keys, state, cpart, pid, nnz = ck.bfs_frontier(T.indptr, T.indices, A, S, Q, V, dv, k0)
        n = keys.size
        dtype = np.int64 if max(n * A, n, int(nnz)) >= limit else np.int32
        indptr = np.empty(n * A + 1, dtype=dtype)
        indices = np.empty(int(nnz), dtype=dtype)
        data = np.empty(int(nnz), dtype=np.float64)
        kern = ck.assemble_long if long else ck.assemble
        kern(T.indptr, T.indices, T.data, A, Q, V, dv, state, cpart, pid, indptr, indices, data)
    P = sp.csr_matrix((data, indices, indptr), shape=(n * A, n))
    P.has_sorted_indices = True
    sorted_keys, sorted_ids = ck.sorted_keys(pid, n)
    return keys, P, state, cpart, sorted_keys, sorted_ids


def compose(mdp: LabelledMDP, automaton: Any, *, violation: str = "sink") -> ProductMDP:
    """The reachable product MDP of ``mdp`` and a deterministic complete ``automaton``.

    Args:
        mdp: a :class:`LabelledMDP` (``S`` states, ``A`` actions).
        automaton: an ``ltlrl.ltl.Automaton`` (anything with ``n_states``, ``initial``,
            ``atoms``, ``acceptance``, ``graph``, ``transition_table``, ``accepting_sinks``,
            ``rejecting_sinks``).
        violation: ``"sink"`` (the automaton enters its rejecting sink) or ``"stay"`` (a
            violating step keeps the automaton state; see the module docstring). This is
            what the *product* does with a violating step (its structure); what an episode
            does with it -- ends or pays a penalty -- is the ``violation="terminate" |
            "penalty"`` of ``TaskReward`` and ``ProductEnv`` (``"penalty"`` needs
            ``"stay"`` here).

    Returns:
        A :class:`ProductMDP` with the convention ``(s0, step(q0, L(s0)))`` /
        ``(s, q) --a--> (s', step(q, L(s')))``.

    Raises:
        ValueError: an unknown ``violation``; an automaton atom the MDP does not know
            (declare atoms that hold nowhere with ``LabelledMDP(..., atoms=...)``).
    """
    if violation not in _VIOLATION_MODES:
        raise ValueError(f"Expected violation='sink' or 'stay', got {violation!r}")
    if not isinstance(mdp, LabelledMDP):
        raise ValueError(f"Expected a LabelledMDP, got {type(mdp).__name__}")
    missing = sorted(set(automaton.atoms) - set(mdp.atoms))
    if missing:
        raise ValueError(
            f"Expected every atom of the task to be an atom of the MDP, got {missing} which "
            f"label no state (the MDP has {sorted(mdp.atoms)}); declare atoms that hold "
            "nowhere with LabelledMDP(..., atoms=...)")
    S, A = mdp.n_states, mdp.n_actions
    Q = int(automaton.n_states)
    T = mdp.transitions
    distinct, label_index = mdp.label_table()
    table = np.asarray(automaton.transition_table(list(distinct)), dtype=np.int64)
    if table.shape != (Q, len(distinct)):
        raise ValueError(f"Expected automaton.transition_table to have shape "
                         f"({Q}, {len(distinct)}), got {table.shape}")
    acc_q, rej_q = _automaton_masks(automaton)
    delta = table[:, label_index]                      # (Q, S): state after entering s
    if violation == "stay":
        V = 2
        viol = rej_q[delta] & ~rej_q[:, None]          # (Q, S): entering s from q violates
        delta = np.where(viol, np.arange(Q)[:, None], delta)
        viol = viol.astype(np.int64)
    else:
        V = 1
        viol = np.zeros((Q, S), dtype=np.int64)

    q_init = int(automaton.initial)
    s0 = int(mdp.initial)
    k0 = (s0 * Q + int(delta[q_init, s0])) * V + int(viol[q_init, s0])
    full_size = int(T.nnz) * Q * V
    if _compiled.use(full_size):
        keys, P, mdp_state, qv, sorted_keys, sorted_ids = _reachable_compiled(
            T, A, S, Q, V, delta, viol, k0, full=full_size <= FULL_PRODUCT_LIMIT)
        aut_state = qv >> 1 if V == 2 else qv
        flag = (qv & 1).astype(bool) if V == 2 else np.zeros(qv.size, dtype=bool)
    else:
        if full_size <= FULL_PRODUCT_LIMIT:
            keys, P = _reachable_full(T, A, S, Q, V, delta, viol, k0)
        else:
            keys, P = _reachable_frontier(T, A, S, Q, V, delta, viol, k0)
        mdp_state = keys // (Q * V)
        aut_state = (keys // V) % Q
        flag = (keys % V).astype(bool)
        order = np.argsort(keys)
        sorted_keys, sorted_ids = keys[order], order.astype(np.int64)
    n = keys.size
    for arr in (P.data, P.indices, P.indptr):
        _readonly(arr)
    rejecting = rej_q[aut_state]
    violating = flag if violation == "stay" else rejecting.copy()
    return ProductMDP(
        n_states=int(n),
        n_actions=A,
        transitions=P,
        mdp_state=_readonly(mdp_state),
        automaton_state=_readonly(aut_state),
        initial=0,
        accepting=_readonly(acc_q[aut_state]),
        rejecting=_readonly(rejecting),
        violating=_readonly(violating),
        automaton=automaton,
        mdp=mdp,
        violation=violation,
        _sorted_keys=_readonly(sorted_keys),
        _sorted_ids=_readonly(sorted_ids),
    )
