"""Batched sampling from sparse MDPs: next states by inverse CDF on the CSR rows.

:class:`TransitionSampler` draws ``s' ~ P(. | s, a)`` for a whole batch of ``(s, a)`` rows with
a handful of numpy calls: the CSR ``data`` array is turned once into one global cumulative sum,
and a draw for row ``k`` is ``searchsorted(cumsum, base[k] + u * width[k])`` clipped into the
row's slice (``base[k]`` = cumulative mass before the row, ``width[k]`` = the row sum). There is
no Python call per transition or per rollout. :func:`rollout` runs ``n`` episodes of a fixed
stochastic policy in parallel (actions drawn by inverse CDF on the policy rows).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlrl.learners._common import (Model, SeedLike, as_generator, check_count, check_mdp,
                                    masked_probabilities, policy_matrix, terminal_mask)
from ltlrl.product.contract import MDPLike

__all__ = ["TransitionSampler", "Rollouts", "rollout", "sample_actions"]


class TransitionSampler:
    """Vectorised next-state sampler for an MDP-like object (CSR ``(S*A, S)``).

    Args:
        mdp: any object with ``n_states``, ``n_actions``, ``transitions``, ``initial``.

    Methods:
        next_states(states, actions, rng) -> ``(n,)`` int: one ``s' ~ P(.|s, a)`` per pair.
        next_from_rows(rows, u) -> same from row indices ``s*A + a`` and uniforms ``u``.
    """

    def __init__(self, mdp: MDPLike) -> None:
        model = check_mdp(mdp)
        self.model: Model = model
        self.n_states = model.n_states
        self.n_actions = model.n_actions
        P = model.P
        self._indices = np.ascontiguousarray(P.indices, dtype=np.int64)
        indptr = P.indptr.astype(np.int64)
        self._cum = np.cumsum(P.data)
        start, end = indptr[:-1], indptr[1:]
        if np.any(end == start):  # check_mdp guarantees rows sum to 1, so never empty
            raise ValueError("Expected every (state, action) row to have a successor")
        self._first = start
        self._last = end - 1
        before = np.concatenate(([0.0], self._cum))[start]
        self._base = before
        self._width = self._cum[end - 1] - before

    def next_from_rows(self, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next states for CSR row indices ``rows`` ``(n,)`` and uniforms ``u`` in [0, 1)."""
        t = self._base[rows] + u * self._width[rows]
        k = np.searchsorted(self._cum, t, side="right")
        np.clip(k, self._first[rows], self._last[rows], out=k)
        return self._indices[k]

    def next_states(self, states: np.ndarray, actions: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
        """One ``s' ~ P(. | s, a)`` per pair; ``states``, ``actions`` int arrays ``(n,)``."""
        rows = np.asarray(states, dtype=np.int64) * self.n_actions + np.asarray(actions)
        return self.next_from_rows(rows, rng.random(rows.shape[0]))


def sample_actions(policy_cdf: np.ndarray, states: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Actions by inverse CDF: ``policy_cdf`` ``(S, A)`` cumulative policy rows, ``u`` ``(n,)``."""
    cdf = policy_cdf[states]
    a = (cdf <= u[:, None]).sum(axis=1)
    np.minimum(a, policy_cdf.shape[1] - 1, out=a)
    return a


@dataclass(frozen=True, eq=False)
class Rollouts:
    """``n`` episodes of at most ``horizon`` steps, as padded arrays.

    Attributes:
        states: ``(n, horizon + 1)`` int; ``states[i, t]`` is ``z_t``; after an episode ends the
            last state is repeated.
        actions: ``(n, horizon)`` int; ``-1`` for steps not taken.
        active: ``(n, horizon)`` bool; step ``t`` of episode ``i`` was taken.
        lengths: ``(n,)`` int number of steps taken.
        terminated: ``(n,)`` bool: the episode entered a terminal state (else it was truncated
            at the horizon).
    """

    states: np.ndarray
    actions: np.ndarray
    active: np.ndarray
    lengths: np.ndarray
    terminated: np.ndarray

    @property
    def steps(self) -> int:
        """Total number of environment steps taken."""
        return int(self.lengths.sum())


def _run(sampler: TransitionSampler, policy_cdf: np.ndarray, starts: np.ndarray, horizon: int,
         terminal: np.ndarray, rng: np.random.Generator) -> Rollouts:
    n = starts.shape[0]
    A = sampler.n_actions
    if sampler.model.enabled is not None:
        # never sample a disabled action: the policy restricted to the enabled ones
        pi = np.diff(policy_cdf, axis=1, prepend=0.0)
        policy_cdf = np.cumsum(masked_probabilities(np.clip(pi, 0.0, None), sampler.model),
                               axis=1)
    states = np.empty((n, horizon + 1), dtype=np.int64)
    actions = np.full((n, horizon), -1, dtype=np.int64)
    states[:, 0] = starts
    lengths = np.zeros(n, dtype=np.int64)
    idx = np.flatnonzero(~terminal[starts])
    z = starts[idx]
    for t in range(horizon):
        if idx.size == 0:
            break
        u = rng.random((2, idx.size))
        a = sample_actions(policy_cdf, z, u[0])
        nxt = sampler.next_from_rows(z * A + a, u[1])
        actions[idx, t] = a
        states[idx, t + 1] = nxt
        lengths[idx] += 1
        alive = ~terminal[nxt]
        if not alive.all():
            idx = idx[alive]
            z = nxt[alive]
        else:
            z = nxt
    # pad: after the end of an episode repeat its last state
    steps = np.arange(horizon + 1)
    last = states[np.arange(n), lengths]
    pad = steps[None, :] > lengths[:, None]
    states = np.where(pad, last[:, None], states)
    active = steps[None, :horizon] < lengths[:, None]
    terminated = terminal[last]
    return Rollouts(states=states, actions=actions, active=active, lengths=lengths,
                    terminated=terminated)


def rollout(mdp: MDPLike, policy: Any, *, n: int, horizon: int, terminal: Any = None,
            start: Any = None, seed: SeedLike = None) -> Rollouts:
    """Run ``n`` episodes of ``policy`` in parallel, each for at most ``horizon`` steps.

    Args:
        mdp: MDP-like object.
        policy: ``(S,)`` integer actions or ``(S, A)`` probabilities.
        n: number of episodes.
        horizon: maximal number of steps per episode.
        terminal: optional boolean mask ``(S,)``; an episode ends when it enters one.
        start: ``None`` (draw from ``mdp.initial``), a state, an ``(n,)`` int array of start
            states, or an ``(S,)`` distribution.
        seed: int or numpy Generator.

    Returns:
        :class:`Rollouts`.
    """
    model = check_mdp(mdp)
    n = check_count(n, "n")
    horizon = check_count(horizon, "horizon")
    rng = as_generator(seed)
    pi = policy_matrix(policy, model)
    term = terminal_mask(terminal, model)
    starts = start_states(model, start, n, rng)
    return _run(TransitionSampler(model), np.cumsum(pi, axis=1), starts, horizon, term, rng)


def start_states(model: Model, start: Any, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` start states from ``None`` (initial distribution), an int, an ``(n,)`` array or an
    ``(S,)`` distribution."""
    S = model.n_states
    if start is None:
        dist = model.initial
    elif isinstance(start, (int, np.integer)) and not isinstance(start, (bool, np.bool_)):
        if not 0 <= int(start) < S:
            raise ValueError(f"Expected a start state in [0, {S}), got {int(start)}")
        return np.full(n, int(start), dtype=np.int64)
    elif isinstance(start, str) and start == "uniform":
        return rng.integers(0, S, size=n)
    else:
        arr = np.asarray(start)
        if arr.shape == (n,) and np.issubdtype(arr.dtype, np.integer):
            if arr.min() < 0 or arr.max() >= S:
                raise ValueError(f"Expected start states in [0, {S}), got {arr.min()}..{arr.max()}")
            return arr.astype(np.int64)
        if arr.shape != (S,):
            raise ValueError(f"Expected start as None, 'uniform', a state, {n} start states or a "
                             f"distribution of shape ({S},), got shape {arr.shape}")
        dist = arr.astype(np.float64)
        if np.any(dist < 0) or abs(dist.sum() - 1) > 1e-8:
            raise ValueError("Expected a start distribution of non-negative numbers summing to 1")
    nz = np.flatnonzero(dist)
    if nz.size == 1:
        return np.full(n, int(nz[0]), dtype=np.int64)
    cdf = np.cumsum(dist)
    return np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"), S - 1)
