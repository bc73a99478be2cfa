"""Map data of the built-in worlds (plain strings, no imports: both the grid world, for its
default map, and the world constructors read them).

- :data:`CHAPTER4_MAP`, :data:`CHAPTER4_TASK`: the 15 x 10 world of thesis Sec. 4.5, Fig.
  4.2, and its task (Eq. 4.30); :mod:`ltlrl.envs.chapter4` describes the layout.
"""

__all__ = ["CHAPTER4_MAP", "CHAPTER4_TASK"]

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
