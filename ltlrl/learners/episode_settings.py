"""Episode settings derived from the product: discount, horizon and advantage scale (ours).

The thesis's chapter-4 settings (``gamma = 0.95``, ``T = 100`` steps) suit its 15 x 10 world,
where acceptance is ~25 steps away. On a map where it is ``D`` steps away, ``gamma ** D``
makes the shaped critic's signal vanish (``0.95 ** 60 = 0.05``) and 100 steps may not even
reach the goal. :func:`episode_settings` derives, from the product graph's distance ``D`` of
the start to acceptance (:func:`ltlrl.shaping.product_distances`, the number of steps if no move
ever slipped):

- ``gamma = clip(1 - 1 / (3 D), 0.95, 0.999)``: the value of reaching acceptance in ``D`` steps is
  ``gamma ** D >= exp(-1/3) = 0.72`` of the reward, so the shaping signal never vanishes;
- ``horizon = max(100, ceil(3 D))`` steps per episode (three times the slip-free route);
- ``advantage_scale = accept * (1 - gamma)``: the value of one step of delay near the goal; the
  actor divides its advantages by it, so one step of progress weighs ~1 whatever the map size.

These are the rules :func:`ltlrl.learners.compare` applies to hyperparameters given as
``"auto"``; the result records the values used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ltlrl.product.compose import ProductMDP

__all__ = ["EpisodeSettings", "episode_settings", "AUTO"]

#: The hyperparameter value that asks for the derived setting.
AUTO = "auto"


@dataclass(frozen=True)
class EpisodeSettings:
    """Derived settings (see the module docstring).

    Attributes:
        distance: slip-free steps from the start to acceptance in the product graph.
        gamma: discount; horizon: steps per episode; advantage_scale: ``accept * (1 - gamma)``.
    """

    distance: float
    gamma: float
    horizon: int
    advantage_scale: float


def episode_settings(product: ProductMDP, *, accept: float = 10.0) -> EpisodeSettings:
    """The derived :class:`EpisodeSettings` of ``product`` for the accept reward ``accept``.

    Raises ``ValueError`` if acceptance is unreachable from the start (no route avoids the
    violating states: the task cannot be satisfied) or already holds there (the task is
    decided at the start: there is nothing to learn).
    """
    from ltlrl.shaping import product_distances  # lower stage

    d = product_distances(product)
    start = int(np.asarray(product.initial).reshape(-1)[0]) if np.ndim(product.initial) else int(
        product.initial)
    D = float(d[start])
    if not math.isfinite(D):
        raise ValueError("Expected a task that can be satisfied from the start, got a product "
                         "where no route reaches acceptance without a violation (Pmax = 0): "
                         "check the task's atoms against the map's labels")
    if D == 0:
        raise ValueError("Expected a task not yet decided at the start, got one that already "
                         "holds in the initial state (every episode succeeds at once): nothing "
                         "to learn")
    gamma = float(np.clip(1.0 - 1.0 / (3.0 * D), 0.95, 0.999))
    horizon = int(max(100, math.ceil(3.0 * D)))
    accept = float(accept)
    if not (math.isfinite(accept) and accept > 0):
        raise ValueError(f"Expected a positive finite accept reward, got {accept}")
    return EpisodeSettings(distance=D, gamma=gamma, horizon=horizon,
                           advantage_scale=accept * (1.0 - gamma))
