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
"""

from __future__ import annotations

from ltlrl.envs.gridworld import GridWorld

__all__ = ["CHAPTER4_MAP", "CHAPTER4_TASK", "chapter4_world"]

#: ASCII map of the chapter-4 world (first line = top row, see GridWorld.from_ascii):
#: ``S`` start, ``#`` obstacle ``o``, digit ``d`` region ``r<d>``.
CHAPTER4_MAP = """\
S..............
...............
######....#####
...............
.11...#....22..
.11...#....22..
......#........
..#########..##
.............33
.............33
"""

#: The task of thesis Eq. 4.30 in Spot syntax.
CHAPTER4_TASK = "(F(r1 & F r3) | F(r2 & F r3)) & G !o"


def chapter4_world(*, slip: float = 0.1) -> GridWorld:
    """The 15 x 10 grid world of thesis Fig. 4.2 (see :data:`CHAPTER4_MAP`)."""
    return GridWorld.from_ascii(CHAPTER4_MAP, slip=slip)
