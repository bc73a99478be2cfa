"""Generated grid-world families: seeded maps of the kinds users write, for benchmarks and tests.

Each generator returns a :class:`~ltlrl.envs.GridWorld` built from a ``seed`` (an int or a
numpy ``Generator``); the same seed gives the same map. The families (:data:`MAP_FAMILIES`):

``open``
    an open field with obstacle cells (atom ``o``) scattered at random with the given density.
``maze``
    a maze of one-cell corridors (randomised depth-first search on the odd cells), its walls
    impassable (``walls="wall"``, a move into one stays) or obstacle cells (``walls="obstacle"``:
    enterable, labelled ``o``), with ``loops`` extra openings so that several routes exist.
``rooms``
    ``rooms x rooms`` rooms separated by walls with one door (1-2 cells) in every wall segment
    between neighbouring rooms, walls impassable or obstacles as for ``maze``.
``detour``
    one long obstacle wall across the field, with a gap at one end, between the start side and
    the far side, and a few scattered obstacles: the direct route is blocked.

Regions: ``regions`` atoms (``a``, ``b``, ...) are each placed as a block of up to
``region_size x region_size`` free cells at random positions (never on the start, walls or
obstacles), all reachable from the start through non-obstacle cells. ``hazards`` adds a second
avoid atom ``h`` on that many random free cells. The start is a random free cell.

Every generated map is a :class:`~ltlrl.envs.GridWorld` (run it with
:class:`~ltlrl.envs.GridWorldEnv`), so all families share:

## Action Space
``Discrete(4)``: right, up, left, down; with probability ``slip`` (default 0.1) a uniformly
random move instead; a move off the grid or into a wall stays.

## Observation Space
The state index ``s = y * width + x`` of the ``width x height`` cells; the labels are the
region atoms ``a``, ``b``, ... (:data:`REGION_ATOMS`), ``o`` on obstacle cells and ``h`` on
hazards.

## Rewards
None of their own: the task's (``ltlrl.experiments.suite`` pairs every map with a task).

## Starting State
A random free cell, fixed per map (drawn from the seed).

## Episode End
None of their own (no terminal states); on the product, acceptance or violation.

## Arguments
``width``, ``height`` (at least 5), ``seed``, ``slip``, ``regions``, ``region_size``,
``hazards``, and per family: ``density`` (open, detour), ``walls``, ``loops``,
``obstacles`` (maze, rooms), ``rooms``, ``door`` (rooms), ``gap`` (detour).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ltlrl.envs.gridworld import GridWorld

__all__ = ["MAP_FAMILIES", "open_field", "maze", "rooms", "detour", "generate_map",
           "REGION_ATOMS"]

#: Region atom names in the order they are used.
REGION_ATOMS = ("a", "b", "c", "d", "e", "f")

_FREE, _OBST, _WALL = 0, 1, 2


def _rng(seed: Any) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def _check_size(width: int, height: int, minimum: int = 5) -> tuple[int, int]:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum:
            raise ValueError(f"Expected an integer {name} >= {minimum}, got {v!r}")
    return int(width), int(height)


def _reachable(cells: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Cells ``(H, W)`` reachable from ``start`` (row, col) through free cells (4-neighbour)."""
    h, w = cells.shape
    seen = np.zeros((h, w), dtype=bool)
    if cells[start] != _FREE:
        return seen
    stack = [start]
    seen[start] = True
    while stack:
        r, c = stack.pop()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and not seen[rr, cc] and cells[rr, cc] == _FREE:
                seen[rr, cc] = True
                stack.append((rr, cc))
    return seen


def _finish(cells: np.ndarray, rng: np.random.Generator, regions: int, region_size: int,
            hazards: int, slip: float, start: tuple[int, int] | None = None,
            first_region: np.ndarray | None = None) -> GridWorld:
    """Place start, regions and hazards on the free cells of ``cells`` (row 0 = top) and build
    the GridWorld. Regions and hazards go only on cells reachable from the start; the first
    region inside the mask ``first_region`` where given (and possible)."""
    if not 0 <= regions <= len(REGION_ATOMS):
        raise ValueError(f"Expected 0..{len(REGION_ATOMS)} regions, got {regions}")
    h, w = cells.shape
    free = np.argwhere(cells == _FREE)
    if start is None:
        # the largest free component holds the start
        best = None
        for _ in range(8):
            cand = tuple(free[rng.integers(len(free))])
            reach = _reachable(cells, cand)
            if best is None or reach.sum() > best[1].sum():
                best = (cand, reach)
            if reach.sum() >= 0.5 * len(free):
                break
        start, reach = best
    else:
        reach = _reachable(cells, start)
    taken = np.zeros((h, w), dtype=bool)
    taken[start] = True
    labels: dict[tuple[int, int], set[str]] = {}
    for i in range(regions):
        atom = REGION_ATOMS[i]
        pool = np.argwhere(reach & ~taken)
        if i == 0 and first_region is not None and (reach & ~taken & first_region).any():
            pool = np.argwhere(reach & ~taken & first_region)
        if len(pool) == 0:
            raise ValueError(f"Expected room for region {atom!r} on the generated map, got no "
                             "free reachable cell")
        r0, c0 = pool[rng.integers(len(pool))]
        for dr in range(region_size):
            for dc in range(region_size):
                r, c = r0 + dr, c0 + dc
                if r < h and c < w and reach[r, c] and not taken[r, c]:
                    taken[r, c] = True
                    labels[(int(c), int(h - 1 - r))] = {atom}
    if hazards:
        pool = np.argwhere(reach & ~taken)
        pick = pool[rng.choice(len(pool), size=min(hazards, len(pool)), replace=False)]
        for r, c in pick:
            taken[r, c] = True
            labels[(int(c), int(h - 1 - r))] = {"h"}
    for r, c in np.argwhere(cells == _OBST):
        labels[(int(c), int(h - 1 - r))] = {"o"}
    walls = [(int(c), int(h - 1 - r)) for r, c in np.argwhere(cells == _WALL)]
    sx, sy = int(start[1]), int(h - 1 - start[0])
    return GridWorld(w, h, labels=labels, start=(sx, sy), slip=slip, walls=walls)


def _scatter_obstacles(cells: np.ndarray, fraction: float, rng: np.random.Generator) -> None:
    """Turn a random ``fraction`` of the free cells of ``cells`` into obstacle cells."""
    if fraction <= 0:
        return
    free = np.argwhere(cells == _FREE)
    k = int(round(fraction * len(free)))
    if k:
        pick = free[rng.choice(len(free), size=k, replace=False)]
        cells[pick[:, 0], pick[:, 1]] = _OBST


def open_field(width: int, height: int, *, density: float = 0.1, regions: int = 3,
               region_size: int = 2, hazards: int = 0, slip: float = 0.1,
               seed: Any = None) -> GridWorld:
    """An open ``width x height`` field with a fraction ``density`` of obstacle cells."""
    width, height = _check_size(width, height)
    if not 0.0 <= density < 0.5:
        raise ValueError(f"Expected an obstacle density in [0, 0.5), got {density}")
    rng = _rng(seed)
    cells = np.where(rng.random((height, width)) < density, _OBST, _FREE)
    return _finish(cells, rng, regions, region_size, hazards, slip)


def _wall_kind(walls: str) -> int:
    if walls not in ("wall", "obstacle"):
        raise ValueError(f"Expected walls 'wall' or 'obstacle', got {walls!r}")
    return _WALL if walls == "wall" else _OBST


def maze(width: int, height: int, *, walls: str = "wall", loops: float = 0.1,
         obstacles: float = 0.0, regions: int = 2, region_size: int = 1, hazards: int = 0,
         slip: float = 0.1, seed: Any = None) -> GridWorld:
    """A maze of one-cell corridors (randomised DFS); ``loops`` is the fraction of remaining
    inner walls opened afterwards, ``obstacles`` the fraction of corridor cells that become
    obstacle cells ``o``."""
    width, height = _check_size(width, height)
    rng = _rng(seed)
    kind = _wall_kind(walls)
    cells = np.full((height, width), kind)
    nr, nc = (height - 1) // 2, (width - 1) // 2
    seen = np.zeros((nr, nc), dtype=bool)
    stack = [(int(rng.integers(nr)), int(rng.integers(nc)))]
    seen[stack[0]] = True
    cells[2 * stack[0][0] + 1, 2 * stack[0][1] + 1] = _FREE
    while stack:
        r, c = stack[-1]
        nbrs = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= r + dr < nr and 0 <= c + dc < nc and not seen[r + dr, c + dc]]
        if not nbrs:
            stack.pop()
            continue
        rr, cc = nbrs[rng.integers(len(nbrs))]
        seen[rr, cc] = True
        cells[2 * rr + 1, 2 * cc + 1] = _FREE
        cells[r + rr + 1, c + cc + 1] = _FREE
        stack.append((rr, cc))
    if loops > 0:
        inner = [(r, c) for r in range(1, height - 1) for c in range(1, width - 1)
                 if cells[r, c] == kind and (r + c) % 2 == 1
                 and ((cells[r - 1, c] == _FREE and cells[r + 1, c] == _FREE)
                      or (cells[r, c - 1] == _FREE and cells[r, c + 1] == _FREE))]
        k = int(round(loops * len(inner)))
        for i in rng.choice(len(inner), size=k, replace=False) if k else ():
            cells[inner[i]] = _FREE
    _scatter_obstacles(cells, obstacles, rng)
    return _finish(cells, rng, regions, region_size, hazards, slip)


def rooms(width: int, height: int, *, rooms: int = 2, walls: str = "obstacle",
          door: int = 1, obstacles: float = 0.0, regions: int = 3, region_size: int = 2,
          hazards: int = 0, slip: float = 0.1, seed: Any = None) -> GridWorld:
    """``rooms x rooms`` rooms with a door of ``door`` cells (1 or 2) in every wall segment
    between neighbouring rooms."""
    width, height = _check_size(width, height, minimum=3 * rooms + 1)
    rng = _rng(seed)
    kind = _wall_kind(walls)
    cells = np.full((height, width), _FREE)
    rows = [round(i * height / rooms) for i in range(1, rooms)]
    cols = [round(i * width / rooms) for i in range(1, rooms)]
    for r in rows:
        cells[r, :] = kind
    for c in cols:
        cells[:, c] = kind
    edges_r = [0] + [r + 1 for r in rows] + [height + 1]
    edges_c = [0] + [c + 1 for c in cols] + [width + 1]
    for r in rows:  # horizontal walls: one door per column span
        for j in range(rooms):
            lo, hi = edges_c[j], edges_c[j + 1] - 2
            x = int(rng.integers(lo, max(lo + 1, hi - door + 2)))
            cells[r, x:x + door] = _FREE
    for c in cols:
        for i in range(rooms):
            lo, hi = edges_r[i], edges_r[i + 1] - 2
            y = int(rng.integers(lo, max(lo + 1, hi - door + 2)))
            cells[y:y + door, c] = _FREE
    _scatter_obstacles(cells, obstacles, rng)
    return _finish(cells, rng, regions, region_size, hazards, slip)


def detour(width: int, height: int, *, density: float = 0.03, gap: int = 2, regions: int = 3,
           region_size: int = 2, hazards: int = 0, slip: float = 0.1,
           seed: Any = None) -> GridWorld:
    """One obstacle wall across the field (a gap of ``gap`` cells at one end): the start is on
    one side, the first region on the other, so the direct route is blocked."""
    width, height = _check_size(width, height)
    rng = _rng(seed)
    cells = np.where(rng.random((height, width)) < density, _OBST, _FREE)
    vertical = width >= height
    if vertical:
        c = int(rng.integers(width // 3, 2 * width // 3 + 1))
        cells[:, c] = _OBST
        end = 0 if rng.random() < 0.5 else height - gap
        cells[end:end + gap, c] = _FREE
        cells[end:end + gap, max(c - 1, 0):c + 2] = _FREE
        side = (slice(None), slice(0, c))
    else:
        r = int(rng.integers(height // 3, 2 * height // 3 + 1))
        cells[r, :] = _OBST
        end = 0 if rng.random() < 0.5 else width - gap
        cells[r, end:end + gap] = _FREE
        cells[max(r - 1, 0):r + 2, end:end + gap] = _FREE
        side = (slice(0, r), slice(None))
    # start on the near side, far from the gap
    mask = np.zeros_like(cells, dtype=bool)
    mask[side] = True
    if vertical:
        rows = np.arange(height)
        far = np.abs(rows - (end + gap / 2)) >= height / 2
        mask &= far[:, None]
    else:
        cols = np.arange(width)
        far = np.abs(cols - (end + gap / 2)) >= width / 2
        mask &= far[None, :]
    pool = np.argwhere(mask & (cells == _FREE))
    start = tuple(int(v) for v in pool[rng.integers(len(pool))])
    beyond = np.ones_like(cells, dtype=bool)
    beyond[side] = False
    if vertical:
        beyond[:, c] = False
    else:
        beyond[r, :] = False
    return _finish(cells, rng, regions, region_size, hazards, slip, start=start,
                   first_region=beyond)


#: The map families by name.
MAP_FAMILIES = {"open": open_field, "maze": maze, "rooms": rooms, "detour": detour}


def generate_map(family: str, width: int, height: int | None = None, *, seed: Any = None,
                 **options: Any) -> GridWorld:
    """A map of the named family (:data:`MAP_FAMILIES`), ``height`` defaulting to ``width``;
    ``options`` go to the family's generator."""
    if family not in MAP_FAMILIES:
        raise ValueError(f"Expected a map family among {sorted(MAP_FAMILIES)}, got {family!r}")
    return MAP_FAMILIES[family](width, width if height is None else height, seed=seed,
                                **options)
