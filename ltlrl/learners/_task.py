"""An episodic task on an MDP-like object: sampler + reward + terminal/success masks (internal).

Per-step reward of a transition ``(z, a, z')`` is ``r_sa[z, a] + enter[z']``: a reward array
``(S, A)`` / ``(S,)`` fills ``r_sa``; a :class:`~ltlrl.learners.reward.TaskReward` fills
``enter`` (reward for entering accepting / violating states) and a constant step reward.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ltlrl.learners._common import Model, check_mdp, reward_array, terminal_mask
from ltlrl.learners.reward import TaskReward
from ltlrl.learners.sampling import Rollouts, TransitionSampler
from ltlrl.product.contract import MDPLike

__all__ = ["EpisodicTask", "make_task", "episode_stats"]


@dataclass
class EpisodicTask:
    model: Model
    sampler: TransitionSampler
    r_sa: np.ndarray          # (S, A)
    enter: np.ndarray         # (S,)
    terminal: np.ndarray      # (S,) bool
    success: np.ndarray | None  # (S,) bool
    failure: np.ndarray | None  # (S,) bool

    def step_rewards(self, z: np.ndarray, a: np.ndarray, z1: np.ndarray) -> np.ndarray:
        return self.r_sa[z, a] + self.enter[z1]


def make_task(mdp: MDPLike, reward: Any, *, terminal: Any = None,
              success: Any = None) -> EpisodicTask:
    """Build an :class:`EpisodicTask`; ``reward`` is a TaskReward (needs a product) or an array.

    With a TaskReward, ``terminal`` / ``success`` must be left ``None`` (they come from the
    product's masks).
    """
    model = check_mdp(mdp)
    S, A = model.n_states, model.n_actions
    if reward is None:
        reward = TaskReward()
    if isinstance(reward, TaskReward):
        if terminal is not None or success is not None:
            raise ValueError("Expected terminal=None and success=None with a TaskReward (they "
                             "come from the product's accepting/rejecting/violating masks), got "
                             "explicit masks")
        arr = reward.arrays(mdp)
        return EpisodicTask(model, TransitionSampler(model), np.full((S, A), arr.step),
                            arr.enter, arr.terminal, arr.success, arr.failure)
    r = reward_array(reward, model)
    if np.any(~np.isfinite(r)):
        raise ValueError("Expected finite rewards for sampling-based learners, got -inf")
    term = terminal_mask(terminal, model)
    succ = None if success is None else terminal_mask(success, model)
    return EpisodicTask(model, TransitionSampler(model), r, np.zeros(S), term, succ, None)


def episode_stats(task: EpisodicTask, ro: Rollouts, r_steps: np.ndarray,
                  gamma: float) -> dict[str, float]:
    """Mean return (undiscounted sum of task rewards), mean discounted return, success rate
    (entered an accepting state without ever entering a violating one), violation rate and mean length of a batch of episodes; ``r_steps`` are the rewards of the
    active steps in row-major order."""
    n, T = ro.actions.shape
    R = np.zeros((n, T))
    R[ro.active] = r_steps
    ret = R.sum(axis=1)
    disc = R @ (gamma ** np.arange(T))
    last = ro.states[np.arange(n), ro.lengths]
    violated = np.zeros(n, dtype=bool)
    if task.failure is not None:
        fail_steps = np.zeros((n, T), dtype=bool)
        fail_steps[ro.active] = task.failure[ro.states[:, 1:][ro.active]]
        violated = fail_steps.any(axis=1) | task.failure[ro.states[:, 0]]
        viol = float(np.mean(violated))
    else:
        viol = float("nan")
    if task.success is not None:
        # the trace satisfies the task: it ends in an accepting state and never violated it
        succ = float(np.mean(task.success[last] & ro.terminated & ~violated))
    else:
        succ = float("nan")
    return {"mean_return": float(ret.mean()), "discounted_return": float(disc.mean()),
            "success_rate": succ, "violation_rate": viol, "mean_length": float(ro.lengths.mean())}
