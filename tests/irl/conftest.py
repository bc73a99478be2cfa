"""Small models for the IRL tests (built here, independent of ltlrl.envs)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ltlrl.irl import Trajectory
from ltlrl.product import LabelledMDP

MOVES = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)])  # right, up, left, down


def grid(width: int, height: int, *, slip: float = 0.0, labels: dict | None = None,
         start: int = 0) -> LabelledMDP:
    """A grid with actions right/up/left/down; with probability ``slip`` a uniformly random
    move is made instead; moves off the grid stay. State ``s = y * width + x``."""
    S, A = width * height, 4
    rows, cols, vals = [], [], []
    for s in range(S):
        x, y = s % width, s // width
        nxt = []
        for dx, dy in MOVES:
            nx, ny = x + dx, y + dy
            nxt.append(ny * width + nx if 0 <= nx < width and 0 <= ny < height else s)
        for a in range(A):
            probs = {}
            for b in range(A):
                p = (1 - slip) * (a == b) + slip / A
                if p > 0:
                    probs[nxt[b]] = probs.get(nxt[b], 0.0) + p
            for t, p in probs.items():
                rows.append(s * A + a)
                cols.append(t)
                vals.append(p)
    P = sp.csr_matrix((vals, (rows, cols)), shape=(S * A, S))
    lab = [set() for _ in range(S)]
    for atom, cells in (labels or {}).items():
        for c in cells:
            lab[c].add(atom)
    return LabelledMDP.from_sparse(P, lab, start)


def rollout(mdp, policy: np.ndarray, starts, length: int, rng: np.random.Generator,
            stop: np.ndarray | None = None) -> list[Trajectory]:
    """Sample trajectories of a policy ``(S, A)`` from the given start states, all at once
    (inverse-CDF sampling on the CSR rows); ``stop`` ends a trajectory on entering it."""
    A = mdp.n_actions
    P = mdp.transitions.tocsr()
    cum = np.cumsum(P.data)
    before = np.concatenate(([0.0], cum))
    pol_cum = np.cumsum(policy, axis=1)
    s = np.asarray(starts, dtype=np.int64).copy()
    m = s.size
    states = np.empty((m, length + 1), dtype=np.int64)
    actions = np.empty((m, length), dtype=np.int64)
    states[:, 0] = s
    for t in range(length):
        a = np.minimum((rng.random(m)[:, None] >= pol_cum[s]).sum(axis=1), A - 1)
        zero = policy[s, a] <= 0
        if zero.any():
            a[zero] = np.argmax(policy[s[zero]], axis=1)
        rows = s * A + a
        lo, hi = P.indptr[rows], P.indptr[rows + 1]
        target = before[lo] + rng.random(m) * (before[hi] - before[lo])
        k = np.clip(np.searchsorted(cum, target, side="right"), lo, hi - 1)
        actions[:, t] = a
        s = P.indices[k]
        states[:, t + 1] = s
    out = []
    for i in range(m):
        T = length
        if stop is not None:
            hit = np.flatnonzero(stop[states[i]])
            if hit.size:
                T = min(T, int(hit[0]))
        out.append(Trajectory(states[i, :T + 1], actions[i, :T]))
    return out


def action_features(S: int, A: int = 4) -> np.ndarray:
    return np.broadcast_to(np.eye(A), (S, A, A)).copy()
