"""Tabular actor-critic with an optional critic initialisation (thesis Sec. 4.4, Algorithm).

Policy (Eq. 4.34): a softmax with one parameter ``theta[z, a]`` per product state ``z = (s, q)``
and action, initialised to zero (uniform policy). Each iteration:

2. roll the system out ``m`` times for ``T + 1`` time steps (``T`` transitions; all ``m``
   rollouts are sampled together, vectorised, from the CSR rows);
3. policy update ``theta += alpha / m * sum_i sum_t grad log pi(a_t | z_t) * delta_t`` with the
   TD error ``delta_t = r_t + gamma * V(z_{t+1}) - V(z_t)`` (Eq. 2.51);
4. critic update ``V(z_t) += beta * delta_t`` (step 4 of the Algorithm of Sec. 4.4). The ``m``
   rollouts are processed as one batch, with the TD errors ``delta`` of the batch; a state
   visited ``k`` times in the batch moves by ``c_k`` times the *mean* of its ``k`` TD errors,
   ``V(z) += c_k * mean(delta)``, where ``critic_update`` picks ``c_k``:

   - ``"sequential"`` (default): ``c_k = 1 - (1 - beta) ** k``, the exact result of applying
     step 4 once per sample, ``k`` times in a row, towards the common TD target of the batch
     (``V <- V + beta (G - V)`` ``k`` times gives ``V + (1 - (1 - beta)^k) (G - V)``). It is
     the thesis's per-sample step, and stable for every ``k`` since ``c_k < 1``.
   - ``"mean"``: ``c_k = beta`` (one averaged step per state and batch, whatever ``k``).

   With one visit both are the plain step ``V(z) += beta * delta``.

``critic_init`` is step 1's value initialisation (Eq. 4.33 via :func:`ltlrl.shaping.critic_init`,
or any ``(S,)`` array); without it the critic starts at zero. Terminal states have value 0
(there is no reward after entering them), whatever the initial array says there. An optional
``potential`` adds potential-based shaping ``gamma * phi(z') - phi(z)`` (Eq. 4.1, ``phi = 0`` on
terminal states) to the learner's reward; statistics always report the task reward.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ltlrl.learners._common import (SeedLike, as_generator, check_count, check_gamma,
                                    check_positive, state_array)
from ltlrl.learners._task import episode_stats, make_task
from ltlrl.learners.history import TrainingHistory
from ltlrl.learners.sampling import _run, start_states
from ltlrl.product.contract import ProductLike

__all__ = ["ActorCritic", "softmax", "CRITIC_UPDATES", "CRITICS"]

#: The batched forms of the critic update (step 4 of Sec. 4.4), see the module docstring.
CRITIC_UPDATES = ("sequential", "mean")
#: The critics: ``"state"`` (``V(z)``, thesis Sec. 4.4) or ``"action"`` (``Q(z, a)``, ours).
CRITICS = ("state", "action")


def softmax(theta: np.ndarray) -> np.ndarray:
    """Row-wise softmax of ``theta`` ``(S, A)`` (Eq. 4.34), computed stably."""
    x = theta - theta.max(axis=1, keepdims=True)
    e = np.exp(x)
    return e / e.sum(axis=1, keepdims=True)


class ActorCritic:
    """Tabular actor-critic of thesis Sec. 4.4 on a product MDP (or any MDP-like object).

    Args:
        product: MDP-like object (``ProductMDP`` for a :class:`TaskReward`).
        reward: a :class:`~ltlrl.learners.TaskReward` (default ``TaskReward()``) or a reward
            array ``(S, A)`` / ``(S,)`` (then pass ``terminal`` and optionally ``success``).
        gamma: discount factor.
        alpha: policy learning rate (step 3).
        beta: critic learning rate (step 4).
        rollouts: ``m``, episodes per iteration.
        horizon: ``T``, maximal steps per episode (``T + 1`` time steps).
        critic_init: ``(S,)`` initial critic values, or ``None`` for zeros.
        critic_update: ``"sequential"`` (default: step 4 applied once per sample, batched
            exactly: a state visited ``k`` times moves by ``(1 - (1 - beta) ** k)`` times its
            mean TD error) or ``"mean"`` (``beta`` times the mean TD error).
        potential: optional ``(S,)`` potential for reward shaping (Eq. 4.1).
        terminal, success: masks ``(S,)`` for array rewards.
        seed: int or numpy Generator.

    Attributes:
        theta: ``(S, A)`` policy parameters; ``value``: ``(S,)`` critic; ``policy``: ``(S, A)``.

    Defaults (``alpha=3, beta=0.05, critic_update="sequential"``, gamma 0.95, m = 10, T = 100)
    were chosen on the chapter-4 world (seeds ``SeedSequence(0).spawn(20)``) and confirmed on
    fresh seeds (``SeedSequence(1000)``): from the Eq. 4.33 critic the final policy is within
    90% of Pmax after 200 iterations (2,000 episodes) in 20/20 runs with terminating
    violations (``TaskReward()``) and with the thesis's soft obstacles
    (``TaskReward(violation="penalty", penalty=-5)``); the former defaults (``alpha=10,
    beta=0.5, critic_update="mean"``) reached 20/20 and 12/20. A small ``beta`` keeps the
    initialised critic (the shaping) at rarely visited states long enough for the policy to
    follow it, a small ``alpha`` keeps the policy from collapsing onto obstacle avoidance near
    the start. See ``docs/chapter4.md`` (tuning table) and ``benchmarks/RESULTS.md``.
    """

    def __init__(self, product: ProductLike, reward: Any = None, *, gamma: float = 0.95,
                 alpha: float = 3.0, beta: float = 0.05, rollouts: int = 10, horizon: int = 100,
                 critic_init: Any = None, potential: Any = None, terminal: Any = None,
                 success: Any = None, seed: SeedLike = None,
                 critic_update: str = "sequential", critic: str = "state",
                 advantage_scale: float | None = None) -> None:
        self.task = make_task(product, reward, terminal=terminal, success=success)
        S, A = self.task.model.n_states, self.task.model.n_actions
        self.gamma = check_gamma(gamma)
        self.alpha = check_positive(alpha, "alpha")
        self.beta = check_positive(beta, "beta")
        if self.beta > 1.0:
            raise ValueError(f"Expected a critic learning rate beta in (0, 1], got {self.beta}")
        if critic_update not in CRITIC_UPDATES:
            raise ValueError(f"Expected critic_update in {CRITIC_UPDATES}, got {critic_update!r}")
        self.critic_update = critic_update
        if critic not in CRITICS:
            raise ValueError(f"Expected critic in {CRITICS}, got {critic!r}")
        self.critic = critic
        self.advantage_scale = (1.0 if advantage_scale is None
                                else check_positive(advantage_scale, "advantage_scale"))
        self.rollouts = check_count(rollouts, "rollouts")
        self.horizon = check_count(horizon, "horizon")
        self.rng = as_generator(seed)
        self.theta = np.zeros((S, A))
        q_given = None
        if critic == "action" and critic_init is not None and np.ndim(critic_init) == 2:
            q_given = np.array(critic_init, dtype=np.float64)
            if q_given.shape != (S, A) or not np.all(np.isfinite(q_given)):
                raise ValueError(f"Expected critic_init of shape ({S},) or ({S}, {A}) with "
                                 f"finite entries for critic='action', got shape "
                                 f"{q_given.shape}")
            critic_init = None
        v0 = np.zeros(S) if critic_init is None else state_array(critic_init, self.task.model, "critic_init")
        self.value = v0.copy()
        self.value[self.task.terminal] = 0.0
        phi = np.zeros(S) if potential is None else state_array(potential, self.task.model, "potential")
        self.potential = phi.copy()
        self.potential[self.task.terminal] = 0.0
        if critic == "action":
            if q_given is None:
                self.q = self._action_values(self.value)
            else:
                self.q = q_given
                self.q[self.task.terminal] = 0.0
            self.value = (self.policy * self.q).sum(axis=1)
        self.steps = 0
        self._records: list[dict[str, float]] = []

    @property
    def policy(self) -> np.ndarray:
        """The current softmax policy ``(S, A)`` (Eq. 4.34)."""
        return self._cached_policy()[0].copy()

    def _cached_policy(self) -> tuple[np.ndarray, np.ndarray]:
        """The policy ``(S, A)`` and its row CDFs, recomputed only on the rows whose ``theta``
        changed since the last call (an iteration changes the visited rows only)."""
        cache = getattr(self, "_cache", None)
        if cache is None or cache[0].shape != self.theta.shape:
            pi = softmax(self.theta)
            self._cache = (self.theta.copy(), pi, np.cumsum(pi, axis=1))
        else:
            old, pi, cdf = cache
            rows = np.flatnonzero((old != self.theta).any(axis=1))
            if rows.size:
                pi[rows] = softmax(self.theta[rows])
                cdf[rows] = np.cumsum(pi[rows], axis=1)
                old[rows] = self.theta[rows]
        return self._cache[1], self._cache[2]

    def _check_finite(self) -> None:
        """Raise a named error if the parameters stopped being finite numbers."""
        if not (np.all(np.isfinite(self.theta)) and np.all(np.isfinite(self.value))):
            raise FloatingPointError(
                "Expected finite actor-critic parameters, got inf/NaN after "
                f"{len(self._records)} iterations: the rewards (scale "
                f"{float(np.max(np.abs(self.task.enter), initial=0.0)):.3g}) or the step sizes "
                f"(alpha={self.alpha}, beta={self.beta}) are too large")

    def iterate(self) -> dict[str, float]:
        """One iteration (steps 2-4); returns the iteration's episode statistics."""
        task, g = self.task, self.gamma
        S, A = task.model.n_states, task.model.n_actions
        pi, cdf = self._cached_policy()
        pi = pi.copy()
        starts = start_states(task.model, None, self.rollouts, self.rng)
        ro = _run(task.sampler, cdf, starts, self.horizon, task.terminal, self.rng)
        act = ro.active
        z = ro.states[:, :-1][act]
        a = ro.actions[act]
        z1 = ro.states[:, 1:][act]
        r = task.step_rewards(z, a, z1)
        if self.critic == "state":
            self._state_critic_step(pi, z, a, z1, r)
        else:
            self._action_critic_step(pi, z, a, z1, r)
        self._check_finite()
        self.steps += ro.steps
        rec = episode_stats(task, ro, r, g)
        self._records.append(rec)
        return rec

    def _rates(self, visits: np.ndarray) -> np.ndarray | float:
        """``c_k`` of the batched critic update for visit counts ``k`` (module docstring)."""
        if self.critic_update == "sequential":
            if self.beta >= 1.0:
                return np.ones(visits.size)
            return -np.expm1(visits * np.log1p(-self.beta))
        return self.beta

    def _state_critic_step(self, pi: np.ndarray, z: np.ndarray, a: np.ndarray, z1: np.ndarray,
                           r: np.ndarray) -> None:
        """Steps 3-4 of Sec. 4.4 with the state critic ``V`` (TD-error actor, TD(0) critic)."""
        task, g = self.task, self.gamma
        S, A = task.model.n_states, task.model.n_actions
        live1 = ~task.terminal[z1]
        shaped = r + g * self.potential[z1] * live1 - self.potential[z]
        delta = shaped + g * self.value[z1] * live1 - self.value[z]
        # step 3: grad log pi(a|z) = onehot(a) - pi(.|z)
        adv = delta / self.advantage_scale
        sum_adv = np.bincount(z, weights=adv, minlength=S)
        grad = np.bincount(z * A + a, weights=adv, minlength=S * A).reshape(S, A)
        grad -= pi * sum_adv[:, None]
        self.theta += (self.alpha / self.rollouts) * grad
        # step 4: batched TD(0) critic update (mean TD error per visited state, times c_k)
        visits = np.bincount(z, minlength=S)
        seen = visits > 0
        k = visits[seen]
        sum_delta = np.bincount(z, weights=delta, minlength=S)
        self.value[seen] += self._rates(k) * sum_delta[seen] / k

    def _action_critic_step(self, pi: np.ndarray, z: np.ndarray, a: np.ndarray,
                            z1: np.ndarray, r: np.ndarray) -> None:
        """Steps 3-4 with the action critic ``Q``: the all-actions policy gradient
        ``theta[z] += alpha/m * k_z * pi(.|z) * (Q(z, .) - V(z))`` (``k_z`` visits of ``z``,
        ``V(z) = sum_a pi(a|z) Q(z, a)``; Allen et al. 2017, mean actor-critic) and the
        expected-SARSA critic ``Q(z, a) += c_k * mean(r + gamma (phi + V)(z') - phi(z) -
        Q(z, a))`` over the ``k`` samples of ``(z, a)``."""
        task, g = self.task, self.gamma
        S, A = task.model.n_states, task.model.n_actions
        q = self.q
        v = (pi * q).sum(axis=1)
        visits = np.bincount(z, minlength=S)
        seen = np.flatnonzero(visits)
        adv = (q[seen] - v[seen, None]) / self.advantage_scale
        self.theta[seen] += self.alpha * adv
        live1 = ~task.terminal[z1]
        target = r + g * (self.potential[z1] + v[z1]) * live1 - self.potential[z]
        za = z * A + a
        delta = target - q.reshape(-1)[za]
        n_sa = np.bincount(za, minlength=S * A)
        hit = np.flatnonzero(n_sa)
        sum_delta = np.bincount(za, weights=delta, minlength=S * A)
        q.reshape(-1)[hit] += self._rates(n_sa[hit]) * sum_delta[hit] / n_sa[hit]
        rows = np.unique(z)
        self.value[rows] = (softmax(self.theta[rows]) * q[rows]).sum(axis=1)

    def _action_values(self, v: np.ndarray) -> np.ndarray:
        """``Q(z, a) = E[r + gamma * (phi + V)(z')]`` ``(S, A)``: one step of the model on the
        state values ``v`` (the initial action-value critic); 0 in terminal states."""
        task, g = self.task, self.gamma
        S, A = task.model.n_states, task.model.n_actions
        live = ~task.terminal
        after = task.enter + g * (self.potential + v) * live
        q = task.r_sa + np.asarray(task.model.P @ after).reshape(S, A)
        q -= self.potential[:, None]
        q[task.terminal] = 0.0
        return q

    def train(self, iterations: int, *, progress: bool = True) -> TrainingHistory:
        """Run ``iterations`` iterations (continuing from the current parameters).

        Returns the :class:`TrainingHistory` of all iterations run so far (per iteration: mean
        return, success rate, ...; the final policy ``(S, A)`` and critic ``(S,)``).
        """
        iterations = check_count(iterations, "iterations", minimum=0)
        bar = tqdm(range(iterations), desc="actor-critic", disable=not progress, leave=False)
        for _ in bar:
            rec = self.iterate()
            if progress:
                bar.set_postfix(ret=f"{rec['mean_return']:.2f}", succ=f"{rec['success_rate']:.2f}",
                                refresh=False)
        return self.history()

    def history(self) -> TrainingHistory:
        return TrainingHistory.from_records(
            self._records, episodes_per_iteration=self.rollouts, policy=self.policy,
            value=self.value.copy(), steps=self.steps, extra={"theta": self.theta.copy()})
