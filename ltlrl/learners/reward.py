"""Task rewards on product MDPs (thesis Sec. 4.5: +10 on satisfaction, -5 in an obstacle).

A :class:`TaskReward` turns a product's ``accepting`` / ``rejecting`` / ``violating`` masks into
a reward for *entering* a product state plus a constant step reward, and a terminal mask:

- entering an accepting state gives ``accept`` and ends the episode (finite-trace reading: the
  trace satisfies the specification and ends there);
- entering a violating state gives ``penalty`` and, with ``violation="terminate"``, ends the
  episode; with ``violation="penalty"`` (the thesis's soft obstacles) the episode goes on -- this
  needs a product composed with ``violation="stay"``;
- rejecting sinks (the task can no longer be satisfied) always end the episode;
- every step additionally gives ``step``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ltlrl.learners._common import check_mdp
from ltlrl.product.contract import ProductLike

__all__ = ["TaskReward", "TaskRewardArrays"]

_MODES = ("terminate", "penalty")
#: The largest reward magnitude accepted (returns of 1e6-step episodes stay far from overflow).
_MAX_REWARD = 1e100


@dataclass(frozen=True, eq=False)
class TaskRewardArrays:
    """The arrays of a :class:`TaskReward` on one product.

    Attributes:
        enter: ``(S,)`` reward for entering each product state.
        step: the constant reward of every step.
        terminal: ``(S,)`` bool: episodes end on entering these states.
        success: ``(S,)`` bool: the accepting states (entering one satisfies the task).
        failure: ``(S,)`` bool: rejecting or violating states (entering one violates the task).
        expected: ``(S, A)`` expected reward of an action,
            ``step + sum_s' P(s'|s, a) enter(s')``, 0 in terminal states (for DP).
    """

    enter: np.ndarray
    step: float
    terminal: np.ndarray
    success: np.ndarray
    failure: np.ndarray
    expected: np.ndarray


def _mask(product: ProductLike, name: str, S: int) -> np.ndarray:
    if not hasattr(product, name):
        raise ValueError(f"Expected a ProductMDP with boolean masks 'accepting', 'rejecting' and "
                         f"'violating', got {type(product).__name__} without {name!r}")
    m = np.asarray(getattr(product, name))
    if m.shape != (S,) or m.dtype != bool:
        raise ValueError(f"Expected product.{name} to be a boolean mask of shape ({S},), got "
                         f"shape {m.shape} and dtype {m.dtype}")
    return m


@dataclass(frozen=True)
class TaskReward:
    """Reward specification for a task on a product MDP.

    Attributes:
        accept: reward for entering an accepting product state (default +10, Sec. 4.5;
            the gymnasium wrapper ``ProductEnv`` defaults to ``accept_reward=1.0`` instead:
            pass the value you mean when results of the two are compared).
        violation: ``"terminate"`` (a violation ends the episode) or ``"penalty"`` (the agent
            may cross, paying ``penalty``; the product must be composed with
            ``violation="stay"``). The episode's handling of a violation, as in
            ``ProductEnv(violation=...)``; ``compose(violation="sink" | "stay")`` is the
            product's structure.
        penalty: reward for entering a violating state (the thesis uses -5 with
            ``violation="penalty"``).
        step: reward of every step (default 0).
    """

    accept: float = 10.0
    violation: str = "terminate"
    penalty: float = 0.0
    step: float = 0.0

    def __post_init__(self) -> None:
        if self.violation not in _MODES:
            raise ValueError(f"Expected violation='terminate' or 'penalty', got {self.violation!r}")
        for name in ("accept", "penalty", "step"):
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.floating,
                                                                      np.integer)):
                raise ValueError(f"Expected a number for TaskReward.{name}, got {v!r}")
            if not np.isfinite(v):
                raise ValueError(f"Expected a finite TaskReward.{name}, got {v}")
            if abs(v) > _MAX_REWARD:
                raise ValueError(f"Expected |TaskReward.{name}| <= {_MAX_REWARD:g} (larger "
                                 f"rewards overflow discounted sums and TD errors), got {v:g}; "
                                 "rescale the rewards")

    def arrays(self, product: ProductLike) -> TaskRewardArrays:
        """The reward arrays and masks of this task on ``product`` (see
        :class:`TaskRewardArrays`)."""
        model = check_mdp(product)
        S, A = model.n_states, model.n_actions
        acc = _mask(product, "accepting", S)
        rej = _mask(product, "rejecting", S)
        vio = _mask(product, "violating", S)
        mode = getattr(product, "violation", None)
        if self.violation == "penalty" and mode == "sink":
            raise ValueError("Expected a ProductMDP composed with violation='stay' for "
                             "TaskReward(violation='penalty'), got one composed with "
                             "violation='sink' (a violation would trap the agent in a rejecting "
                             "sink); compose(mdp, automaton, violation='stay')")
        failure = (rej | vio) & ~acc
        enter = np.zeros(S)
        enter[vio & ~acc] = float(self.penalty)
        enter[acc] = float(self.accept)
        terminal = acc | rej
        if self.violation == "terminate":
            terminal = terminal | vio
        expected = float(self.step) + (model.P @ enter).reshape(S, A)
        expected[terminal] = 0.0
        return TaskRewardArrays(enter=enter, step=float(self.step), terminal=terminal,
                                success=acc.copy(), failure=failure, expected=expected)

    def reward(self, product: ProductLike) -> np.ndarray:
        """Expected reward ``(S, A)`` of each action (for the DP functions)."""
        return self.arrays(product).expected

    def terminal(self, product: ProductLike) -> np.ndarray:
        """Terminal mask ``(S,)``: accepting and rejecting states, and violating states with
        ``violation="terminate"``."""
        return self.arrays(product).terminal

    def to_dict(self) -> dict:
        return {"accept": float(self.accept), "violation": self.violation,
                "penalty": float(self.penalty), "step": float(self.step)}
