"""Sample-based policy evaluation: Monte Carlo (Eqs. 2.23-2.25) and TD(0) (Eqs. 2.26-2.27).

Both evaluate a fixed policy from episodes sampled in batches (``n_envs`` episodes at once,
vectorised; see :mod:`ltlrl.learners.sampling`). Episodes end on entering a terminal state or
after ``horizon`` steps. Monte Carlo uses the visits of a truncated episode only while at least
half of the horizon remains (so a return misses at most ``gamma ** (horizon/2) * max|G|``);
TD(0) bootstraps from its estimate and has no truncation bias.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ltlrl.learners._common import (SeedLike, as_generator, check_count, check_gamma,
                                    check_positive, policy_matrix)
from ltlrl.learners._task import make_task
from ltlrl.learners.sampling import _run, start_states
from ltlrl.product.contract import MDPLike

__all__ = ["monte_carlo_evaluation", "td0"]


def _batches(episodes: int, n_envs: int) -> list[int]:
    full, rest = divmod(episodes, n_envs)
    return [n_envs] * full + ([rest] if rest else [])


def _rate(alpha: Any, name: str = "alpha") -> float | None:
    return None if alpha is None else check_positive(alpha, name)


def _sampled_evaluation_setup(mdp: MDPLike, policy: Any, reward: Any, terminal: Any, gamma: float,
                              episodes: int, horizon: int, n_envs: int, alpha: float | None,
                              seed: SeedLike) -> tuple:
    """Checked inputs shared by the sample-based evaluators: the episodic task, gamma, counts,
    the step-size rule, the generator and the policy's per-state action CDF ``(S, A)``."""
    task = make_task(mdp, reward, terminal=terminal)
    cdf = np.cumsum(policy_matrix(policy, task.model), axis=1)
    return (task, check_gamma(gamma), check_count(episodes, "episodes"),
            check_count(horizon, "horizon"), check_count(n_envs, "n_envs"), _rate(alpha),
            as_generator(seed), cdf)


def monte_carlo_evaluation(mdp: MDPLike, policy: Any, reward: Any, *, gamma: float,
                           episodes: int, horizon: int, terminal: Any = None,
                           alpha: float | None = None, start: Any = None, n_envs: int = 256,
                           seed: SeedLike = None, progress: bool = False) -> np.ndarray:
    """Every-visit Monte Carlo evaluation of ``policy`` (thesis Eqs. 2.23-2.25).

    Every visit of a state ``s`` at time ``t`` contributes the observed return
    ``G_t = sum_{k >= t} gamma^(k-t) r_k``; with ``alpha=None`` the estimate is the sample
    average (Eq. 2.23, the incremental form Eq. 2.24), with a float ``alpha`` the constant-rate
    update Eq. 2.25 (applied per batch with the mean return of the batch's visits).

    Args:
        mdp: MDP-like object; policy: ``(S,)`` actions or ``(S, A)`` probabilities;
        reward: ``(S, A)`` or ``(S,)`` array (or a TaskReward on a product).
        episodes, horizon: number of episodes and maximal steps per episode.
        start: start states (``None`` = ``mdp.initial``, ``"uniform"``, a state, or a
            distribution ``(S,)``).
        n_envs: episodes sampled together.

    Returns:
        ``(S,)`` value estimates (0 for states never visited and for terminal states).
    """
    task, g, episodes, horizon, n_envs, a_rate, rng, cdf = _sampled_evaluation_setup(
        mdp, policy, reward, terminal, gamma, episodes, horizon, n_envs, alpha, seed)
    S = task.model.n_states
    v = np.zeros(S)
    total = np.zeros(S)
    count = np.zeros(S)
    for n in tqdm(_batches(episodes, n_envs), desc="monte carlo", disable=not progress,
                  leave=False):
        ro = _run(task.sampler, cdf, start_states(task.model, start, n, rng), horizon,
                  task.terminal, rng)
        z, a, z1 = ro.states[:, :-1], np.maximum(ro.actions, 0), ro.states[:, 1:]
        r = np.where(ro.active, task.step_rewards(z, a, z1), 0.0)
        G = np.zeros((n, horizon))
        acc = np.zeros(n)
        for t in range(horizon - 1, -1, -1):
            acc = r[:, t] + g * acc
            G[:, t] = acc
        # a truncated episode's late visits see only a short tail of rewards: use its visits
        # only while at least half of the horizon remains (bias <= gamma^(T/2) * max|G|)
        usable = ro.active & (ro.terminated[:, None]
                              | (np.arange(horizon)[None, :] <= horizon - (horizon + 1) // 2))
        zs, Gs = z[usable], G[usable]
        bs = np.bincount(zs, weights=Gs, minlength=S)
        bc = np.bincount(zs, minlength=S).astype(np.float64)
        if a_rate is None:
            total += bs
            count += bc
        else:
            seen = bc > 0
            v[seen] += a_rate * (bs[seen] / bc[seen] - v[seen])
    if a_rate is None:
        seen = count > 0
        v[seen] = total[seen] / count[seen]
    v[task.terminal] = 0.0
    return v


def td0(mdp: MDPLike, policy: Any, reward: Any, *, gamma: float, episodes: int, horizon: int,
        terminal: Any = None, alpha: float | None = None, start: Any = None, n_envs: int = 256,
        v_init: Any = None, average: bool = True, seed: SeedLike = None,
        progress: bool = False) -> np.ndarray:
    """TD(0) evaluation of ``policy`` (thesis Eq. 2.27):
    ``V(s_t) += alpha * (r_t + gamma * V(s_{t+1}) - V(s_t))``.

    ``n_envs`` episodes run in lockstep; at each time step every state visited by the batch is
    updated once with the mean TD error of its visits. ``alpha=None`` uses the per-state rate
    ``1 / N(s) ** 0.7`` (``N(s)`` = number of updates of ``s``), which satisfies the
    Robbins-Monro conditions, so the estimate converges to ``V^pi``; a float is a constant rate.

    Returns:
        ``(S,)`` value estimates (``v_init`` or 0 for states never visited; 0 on terminal ones).
    """
    task, g, episodes, horizon, n_envs, a_rate, rng, cdf = _sampled_evaluation_setup(
        mdp, policy, reward, terminal, gamma, episodes, horizon, n_envs, alpha, seed)
    S = task.model.n_states
    if v_init is None:
        v = np.zeros(S)
    else:
        v = np.array(v_init, dtype=np.float64)
        if v.shape != (S,) or not np.all(np.isfinite(v)):
            raise ValueError(f"Expected a finite v_init of shape ({S},), got shape {v.shape}")
    v[task.terminal] = 0.0
    updates = np.zeros(S)
    live_mask = ~task.terminal
    batches = _batches(episodes, n_envs)
    v_sum = np.zeros(S)
    n_avg = 0
    for b, n in enumerate(tqdm(batches, desc="td(0)", disable=not progress, leave=False)):
        ro = _run(task.sampler, cdf, start_states(task.model, start, n, rng), horizon,
                  task.terminal, rng)
        for t in range(horizon):
            act = ro.active[:, t]
            if not act.any():
                break
            z = ro.states[act, t]
            a = ro.actions[act, t]
            z1 = ro.states[act, t + 1]
            delta = task.step_rewards(z, a, z1) + g * v[z1] * live_mask[z1] - v[z]
            sd = np.bincount(z, weights=delta, minlength=S)
            cnt = np.bincount(z, minlength=S)
            seen = np.flatnonzero(cnt)
            c = cnt[seen]
            base = a_rate if a_rate is not None else (updates[seen] + 1.0) ** -0.7
            # c sequential updates with rate `base` move by 1 - (1 - base)^c of the mean error
            rate = 1.0 - (1.0 - np.minimum(base, 1.0)) ** c
            updates[seen] += c
            v[seen] += rate * sd[seen] / c
            if average and 2 * b >= len(batches):
                v_sum += v
                n_avg += 1
    return v_sum / n_avg if n_avg else v
