"""Training histories of the episodic learners (plain arrays, JSON-friendly)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["TrainingHistory"]

_SERIES = ("mean_return", "discounted_return", "success_rate", "violation_rate", "mean_length")


@dataclass(frozen=True, eq=False)
class TrainingHistory:
    """Per-iteration statistics of a training run and the final policy/value.

    Attributes:
        mean_return: ``(I,)`` mean over the iteration's episodes of the undiscounted sum of task
            rewards (the "mean reward" of thesis Fig. 4.3; shaping terms are not included).
        discounted_return: ``(I,)`` mean discounted return.
        success_rate: ``(I,)`` fraction of episodes that entered an accepting state (NaN when
            the task has no success mask).
        violation_rate: ``(I,)`` fraction of episodes that entered a violating/rejecting state.
        mean_length: ``(I,)`` mean number of steps per episode.
        episodes_per_iteration: episodes run per iteration (``m``).
        policy: ``(S, A)`` final policy (stochastic; rows sum to 1).
        value: ``(S,)`` final critic (actor-critic), ``max_a Q`` (Q-learning) or ``None``.
        first_success: first iteration (0-based) with a successful episode, or ``None``.
        steps: total environment steps.
        extra: learner-specific arrays (``theta``, ``q``, ...).
    """

    mean_return: np.ndarray
    discounted_return: np.ndarray
    success_rate: np.ndarray
    violation_rate: np.ndarray
    mean_length: np.ndarray
    episodes_per_iteration: int
    policy: np.ndarray
    value: np.ndarray | None
    first_success: int | None
    steps: int
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        return int(self.mean_return.shape[0])

    @staticmethod
    def from_records(records: list[dict[str, float]], **kw: Any) -> TrainingHistory:
        arrays = {k: np.array([r[k] for r in records], dtype=np.float64) for k in _SERIES}
        succ = arrays["success_rate"]
        hits = np.flatnonzero(np.nan_to_num(succ) > 0)
        return TrainingHistory(**arrays, first_success=int(hits[0]) if hits.size else None, **kw)

    def to_dict(self, *, include_policy: bool = False) -> dict[str, Any]:
        """JSON-friendly dict of the per-iteration series (lists; NaN as None)."""
        def clean(a: np.ndarray) -> list:
            return [None if not np.isfinite(x) else float(x) for x in a]
        d: dict[str, Any] = {k: clean(getattr(self, k)) for k in _SERIES}
        d.update(episodes_per_iteration=self.episodes_per_iteration,
                 first_success=self.first_success, steps=self.steps)
        if include_policy:
            d["policy"] = self.policy.tolist()
            d["value"] = None if self.value is None else self.value.tolist()
        return d
