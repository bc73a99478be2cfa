"""Tabular Q-learning with epsilon-greedy exploration, batched over parallel episodes.

``Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))`` (Watkins; the value-based
method of thesis Sec. 2.3). ``rollouts`` episodes run in lockstep: at each time step every
``(s, a)`` pair taken by the batch is updated once with the mean TD error of its occurrences
(with ``rollouts=1`` this is exactly the sequential algorithm). Rewards and masks as in
:class:`~ltlrl.learners.ActorCritic`; an optional ``potential`` adds Eq. 4.1 shaping and
``q_init`` sets the initial Q-table (e.g. a critic initialisation broadcast over actions).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ltlrl.learners._common import (SeedLike, as_generator, check_count, check_gamma,
                                    check_positive, reward_array)
from ltlrl.learners._task import episode_stats, make_task
from ltlrl.learners.history import TrainingHistory
from ltlrl.learners.sampling import Rollouts, sample_actions, start_states
from ltlrl.product.contract import MDPLike, ProductLike

__all__ = ["QLearning", "q_learning", "greedy_policy"]


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """One-hot ``(S, A)`` policy of the first maximising action of each row of ``q``."""
    S, A = q.shape
    pi = np.zeros((S, A))
    pi[np.arange(S), q.argmax(axis=1)] = 1.0
    return pi


class QLearning:
    """Batched tabular Q-learning (see the module docstring).

    Args:
        product: MDP-like object; reward: TaskReward (default) or array ``(S, A)`` / ``(S,)``.
        gamma: discount; alpha: learning rate in (0, 1]; epsilon: exploration rate in [0, 1].
        rollouts: episodes per iteration (run in lockstep); horizon: maximal steps per episode.
        q_init: ``(S, A)`` or ``(S,)`` initial Q-values (default 0).
        potential: optional ``(S,)`` shaping potential (Eq. 4.1).
        terminal, success: masks for array rewards; seed: int or Generator.
    """

    def __init__(self, product: ProductLike, reward: Any = None, *, gamma: float = 0.95,
                 alpha: float = 0.5, epsilon: float = 0.1, rollouts: int = 10,
                 horizon: int = 100, q_init: Any = None, potential: Any = None,
                 terminal: Any = None, success: Any = None, seed: SeedLike = None) -> None:
        self.task = make_task(product, reward, terminal=terminal, success=success)
        S = self.task.model.n_states
        self.gamma = check_gamma(gamma)
        self.alpha = check_positive(alpha, "alpha")
        if self.alpha > 1:
            raise ValueError(f"Expected a learning rate alpha in (0, 1], got {self.alpha}")
        eps = float(epsilon)
        if not 0.0 <= eps <= 1.0:
            raise ValueError(f"Expected epsilon in [0, 1], got {epsilon!r}")
        self.epsilon = eps
        self.rollouts = check_count(rollouts, "rollouts")
        self.horizon = check_count(horizon, "horizon")
        self.rng = as_generator(seed)
        self.q = (np.zeros((S, self.task.model.n_actions)) if q_init is None
                  else reward_array(q_init, self.task.model, "q_init"))
        self.q[self.task.terminal] = 0.0
        enabled = self.task.model.enabled
        if enabled is not None:
            # disabled actions: never greedy, never explored, never bootstrapped from
            self.q[~enabled & ~self.task.terminal[:, None]] = -np.inf
            self._explore_cdf = np.cumsum(enabled / enabled.sum(axis=1, keepdims=True), axis=1)
        else:
            self._explore_cdf = None
        if potential is None:
            self.potential = np.zeros(S)
        else:
            self.potential = np.array(potential, dtype=np.float64)
            if self.potential.shape != (S,) or not np.all(np.isfinite(self.potential)):
                raise ValueError(f"Expected a finite potential of shape ({S},), got shape "
                                 f"{self.potential.shape}")
        self.potential[self.task.terminal] = 0.0
        self.steps = 0
        self._records: list[dict[str, float]] = []

    @property
    def policy(self) -> np.ndarray:
        """Greedy policy ``(S, A)`` of the current Q-table."""
        return greedy_policy(self.q)

    def iterate(self) -> dict[str, float]:
        """Run ``rollouts`` episodes in lockstep, updating Q at every step."""
        task, g, rng = self.task, self.gamma, self.rng
        S, A = task.model.n_states, task.model.n_actions
        n, T = self.rollouts, self.horizon
        starts = start_states(task.model, None, n, rng)
        states = np.empty((n, T + 1), dtype=np.int64)
        actions = np.full((n, T), -1, dtype=np.int64)
        states[:, 0] = starts
        lengths = np.zeros(n, dtype=np.int64)
        rewards = []
        idx = np.flatnonzero(~task.terminal[starts])
        z = starts[idx]
        live = ~task.terminal
        for t in range(T):
            if idx.size == 0:
                break
            qz = self.q[z]
            # greedy with random tie-breaking, epsilon-uniform exploration
            best = qz >= qz.max(axis=1, keepdims=True)
            a = np.argmax(best * rng.random((z.size, A)), axis=1)
            explore = rng.random(z.size) < self.epsilon
            if explore.any():
                if self._explore_cdf is None:
                    a[explore] = rng.integers(0, A, size=int(explore.sum()))
                else:  # uniform over the enabled actions
                    a[explore] = sample_actions(self._explore_cdf, z[explore],
                                                rng.random(int(explore.sum())))
            z1 = task.sampler.next_from_rows(z * A + a, rng.random(z.size))
            r = task.step_rewards(z, a, z1)
            rewards.append((idx, r))
            target = (r + g * self.potential[z1] - self.potential[z]
                      + g * self.q[z1].max(axis=1) * live[z1])
            key = z * A + a
            td = target - self.q[z, a]
            sd = np.bincount(key, weights=td, minlength=S * A)
            cnt = np.bincount(key, minlength=S * A)
            seen = np.flatnonzero(cnt)
            self.q.reshape(-1)[seen] += self.alpha * sd[seen] / cnt[seen]
            actions[idx, t] = a
            states[idx, t + 1] = z1
            lengths[idx] += 1
            alive = live[z1]
            idx, z = idx[alive], z1[alive]
        steps_ax = np.arange(T + 1)
        last = states[np.arange(n), lengths]
        states = np.where(steps_ax[None, :] > lengths[:, None], last[:, None], states)
        active = steps_ax[None, :T] < lengths[:, None]
        ro = Rollouts(states=states, actions=actions, active=active, lengths=lengths,
                      terminated=task.terminal[last])
        R = np.zeros((n, T))
        for t, (ids, r) in enumerate(rewards):
            R[ids, t] = r
        self.steps += ro.steps
        rec = episode_stats(task, ro, R[active], g)
        self._records.append(rec)
        return rec

    def train(self, iterations: int, *, progress: bool = True) -> TrainingHistory:
        """Run ``iterations`` iterations of ``rollouts`` episodes; returns the history (final
        policy = greedy policy, value = ``max_a Q``)."""
        iterations = check_count(iterations, "iterations", minimum=0)
        bar = tqdm(range(iterations), desc="q-learning", disable=not progress, leave=False)
        for _ in bar:
            self.iterate()
        return self.history()

    def history(self) -> TrainingHistory:
        return TrainingHistory.from_records(
            self._records, episodes_per_iteration=self.rollouts, policy=self.policy,
            value=self.q.max(axis=1), steps=self.steps, extra={"q": self.q.copy()})


def q_learning(mdp: MDPLike, reward: Any = None, *, gamma: float, episodes: int, horizon: int,
               alpha: float = 0.5, epsilon: float = 0.1, rollouts: int = 1,
               terminal: Any = None, success: Any = None, q_init: Any = None,
               potential: Any = None, seed: SeedLike = None,
               progress: bool = True) -> TrainingHistory:
    """Tabular Q-learning for ``episodes`` episodes (``rollouts`` of them in lockstep).

    Returns the :class:`TrainingHistory` (one entry per batch of ``rollouts`` episodes);
    ``history.extra["q"]`` is the ``(S, A)`` Q-table, ``history.policy`` its greedy policy.
    """
    episodes = check_count(episodes, "episodes")
    rollouts = check_count(rollouts, "rollouts")
    learner = QLearning(mdp, reward, gamma=gamma, alpha=alpha, epsilon=epsilon,
                        rollouts=rollouts, horizon=horizon, q_init=q_init, potential=potential,
                        terminal=terminal, success=success, seed=seed)
    return learner.train(max(1, -(-episodes // rollouts)), progress=progress)
