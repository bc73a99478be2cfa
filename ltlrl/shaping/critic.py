"""Heuristic critic initialisation for the shaped actor-critic (thesis Eq. 4.33).

Two initialisations over the states of a :class:`~ltlrl.product.ProductMDP`:

``method="thesis"`` (Eq. 4.33)
    ``V(s, q) = max_i gamma ** dist(s, g_i(q))``, the maximum over the goal cells ``g_i(q)`` of
    the reach-avoid subtasks of ``q`` found by :func:`~ltlrl.shaping.decompose` (the MDP states
    whose label satisfies a subtask's goal guard). ``distance="manhattan"`` is the L1 distance
    between grid positions, as in the thesis; ``distance="shortest_path"`` is the number of
    moves in the MDP's transition graph (an edge ``s -> s'`` wherever some action reaches
    ``s'`` with positive probability) on a path that never *enters* a cell whose label
    satisfies the subtask's avoid guard (a multi-source BFS with ``scipy.sparse.csgraph``); it
    works for any MDP, gridded or not, and routes the heuristic around obstacles.

    Each automaton state is scored by its own subtasks only, so the value *drops* when the
    automaton makes progress: on the chapter-4 grid the Task-1 value at ``r1`` is ``1`` while
    the Task-2 value there, reached by the same step, is ``gamma ** dist(r1, r3)``. The
    one-step TD error of the initial critic is then negative exactly on the step that
    completes Task 1.

``method="product"`` (beyond the thesis)
    ``V(p) = gamma ** d(p)`` with ``d(p)`` the number of moves in the product graph from ``p``
    to the target product states (the accepting product states; for Büchi/parity automata also
    those whose automaton state is a recurrent target of
    :func:`~ltlrl.shaping.decompose.recurrent_targets`) on a path that never enters a
    violating product state (the rejecting sinks, or with ``violation="stay"`` the states
    entered by a violating step). This is the optimal value of the deterministic relaxation
    of the product, so it never drops when the automaton makes progress; it needs no grid
    positions (``distance`` is ignored), costs one BFS over the product.

Values on the boundary (the same for both methods): accepting product states get ``1.0``
(``gamma ** 0``, the task is done), rejecting product states ``0.0`` (no goal is reachable),
and every state from which no goal cell / target is reachable ``0.0`` (``gamma ** inf``).
Learners treat accepting and (with ``violation="terminate"``) rejecting states as terminal, so
their value never enters a TD target; for potential shaping
(:func:`~ltlrl.shaping.potential_shaping`) the potential after entering a terminal state is 0.

The heuristic is on the scale ``[0, 1]``; multiply it by the accept reward to put it on the
scale of the returns.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ltlrl.product.contract import MDPLike, check_gamma
from ltlrl.product.graph import hop_distances, transition_graph
from ltlrl.shaping.decompose import decompose, recurrent_targets

if TYPE_CHECKING:
    from ltlrl.ltl.formula import Formula
    from ltlrl.product.compose import ProductMDP
    from ltlrl.product.mdp import LabelledMDP

__all__ = ["critic_init", "goal_cells", "cell_distances", "transition_graph",
           "product_distances"]

_CHUNK = 1 << 22  # max entries of the (states x goals) block of Manhattan distances


def _check_gamma(gamma: float) -> float:
    """A discount factor in ``(0, 1]`` (:func:`ltlrl.product.contract.check_gamma`)."""
    return check_gamma(gamma, allow_zero=False)


def goal_cells(mdp: LabelledMDP, formula: Formula) -> np.ndarray:
    """Boolean mask ``(S,)`` of the MDP states whose label satisfies the propositional
    ``formula`` (evaluated once per distinct label)."""
    if hasattr(mdp, "label_table"):
        distinct, index = mdp.label_table()
        holds = np.array([bool(formula.evaluate(set(lab))) for lab in distinct], dtype=bool)
        return holds[np.asarray(index, dtype=np.int64)] if holds.size else np.zeros(
            mdp.n_states, dtype=bool)
    cache: dict[frozenset, bool] = {}
    out = np.zeros(mdp.n_states, dtype=bool)
    for s, label in enumerate(mdp.labels):
        v = cache.get(label)
        if v is None:
            v = cache[label] = bool(formula.evaluate(set(label)))
        out[s] = v
    return out


# The state graph and the BFS are the shared graph helpers of ltlrl.product.graph (kept
# importable from here under their old names).
_bfs_to = hop_distances


def cell_distances(mdp: MDPLike, targets: np.ndarray, *, distance: str = "manhattan",
                   positions: np.ndarray | None = None,
                   blocked: np.ndarray | None = None,
                   graph: sp.csr_matrix | None = None) -> np.ndarray:
    """Distance ``(S,)`` from every MDP state to the nearest state of the mask ``targets``.

    ``distance="manhattan"``: L1 distance between ``positions`` (``(S, 2)``); ``blocked`` is
    ignored. ``distance="shortest_path"``: hop distance in :func:`transition_graph` on paths
    that never enter a ``blocked`` state. ``inf`` where no target exists / is reachable.
    """
    targets = np.asarray(targets, dtype=bool)
    if distance == "manhattan":
        if positions is None:
            raise ValueError("Expected grid positions for distance='manhattan' (the MDP has "
                             "no `positions`; pass positions= or use "
                             "distance='shortest_path'), got None")
        pos = np.asarray(positions, dtype=np.float64)
        goal = pos[targets]
        out = np.full(mdp.n_states, np.inf)
        if goal.shape[0] == 0:
            return out
        step = max(1, _CHUNK // goal.shape[0])
        for lo in range(0, mdp.n_states, step):
            block = np.abs(pos[lo:lo + step, None, :] - goal[None, :, :]).sum(axis=2)
            out[lo:lo + step] = block.min(axis=1)
        return out
    if distance == "shortest_path":
        g = transition_graph(mdp) if graph is None else graph
        return hop_distances(g, targets, None if blocked is None else np.asarray(blocked, bool))
    raise ValueError(f"Expected distance 'manhattan' or 'shortest_path', got {distance!r}")


def _positions(product: ProductMDP, positions: np.ndarray | None) -> np.ndarray | None:
    pos = positions if positions is not None else getattr(product.mdp, "positions", None)
    if pos is None:
        return None
    pos = np.asarray(pos, dtype=np.float64)
    if pos.shape != (product.mdp.n_states, 2) or not np.all(np.isfinite(pos)):
        raise ValueError(f"Expected positions of shape ({product.mdp.n_states}, 2) with finite "
                         f"entries (one (x, y) per MDP state), got shape {pos.shape}")
    return pos


def _product_targets(product: ProductMDP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bool ``(S_p,)`` masks ``(target, violating, rejecting)``: the targets of
    ``method="product"`` (accepting product states and, for Büchi/parity automata, those of a
    recurrent target automaton state; never rejecting ones), the violating states (the
    rejecting ones for a product without a ``violating`` mask) and the rejecting ones."""
    accepting = np.asarray(product.accepting, dtype=bool)
    rejecting = np.asarray(product.rejecting, dtype=bool)
    q_of = np.asarray(product.automaton_state, dtype=np.int64)
    target = accepting | np.isin(q_of, sorted(recurrent_targets(product.automaton)))
    target &= ~rejecting
    violating = np.asarray(getattr(product, "violating", rejecting), dtype=bool)
    return target, violating, rejecting


def product_distances(product: ProductMDP) -> np.ndarray:
    """Hop distance ``(product.n_states,)`` from every product state to the targets of
    ``critic_init(method="product")`` (accepting product states; for Büchi/parity automata also
    the recurrent targets), on paths of the product graph that never enter a violating
    product state; ``inf`` where no target is reachable, ``0`` on the targets. It is the number
    of steps of the shortest route to acceptance if no move ever slipped."""
    target, violating, _ = _product_targets(product)
    return hop_distances(transition_graph(product), target, violating)


def determinised_log_values(product: ProductMDP, gamma: float) -> np.ndarray:
    """``log V`` ``(product.n_states,)`` of the most-likely-outcome determinisation of the
    product with one-step risks (beyond the thesis; the heuristic of ``method="risk"``).

    Every action ``a`` of a product state ``z`` becomes one deterministic move to its most
    likely successor, surviving with probability ``1 - risk(z, a)``, where ``risk`` is the
    probability that the action's next state is violating or rejecting. ``V(z)`` is the best
    product over a path of moves of ``gamma * (1 - risk)`` until a target of
    ``method="product"`` (a Dijkstra search with edge weights ``-log gamma - log(1 - risk)``),
    so routes that run along obstacles of a slippery map are worth less than safe ones.
    ``-inf`` where no target is reachable, ``0`` on the targets.
    """
    n, A = int(product.n_states), int(product.n_actions)
    T = sp.csr_matrix(product.transitions)
    target, violating, rejecting = _product_targets(product)
    bad = (violating | rejecting) & ~target
    risk = np.asarray(T @ bad.astype(np.float64)).ravel()          # (n*A,)
    # most likely successor of every row (ties: the first)
    coo = T.tocoo()
    order = np.lexsort((-coo.data, coo.row))
    first = np.ones(order.size, dtype=bool)
    first[1:] = coo.row[order][1:] != coo.row[order][:-1]
    rows, cols = coo.row[order][first], coo.col[order][first]
    src = rows // A
    keep = ~bad[cols] & ~(bad[src] | target[src])
    # edge weights (> 0: csgraph reads stored zeros as missing edges)
    w = np.maximum(-np.log(gamma) - np.log(np.maximum(1.0 - risk[rows], 1e-300)), 1e-12)
    src, dst, w = src[keep], cols[keep], w[keep]
    # several actions may reach the same successor: keep the cheapest edge
    key = src.astype(np.int64) * n + dst
    order = np.lexsort((w, key))
    uniq = np.ones(order.size, dtype=bool)
    uniq[1:] = key[order][1:] != key[order][:-1]
    sel = order[uniq]
    g = sp.csr_matrix((w[sel], (src[sel], dst[sel])), shape=(n, n))
    idx = np.flatnonzero(target)
    if idx.size == 0:
        return np.full(n, -np.inf)
    d = csgraph.dijkstra(g.T.tocsr(), directed=True, indices=idx, min_only=True)
    return -d


def critic_init(product: ProductMDP, *, gamma: float,
                method: Literal["thesis", "product", "risk"] = "thesis",
                distance: Literal["manhattan", "shortest_path"] = "manhattan",
                positions: np.ndarray | None = None) -> np.ndarray:
    """Initial critic values, one per product state, shape ``(product.n_states,)``.

    ``method="thesis"`` is Eq. 4.33, ``V(s, q) = max_i gamma ** dist(s, g_i(q))`` over the
    goal cells of the subtasks of ``q`` (:func:`~ltlrl.shaping.decompose`), with
    ``distance="manhattan"`` (grid positions: ``positions`` or ``product.mdp.positions``) or
    ``distance="shortest_path"`` (hops in the MDP graph, never entering a cell of the
    subtask's avoid guard). ``method="product"`` is ``gamma ** d`` with ``d`` the hop distance
    to acceptance in the product graph avoiding violating states. Accepting product states get
    1, rejecting ones 0 (see the module docstring for the reasons and the difference between
    the methods).
    """
    g = _check_gamma(gamma)
    if method not in ("thesis", "product", "risk"):
        raise ValueError(f"Expected method 'thesis', 'product' or 'risk', got {method!r}")
    if distance not in ("manhattan", "shortest_path"):
        raise ValueError(f"Expected distance 'manhattan' or 'shortest_path', got {distance!r}")
    accepting = np.asarray(product.accepting, dtype=bool)
    rejecting = np.asarray(product.rejecting, dtype=bool)
    q_of = np.asarray(product.automaton_state, dtype=np.int64)
    s_of = np.asarray(product.mdp_state, dtype=np.int64)

    if method == "risk":
        values = np.exp(determinised_log_values(product, g))
    elif method == "product":
        d = product_distances(product)
        values = np.where(np.isfinite(d), g ** np.where(np.isfinite(d), d, 0.0), 0.0)
    else:
        mdp = product.mdp
        pos = _positions(product, positions) if distance == "manhattan" else None
        if distance == "manhattan" and pos is None:
            raise ValueError("Expected grid positions for distance='manhattan' (the MDP has "
                             "no `positions`; pass positions= or use "
                             "distance='shortest_path'), got None")
        graph = transition_graph(mdp) if distance == "shortest_path" else None
        subtasks = decompose(product.automaton)
        values = np.zeros(product.n_states)
        for q in np.unique(q_of):
            tasks = subtasks.get(int(q), ())
            if not tasks:
                continue
            best = np.full(mdp.n_states, np.inf)
            for task in tasks:
                cells = goal_cells(mdp, task.goal)
                blocked = goal_cells(mdp, task.avoid) if distance == "shortest_path" else None
                best = np.minimum(best, cell_distances(mdp, cells, distance=distance,
                                                       positions=pos, blocked=blocked,
                                                       graph=graph))
            vq = np.where(np.isfinite(best), g ** np.where(np.isfinite(best), best, 0.0), 0.0)
            here = q_of == q
            values[here] = vq[s_of[here]]
    values[accepting] = 1.0
    values[rejecting] = 0.0
    return values
