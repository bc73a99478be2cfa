"""What the chapter-3 studies share: the discount, the demonstration likelihood, and the
policy averaged over visited states."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ltlrl import irl

if TYPE_CHECKING:  # the MDP contract (ltlrl.product.contract)
    from ltlrl.product import MDPLike

__all__ = ["GAMMA", "demonstration_likelihood", "visited_policy"]

#: Discount factor of every chapter-3 clustering and MaxEnt IRL (thesis Sec. 3.7).
GAMMA = 0.9


def demonstration_likelihood(mdp: MDPLike, policies: np.ndarray, weights: np.ndarray,
                             demos: list) -> float:
    """Per-step geometric-mean likelihood of the demonstrated actions under a mixture of
    policies ``(K, S, A)`` with weights ``(K,)`` (one policy: ``K = 1``)."""
    pols = np.asarray(policies, dtype=float)
    if pols.ndim == 2:
        pols = pols[None]
    w = np.asarray(weights, dtype=float).reshape(-1)
    L = irl.trajectory_log_likelihood(mdp, pols, demos, include_dynamics=False)
    L = np.asarray(L).reshape(len(demos), pols.shape[0])
    with np.errstate(divide="ignore"):
        mix = np.logaddexp.reduce(L + np.log(w)[None, :], axis=1)
    steps = sum(len(d) for d in demos)
    return float(np.exp(mix.sum() / steps))


def visited_policy(policy: np.ndarray, states: np.ndarray) -> np.ndarray:
    """The policy ``(S, A)`` averaged over the states the demonstrations visit (``(A,)``)."""
    return policy[states.ravel()].mean(axis=0)
