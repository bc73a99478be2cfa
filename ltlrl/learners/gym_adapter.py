"""Gymnasium environments with discrete observations in the tabular learners.

Two routes:

- :func:`tabular_model` -- environments that expose their model as
  ``env.unwrapped.P[s][a] = [(prob, next_state, reward, done), ...]`` (FrozenLake,
  CliffWalking, Taxi, ``ltlrl/GridWorld-v0``) become a :class:`TabularModel`: a
  :class:`~ltlrl.product.LabelledMDP` (via ``LabelledMDP.from_gymnasium``), the expected reward
  ``(S, A)`` and the terminal mask, ready for every DP and sampling function of
  :mod:`ltlrl.learners` (and for :func:`ltlrl.product.compose` with an LTL task);
- :func:`gym_q_learning` -- any env with ``Discrete`` observation and action spaces, learned
  from ``env.step`` samples only (one Python step per transition: this is the slow path, for
  environments without a model).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ltlrl.learners._common import SeedLike, as_generator, check_count, check_gamma
from ltlrl.product.contract import MDPLike

__all__ = ["TabularModel", "tabular_model", "gym_q_learning"]


@dataclass(frozen=True, eq=False)
class TabularModel:
    """A gymnasium environment's model as arrays.

    Attributes:
        mdp: :class:`~ltlrl.product.LabelledMDP` (terminal states absorbing).
        reward: ``(S, A)`` expected environment reward ``sum_k p_k * r_k`` over ``P[s][a]``.
        terminal: ``(S,)`` bool: states entered by a transition with ``done=True``.
    """

    mdp: MDPLike
    reward: np.ndarray
    terminal: np.ndarray


def _discrete_n(space: Any, what: str) -> int:
    n = getattr(space, "n", None)
    if n is None:
        raise ValueError(f"Expected a Discrete {what} space, got {space!r}")
    return int(n)


def tabular_model(env: Any, labeller: Callable[[int], Iterable[str]] | None = None, *,
                  initial: int | None = None) -> TabularModel:
    """The model of a gymnasium env with ``env.unwrapped.P`` (toy-text convention).

    Args:
        env: the environment (wrappers are looked through with ``env.unwrapped``).
        labeller: ``labeller(s)`` -> atoms holding in observation ``s`` (default: none), for
            composing with LTL tasks.
        initial: the initial state (default: the env's single start state).
    """
    from ltlrl.product import LabelledMDP  # lower stage

    base = getattr(env, "unwrapped", env)
    P = getattr(base, "P", None)
    if P is None:
        raise ValueError(f"Expected an environment exposing its model as env.unwrapped.P, got "
                         f"{type(base).__name__} without P (use gym_q_learning for sample-based "
                         "learning)")
    S = _discrete_n(getattr(base, "observation_space", None), "observation")
    A = _discrete_n(getattr(base, "action_space", None), "action")
    mdp = LabelledMDP.from_gymnasium(env, labeller or (lambda s: ()), initial=initial)
    reward = np.zeros((S, A))
    terminal = np.zeros(S, dtype=bool)
    for s in range(S):
        for a in range(A):
            for prob, nxt, r, done in P[s][a]:
                reward[s, a] += float(prob) * float(r)
                if done and prob > 0:
                    terminal[int(nxt)] = True
    reward[terminal] = 0.0
    return TabularModel(mdp=mdp, reward=reward, terminal=terminal)


def gym_q_learning(env: Any, *, episodes: int, gamma: float, alpha: float = 0.1,
                   epsilon: float = 0.1, max_steps: int | None = None, seed: SeedLike = None,
                   progress: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Tabular epsilon-greedy Q-learning from ``env.step`` samples (Discrete spaces).

    Returns ``(q (S, A), episode returns (episodes,))``. ``seed`` seeds both the env (first
    ``reset``) and the exploration.
    """
    episodes = check_count(episodes, "episodes")
    g = check_gamma(gamma)
    rng = as_generator(seed)
    S = _discrete_n(env.observation_space, "observation")
    A = _discrete_n(env.action_space, "action")
    q = np.zeros((S, A))
    returns = np.zeros(episodes)
    env_seed = int(rng.integers(2**31))
    for ep in tqdm(range(episodes), desc="q-learning (gym)", disable=not progress, leave=False):
        obs, _ = env.reset(seed=env_seed if ep == 0 else None)
        total, t = 0.0, 0
        while True:
            s = int(obs)
            if rng.random() < epsilon:
                a = int(rng.integers(A))
            else:
                row = q[s]
                a = int(rng.choice(np.flatnonzero(row == row.max())))
            obs, r, terminated, truncated, _ = env.step(a)
            s1 = int(obs)
            target = float(r) + (0.0 if terminated else g * q[s1].max())
            q[s, a] += alpha * (target - q[s, a])
            total += float(r)
            t += 1
            if terminated or truncated or (max_steps is not None and t >= max_steps):
                break
        returns[ep] = total
    return q, returns
