"""REINFORCE with the baselines of thesis Eqs. 2.40-2.50 (tabular softmax policy, Eq. 4.34).

``theta += alpha * g_hat`` with, over ``m`` rollouts ``tau_i`` of at most ``T`` steps
(``grad log pi(a|z) = onehot(a) - pi(.|z)`` for the softmax of ``theta[z]``):

- ``baseline="none"`` -- Eq. 2.40: ``g = 1/m sum_i (sum_t grad log pi(a_t|z_t)) R(tau_i)``;
- ``"mean"`` -- Eqs. 2.42-2.43: ``R(tau_i) - b`` with ``b`` the mean return of the batch
  (the leave-one-out mean of the other ``m - 1`` returns, so that the estimate stays unbiased);
- ``"optimal"`` -- the minimum-variance constant baseline of [15] (below Eq. 2.46),
  per parameter ``b_k = sum_i g_ik^2 R_i / sum_i g_ik^2`` with ``g_i = grad log P(tau_i)``
  (estimated from the same batch, which biases the estimate by ``O(1/m)``);
- ``"reward_to_go"`` -- Eq. 2.48 with ``b = 0``: each action is weighted by the (discounted,
  Eq. 2.50) return from its time step on;
- ``"state"`` -- Eq. 2.48/2.50 with a state-dependent baseline ``b(z_t)``: a running Monte
  Carlo estimate of ``V(z)`` (Eq. 2.25 with rate ``beta``).

``R(tau)`` is the discounted return ``sum_t gamma^t r_t``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ltlrl.learners._common import (SeedLike, as_generator, check_count, check_gamma,
                                    check_positive)
from ltlrl.learners._task import episode_stats, make_task
from ltlrl.learners.actor_critic import softmax
from ltlrl.learners.history import TrainingHistory
from ltlrl.learners.sampling import _run, start_states
from ltlrl.product.contract import MDPLike

__all__ = ["reinforce", "BASELINES"]

BASELINES = ("none", "mean", "optimal", "reward_to_go", "state")


def _gradient(pi: np.ndarray, ro: Any, r_steps: np.ndarray, gamma: float, baseline: str,
              b_state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum over the batch of the REINFORCE terms (``m * g_hat``), shape ``(S, A)``, and the
    returns-to-go ``G`` ``(m, T)``. ``b_state`` is the state baseline for ``"state"``."""
    S, A = pi.shape
    m, T = ro.actions.shape
    act = ro.active
    z = ro.states[:, :-1][act]
    a = ro.actions[act]
    R = np.zeros((m, T))
    R[act] = r_steps
    # returns-to-go G_t = sum_{k>=t} gamma^(k-t) r_k (Eq. 2.50)
    G = np.zeros((m, T))
    run = np.zeros(m)
    for t in range(T - 1, -1, -1):
        run = R[:, t] + gamma * run
        G[:, t] = run
    ret = G[:, 0]
    if baseline == "none":
        weights = np.broadcast_to(ret[:, None], (m, T))[act]
    elif baseline == "mean":
        # Eq. 2.43 with the leave-one-out mean of the other m - 1 returns (unbiased)
        loo = (ret.sum() - ret) / (m - 1) if m > 1 else np.zeros(m)
        weights = np.broadcast_to((ret - loo)[:, None], (m, T))[act]
    elif baseline == "reward_to_go":
        weights = G[act]
    elif baseline == "state":
        weights = G[act] - b_state[z]
    else:
        weights = None
    if weights is not None:
        sw = np.bincount(z, weights=weights, minlength=S)
        grad = np.bincount(z * A + a, weights=weights, minlength=S * A).reshape(S, A)
        grad -= pi * sw[:, None]
        return grad, G
    # "optimal": per-episode score vectors g_i = sum_t (onehot(a_t) - pi(z_t)) at rows z_t
    ep = np.broadcast_to(np.arange(m)[:, None], (m, T))[act]
    gi = np.zeros((m, S * A))
    np.add.at(gi, (ep, z * A + a), 1.0)
    sub = np.zeros((m, S))
    np.add.at(sub, (ep, z), 1.0)
    gi -= (sub[:, :, None] * pi[None]).reshape(m, S * A)
    g2 = gi ** 2
    den = g2.sum(axis=0)
    b = np.divide(g2.T @ ret, den, out=np.zeros(S * A), where=den > 0)
    return (gi * (ret[:, None] - b[None, :])).sum(axis=0).reshape(S, A), G


def reinforce(mdp: MDPLike, reward: Any = None, *, gamma: float, iterations: int,
              rollouts: int = 10, horizon: int = 100, alpha: float = 1.0,
              baseline: str = "state", beta: float = 0.1, terminal: Any = None,
              success: Any = None, seed: SeedLike = None,
              progress: bool = True) -> TrainingHistory:
    """Train a tabular softmax policy with REINFORCE (see the module docstring).

    Args:
        mdp: MDP-like object; reward: TaskReward (default) or array (with ``terminal``).
        gamma: discount; iterations: policy updates; rollouts: ``m`` episodes per update;
        horizon: ``T``; alpha: step size; baseline: one of :data:`BASELINES`;
        beta: rate of the state baseline (``baseline="state"``).

    Returns:
        :class:`TrainingHistory`; ``extra["theta"]`` ``(S, A)``; ``value`` is the state
        baseline for ``"state"`` (else ``None``).
    """
    if baseline not in BASELINES:
        raise ValueError(f"Expected baseline in {BASELINES}, got {baseline!r}")
    task = make_task(mdp, reward, terminal=terminal, success=success)
    g = check_gamma(gamma)
    iterations = check_count(iterations, "iterations", minimum=0)
    m = check_count(rollouts, "rollouts")
    T = check_count(horizon, "horizon")
    alpha = check_positive(alpha, "alpha")
    beta = check_positive(beta, "beta")
    rng = as_generator(seed)
    S, A = task.model.n_states, task.model.n_actions
    theta = np.zeros((S, A))
    if task.model.enabled is not None:
        theta[~task.model.enabled] = -np.inf   # softmax 0: a disabled action is never taken
    b_state = np.zeros(S)
    records = []
    steps = 0
    for _ in tqdm(range(iterations), desc="reinforce", disable=not progress, leave=False):
        pi = softmax(theta)
        ro = _run(task.sampler, np.cumsum(pi, axis=1), start_states(task.model, None, m, rng),
                  T, task.terminal, rng)
        r_steps = task.step_rewards(ro.states[:, :-1][ro.active],
                                    ro.actions[ro.active], ro.states[:, 1:][ro.active])
        grad, G = _gradient(pi, ro, r_steps, g, baseline, b_state)
        act = ro.active
        z = ro.states[:, :-1][act]
        theta += (alpha / m) * grad
        if baseline == "state":
            cnt = np.bincount(z, minlength=S)
            seen = cnt > 0
            mean_g = np.bincount(z, weights=G[act], minlength=S)
            b_state[seen] += beta * (mean_g[seen] / cnt[seen] - b_state[seen])
        steps += ro.steps
        records.append(episode_stats(task, ro, r_steps, g))
    return TrainingHistory.from_records(
        records, episodes_per_iteration=m, policy=softmax(theta),
        value=b_state.copy() if baseline == "state" else None, steps=steps,
        extra={"theta": theta.copy(), "baseline": baseline})
