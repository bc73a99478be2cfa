"""The 15 x 10 grid world of thesis Sec. 4.5, Fig. 4.2.

The thesis does not give the exact layout; this one follows its description: start in the
top-left corner, regions ``r1`` (green), ``r2`` (pink) and ``r3`` (red), and obstacles ``o``
(blue) placed so that the agent has to go around them -- through a gap in the wall below the
start -- to reach ``r1`` or ``r2``, and through one of two gaps in a second wall to reach
``r3`` in the bottom-right corner. Task (Eq. 4.30):
``(F(r1 & F r3) | F(r2 & F r3)) & G !o``. Gaps are at least two cells wide, so with slip 0.1
an optimal policy satisfies the task with high probability when it is read over the episode
(finite semantics); over infinite words it has probability 0 (a slip into ``o`` eventually
happens with probability 1).

The map and the task are defined in :mod:`ltlrl.envs.maps` (so that the grid world can use
the map as its default without importing this module) and re-exported here.
"""

from __future__ import annotations

from ltlrl.envs.gridworld import GridWorld
from ltlrl.envs.maps import CHAPTER4_MAP, CHAPTER4_TASK

__all__ = ["CHAPTER4_MAP", "CHAPTER4_TASK", "chapter4_world"]


def chapter4_world(*, slip: float = 0.1) -> GridWorld:
    """The 15 x 10 grid world of thesis Fig. 4.2 (see :data:`CHAPTER4_MAP`).

    ## Description
    A :class:`~ltlrl.envs.GridWorld` with regions ``r1`` (2 x 2), ``r2`` (2 x 2) and ``r3``
    (2 x 2, bottom right) and obstacle walls ``o`` with gaps; the task
    :data:`CHAPTER4_TASK` asks to visit ``r1`` or ``r2`` and then ``r3`` without touching an
    obstacle.

    ## Action Space
    ``Discrete(4)``: right, up, left, down (slipping with probability ``slip``).

    ## Observation Space
    The state index ``s = y * 15 + x`` of the 150 cells.

    ## Rewards
    None of its own (the task's, on the product: ``TaskReward`` or ``ProductEnv``).

    ## Starting State
    The top-left cell ``(0, 9)``.

    ## Episode End
    None of its own; on the product, entering an accepting or a violating state (finite
    semantics), or the horizon (100 steps in the thesis).

    ## Arguments
    - ``slip``: slip probability (thesis: 0.1).
    """
    return GridWorld.from_ascii(CHAPTER4_MAP, slip=slip)
