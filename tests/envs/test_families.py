"""Generated map families: deterministic by seed, regions reachable, the structure each family
promises (one-cell maze corridors, doors between rooms, a blocking detour wall)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ltlrl.envs.families import MAP_FAMILIES, generate_map, maze, rooms


def _free_reachable(grid) -> set[tuple[int, int]]:
    """Cells reachable from the start through cells that are neither walls nor obstacles."""
    ok = {grid.position(s) for s in range(grid.n_states)
          if not grid.walls[s] and "o" not in grid.labels[s]}
    seen, todo = {grid.position(grid.start)}, [grid.position(grid.start)]
    while todo:
        x, y = todo.pop()
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            c = (x + dx, y + dy)
            if c in ok and c not in seen:
                seen.add(c)
                todo.append(c)
    return seen


@settings(max_examples=25, deadline=None)
@given(family=st.sampled_from(sorted(MAP_FAMILIES)), size=st.integers(10, 24),
       seed=st.integers(0, 10_000))
def test_same_seed_same_map_and_every_region_reachable(family, size, seed):
    a = generate_map(family, size, seed=seed, regions=3)
    b = generate_map(family, size, seed=seed, regions=3)
    assert a.to_ascii() == b.to_ascii()
    reach = _free_reachable(a)
    for atom in ("a", "b", "c"):
        cells = a.cells(atom)
        assert cells, (family, seed, atom)
        assert set(cells) <= reach, (family, seed, atom)


@settings(max_examples=20, deadline=None)
@given(size=st.integers(7, 31), seed=st.integers(0, 10_000))
def test_maze_without_loops_has_one_cell_corridors(size, seed):
    """With loops=0 the free cells are the odd-odd cells and the openings between them: no
    even-even cell ("pillar") is ever free, so no 2 x 2 block of free cells exists."""
    g = maze(size, size, loops=0.0, regions=1, seed=seed)
    h = g.height
    for s in range(g.n_states):
        x, y = g.position(s)
        r = h - 1 - y  # row from the top, as generated
        if r % 2 == 0 and x % 2 == 0:
            assert g.walls[s], (x, y)


def test_rooms_have_doors_and_walls():
    g = rooms(12, 12, rooms=2, walls="wall", door=1, regions=2, seed=3)
    # the wall lines are at row/column 6 (round(12/2)); 2 doors in each line
    col = [g.walls[g.state(6, y)] for y in range(12)]
    row = [g.walls[g.state(x, 12 - 1 - 6)] for x in range(12)]
    assert sum(not w for w in col) == 2 and sum(not w for w in row) == 2


def test_detour_wall_blocks_the_straight_route():
    g = generate_map("detour", 20, 12, seed=5, density=0.0, regions=1)
    # one full obstacle column apart from a gap of 2 cells
    cols = [x for x in range(20) if sum("o" in g.labels[g.state(x, y)] for y in range(12)) == 10]
    assert len(cols) == 1
    (sx, _), (ax, _) = g.position(g.start), g.cells("a")[0]
    assert (sx - cols[0]) * (ax - cols[0]) < 0  # start and first region on either side


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="map family"):
        generate_map("spiral", 10)
    with pytest.raises(ValueError, match="width"):
        generate_map("open", 3)
    with pytest.raises(ValueError, match="density"):
        generate_map("open", 10, density=0.9)
    with pytest.raises(ValueError, match="walls"):
        generate_map("maze", 10, walls="lava")
