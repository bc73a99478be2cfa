"""Potential-based reward shaping (thesis Eq. 4.1, Ng, Harada and Russell 1999).

``r~(s, a, s') = r(s, a, s') + gamma * xi(s') - xi(s)``. The shaping term telescopes along a
trajectory (Eqs. 4.3-4.6): ``Q~(s, a) = Q(s, a) - xi(s)``, so the optimal policy is unchanged
(Eq. 4.7). For episodic tasks the potential *after entering a terminal state* is taken as 0
(otherwise the telescoping sum leaves ``gamma ** T xi(s_T)`` behind and the invariance can fail
when different terminal states have different potentials).

Any of the critic initialisations of :func:`~ltlrl.shaping.critic_init` is a potential.
Three forms:

- :func:`potential_shaping`: over arrays of sampled transitions;
- :func:`shaped_reward`: the expected shaped reward ``(S, A)`` of an MDP-like model (for exact
  solvers);
- :class:`PotentialShapingWrapper`: a ``gymnasium.Wrapper`` (e.g. over
  :class:`ltlrl.product.ProductEnv`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import scipy.sparse as sp

from ltlrl.product.contract import (MDPLike, check_gamma, reward_array, state_array,
                                    terminal_mask)

__all__ = ["potential_shaping", "shaped_reward", "PotentialShapingWrapper"]


def potential_shaping(reward: np.ndarray, potential: np.ndarray, states: np.ndarray,
                      next_states: np.ndarray, *, gamma: float,
                      terminal: np.ndarray | None = None) -> np.ndarray:
    """Shaped rewards of sampled transitions (Eq. 4.1).

    Args:
        reward: rewards ``r(s_t, a_t, s_{t+1})``, any shape broadcastable with ``states``.
        potential: ``(S,)`` potential ``xi`` over the states.
        states, next_states: int arrays (same shape) of state indices ``s_t`` and ``s_{t+1}``.
        gamma: discount factor.
        terminal: optional ``(S,)`` bool mask; the potential of a terminal ``s_{t+1}`` is 0.

    Returns ``reward + gamma * xi(s_{t+1}) - xi(s_t)`` as a float array.
    """
    phi = np.asarray(potential, dtype=np.float64)
    if phi.ndim != 1:
        raise ValueError(f"Expected a potential of shape (S,), got shape {phi.shape}")
    s = np.asarray(states)
    s2 = np.asarray(next_states)
    if s.shape != s2.shape:
        raise ValueError(f"Expected states and next_states of the same shape, got {s.shape} "
                         f"and {s2.shape}")
    for name, arr in (("states", s), ("next_states", s2)):
        if arr.size and (arr.min() < 0 or arr.max() >= phi.shape[0]):
            raise ValueError(f"Expected {name} in [0, {phi.shape[0]}), got values in "
                             f"[{arr.min()}, {arr.max()}]")
    nxt = phi[s2]
    if terminal is not None:
        term = np.asarray(terminal, dtype=bool)
        if term.shape != phi.shape:
            raise ValueError(f"Expected terminal of shape {phi.shape}, got {term.shape}")
        nxt = np.where(term[s2], 0.0, nxt)
    return np.asarray(reward, dtype=np.float64) + check_gamma(gamma) * nxt - phi[s]


def shaped_reward(model: MDPLike, reward: np.ndarray, potential: np.ndarray, *, gamma: float,
                  terminal: np.ndarray | None = None) -> np.ndarray:
    """Expected shaped reward ``(S, A)`` of an MDP-like ``model`` (``n_states``,
    ``n_actions``, CSR ``transitions`` ``(S*A, S)``):
    ``R(s, a) + gamma * sum_s' P(s'|s, a) xi(s') - xi(s)`` (Eq. 4.1 in expectation), with the
    potential of terminal states 0. ``reward`` is ``(S, A)`` or ``(S,)`` (broadcast),
    ``potential`` ``(S,)`` finite, ``terminal`` a bool mask ``(S,)`` or a list of states (the
    checks of :mod:`ltlrl.product.contract`)."""
    n, a = model.n_states, model.n_actions
    phi = state_array(potential, model, "potential")
    nxt = phi if terminal is None else np.where(terminal_mask(terminal, model), 0.0, phi)
    r = reward_array(reward, model)
    expected_next = (sp.csr_matrix(model.transitions) @ nxt).reshape(n, a)
    return r + check_gamma(gamma) * expected_next - phi[:, None]


class PotentialShapingWrapper(gym.Wrapper):
    """Adds ``gamma * xi(obs') - xi(obs)`` to every reward of ``env`` (Eq. 4.1).

    ``potential`` is either a callable ``observation -> float``, or, with ``product`` given,
    an array ``(product.n_states,)`` over the states of a :class:`~ltlrl.product.ProductMDP`
    (e.g. :func:`~ltlrl.shaping.critic_init`); observations ``(s, q)`` (as produced by
    :class:`~ltlrl.product.ProductEnv`, built with the product's own automaton so that the
    automaton states agree) are then looked up with ``product.index(s, q)`` (for a product
    composed with ``violation="stay"``, a cell only ever entered by a violating step is looked
    up in its violating copy).
    The potential after a terminating step is 0 (a truncated step keeps it). The unshaped
    reward is in ``info["unshaped_reward"]``.
    """

    def __init__(self, env: gym.Env, potential: Callable[[Any], float] | np.ndarray, *,
                 gamma: float, product=None):
        super().__init__(env)
        self.gamma = float(gamma)
        if product is not None:
            table = np.asarray(potential, dtype=np.float64)
            if table.shape != (product.n_states,):
                raise ValueError(f"Expected a potential of shape ({product.n_states},) over "
                                 f"the product states, got {table.shape}")

            stay = getattr(product, "violation", "sink") == "stay"

            def lookup(obs, _t=table, _p=product, _stay=stay):
                s, q = int(obs[0]), int(obs[1])
                i = _p.index(s, q)
                if i < 0 and _stay:  # only entered by a violating step: its violating copy
                    i = _p.index(s, q, violated=True)
                if i < 0:
                    raise ValueError(f"Expected an observation (s, q) reachable in the "
                                     f"product, got ({s}, {q})")
                return float(_t[i])

            self._phi = lookup
        elif callable(potential):
            self._phi = potential
        else:
            raise ValueError("Expected a callable potential, or an array together with "
                             f"product=, got {type(potential).__name__}")
        self._last = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._last = float(self._phi(obs))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        nxt = 0.0 if terminated else float(self._phi(obs))
        shaped = float(reward) + self.gamma * nxt - self._last
        self._last = nxt
        info = dict(info)
        info["unshaped_reward"] = reward
        return obs, shaped, terminated, truncated, info
