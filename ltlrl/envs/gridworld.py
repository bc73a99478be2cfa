"""Slippery labelled grid worlds (the environment of thesis Sec. 4.5, Fig. 4.2).

Coordinates: a cell is ``(x, y)`` with ``x`` the column counted from the left (``0 ..
width-1``) and ``y`` the row counted **from the bottom** (``0 .. height-1``), so that action
"up" increases ``y`` and ``positions`` can be drawn directly in a Cartesian plot. The state
index is ``s = y * width + x``. In an ASCII map the first line is the top row, i.e.
``y = height - 1``.

Actions in the thesis order: ``0`` right ``(+1, 0)``, ``1`` up ``(0, +1)``, ``2`` left
``(-1, 0)``, ``3`` down ``(0, -1)``. Slip: with probability ``1 - slip`` the intended move is
made, with probability ``slip`` one of the four moves chosen uniformly at random (so the
intended move has probability ``1 - slip + slip/4`` and each other ``slip/4``). A move off
the grid, or into a wall cell, leaves the agent where it is. Obstacles (``o``) are ordinary,
enterable cells carrying the atom ``o``: the task ``G !o`` forbids them, and the chapter-4
learner crosses them at a penalty.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import scipy.sparse as sp
from gymnasium import spaces

from ltlrl.envs.maps import CHAPTER4_MAP
from ltlrl.product.mdp import LabelledMDP, as_atom_set

__all__ = ["GridWorld", "GridWorldEnv", "ACTIONS", "ACTION_NAMES", "DEFAULT_LEGEND",
           "plot_gridworld", "REGION_COLOURS"]

#: Moves ``(dx, dy)`` of the actions 0 right, 1 up, 2 left, 3 down (thesis order).
ACTIONS = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int64)
ACTION_NAMES = ("right", "up", "left", "down")

#: Special legend values (everything else in a legend is an iterable of atom names).
_FREE, _START, _WALL = "free", "start", "wall"

#: The default ASCII legend (digits and lowercase letters are handled by rule, see
#: :meth:`GridWorld.from_ascii`).
DEFAULT_LEGEND: dict[str, Any] = {".": _FREE, "S": _START, "#": frozenset({"o"})}

#: Colours of regions when drawing (thesis Fig. 4.2: r1 green, r2 pink, r3 red, obstacles
#: blue, the agent light coral). Other atoms get colours from a qualitative colour map.
REGION_COLOURS = {"r1": "#4caf50", "r2": "#f48fb1", "r3": "#e53935", "o": "#1e63c8"}
_START_COLOUR = "#f08080"
_WALL_COLOUR = "#404040"


class GridWorld:
    """A ``width x height`` slippery grid with labelled cells (the model; its Gymnasium
    environment is :class:`GridWorldEnv`, its exact MDP :meth:`to_mdp`).

    ## Description
    A labelled MDP on a grid (thesis Sec. 4.5): cells carry atoms (regions ``r1``, ``r2``,
    obstacles ``o``, ...) that an LTL task talks about; walls cannot be entered.

    ## Action Space
    ``Discrete(4)``: ``0`` right ``(+1, 0)``, ``1`` up ``(0, +1)``, ``2`` left, ``3`` down
    (:data:`ACTIONS`, :data:`ACTION_NAMES`).

    ## Observation Space
    The state index ``s = y * width + x`` (``Discrete(width * height)``, ``y`` counted from
    the bottom); ``labels[s]`` the atoms holding there, ``positions`` ``(S, 2)`` the cells.

    ## Rewards
    None: the grid has no goal of its own; a task gives the rewards
    (:class:`ltlrl.learners.TaskReward` on the product, or :class:`ltlrl.product.ProductEnv`).

    ## Starting State
    The cell ``start``.

    ## Episode End
    Never by itself (no terminal states); a product with a task ends it.

    ## Arguments
        width, height: grid size (positive ints).
        labels: either a mapping ``{(x, y): atoms}`` (cells not listed have no atoms) or a
            sequence of ``width*height`` iterables of atom names indexed by state.
        start: the start cell ``(x, y)``.
        slip: slip probability in ``[0, 1]`` (see the module docstring).
        walls: optional cells ``(x, y)`` that cannot be entered (a move into one stays).
    """

    def __init__(self, width: int, height: int, *,
                 labels: Mapping[tuple[int, int], Iterable[str]] | Sequence[Iterable[str]],
                 start: tuple[int, int], slip: float = 0.1,
                 walls: Iterable[tuple[int, int]] = ()) -> None:
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"Expected a positive integer {name}, got {v!r}")
        self.width, self.height = int(width), int(height)
        try:
            slip = float(slip)
        except (TypeError, ValueError):
            raise ValueError(f"Expected slip in [0, 1], got {slip!r}") from None
        if not 0.0 <= slip <= 1.0:
            raise ValueError(f"Expected slip in [0, 1], got {slip}")
        self.slip = slip
        n = self.width * self.height
        labs: list[frozenset[str]] = [frozenset()] * n
        if isinstance(labels, Mapping):
            for cell, atoms in labels.items():
                s = self._cell_state(cell, "a labelled cell")
                labs[s] = as_atom_set(atoms, f"the label of cell {tuple(cell)}")
        else:
            if isinstance(labels, (str, bytes)):
                raise ValueError("Expected labels as a mapping {(x, y): atoms} or a sequence of "
                                 f"{n} label sets, got a string")
            labels = list(labels)
            if len(labels) != n:
                raise ValueError(f"Expected labels for {n} states ({self.width}x{self.height}), "
                                 f"got {len(labels)}")
            labs = [as_atom_set(a, f"labels[{s}]") for s, a in enumerate(labels)]
        self.labels: tuple[frozenset[str], ...] = tuple(labs)
        wall = np.zeros(n, dtype=bool)
        for cell in walls:
            wall[self._cell_state(cell, "a wall")] = True
        self.walls = wall
        self.walls.flags.writeable = False
        self.start = self._cell_state(start, "the start cell")
        if wall[self.start]:
            raise ValueError(f"Expected the start cell {tuple(start)} not to be a wall")
        self._next = self._next_table()

    # ----------------------------------------------------------------- geometry
    def _cell_state(self, cell: Any, what: str) -> int:
        try:
            x, y = cell
            if isinstance(x, bool) or isinstance(y, bool):
                raise TypeError
            x, y = int(x), int(y)
            if (x, y) != tuple(cell):
                raise TypeError
        except (TypeError, ValueError):
            raise ValueError(f"Expected {what} as integer coordinates (x, y), got {cell!r}"
                             ) from None
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ValueError(f"Expected {what} inside the {self.width}x{self.height} grid "
                             f"(0 <= x < {self.width}, 0 <= y < {self.height}), got ({x}, {y})")
        return y * self.width + x

    @property
    def n_states(self) -> int:
        return self.width * self.height

    @property
    def n_actions(self) -> int:
        return 4

    @property
    def atoms(self) -> frozenset[str]:
        return frozenset().union(*self.labels)

    def state(self, x: int, y: int) -> int:
        """State index ``y * width + x`` of cell ``(x, y)`` (``y`` counted from the bottom)."""
        return self._cell_state((x, y), "the cell")

    def position(self, s: int) -> tuple[int, int]:
        """Cell ``(x, y)`` of state ``s``."""
        if (isinstance(s, bool) or not isinstance(s, (int, np.integer))
                or not 0 <= s < self.n_states):
            raise ValueError(f"Expected a state in [0, {self.n_states}), got {s!r}")
        y, x = divmod(int(s), self.width)
        return x, y

    def positions(self) -> np.ndarray:
        """``(S, 2)`` float array of ``(x, y)`` per state."""
        s = np.arange(self.n_states)
        return np.stack([s % self.width, s // self.width], axis=1).astype(np.float64)

    def cells(self, atom: str) -> list[tuple[int, int]]:
        """Cells whose label contains ``atom``."""
        return [self.position(s) for s, lab in enumerate(self.labels) if atom in lab]

    def _next_table(self) -> np.ndarray:
        """``(S, 4)`` int: the cell reached by each deterministic move (stays at edges/walls)."""
        s = np.arange(self.n_states)
        x, y = s % self.width, s // self.width
        nx = x[:, None] + ACTIONS[None, :, 0]
        ny = y[:, None] + ACTIONS[None, :, 1]
        inside = (nx >= 0) & (nx < self.width) & (ny >= 0) & (ny < self.height)
        target = np.where(inside, ny * self.width + nx, s[:, None])
        target = np.where(self.walls[target], s[:, None], target)
        return target

    @property
    def next_state(self) -> np.ndarray:
        """``(S, 4)`` int array: the state a move ``a`` leads to without slipping."""
        return self._next

    # ----------------------------------------------------------------- model
    def to_mdp(self) -> LabelledMDP:
        """The labelled MDP (``S = width*height`` states, 4 actions), built without a loop
        over states: ``P(s'|s,a) = (1-slip)[s' = n(s,a)] + slip/4 * sum_d [s' = n(s,d)]``.

        Wall cells are kept as (unreachable) states that stay put, so that state indices equal
        ``y * width + x``. ``positions`` holds ``(x, y)``; ``action_names`` the move names.
        """
        S, A = self.n_states, 4
        nxt = self._next
        rows = np.arange(S * A)
        # intended move
        r_int = rows
        c_int = nxt.reshape(-1)
        v_int = np.full(S * A, 1.0 - self.slip)
        # slips: for row (s, a), slip/4 to each n(s, d)
        r_slip = np.repeat(rows, 4)
        c_slip = np.repeat(nxt, A, axis=0).reshape(-1)
        v_slip = np.full(S * A * 4, self.slip / 4.0)
        P = sp.coo_matrix((np.concatenate([v_int, v_slip]),
                           (np.concatenate([r_int, r_slip]), np.concatenate([c_int, c_slip]))),
                          shape=(S * A, S)).tocsr()
        return LabelledMDP.from_sparse(P, self.labels, self.start, action_names=ACTION_NAMES,
                                       positions=self.positions())

    # ----------------------------------------------------------------- ASCII
    @classmethod
    def from_ascii(cls, text: str, *, legend: Mapping[str, Any] | None = None,
                   slip: float = 0.1) -> GridWorld:
        """Parse an ASCII map: one character per cell, the first line is the top row.

        Default legend: ``.`` free, ``S`` the start, ``#`` an obstacle labelled ``o``, a
        digit ``d`` labelled ``r<d>``, a lowercase letter labelled by itself. ``legend`` adds
        or overrides characters: a value is an iterable of atom names (the cell's label), or
        one of the strings ``"free"``, ``"start"``, ``"wall"`` (a cell that cannot be
        entered). Leading/trailing blank lines and trailing whitespace on a line are ignored;
        all lines must have the same length. Exactly one start cell is required. Errors give
        the line and column (1-based) of the offending character.
        """
        if not isinstance(text, str):
            raise ValueError(f"Expected the map as a string, got {type(text).__name__}")
        table: dict[str, Any] = dict(DEFAULT_LEGEND)
        if legend is not None:
            for ch, val in legend.items():
                if not isinstance(ch, str) or len(ch) != 1 or ch.isspace():
                    raise ValueError(f"Expected single non-space characters as legend keys, "
                                     f"got {ch!r}")
                if isinstance(val, str):
                    if val not in (_FREE, _START, _WALL):
                        raise ValueError(f"Expected legend[{ch!r}] to be 'free', 'start', "
                                         f"'wall' or an iterable of atom names, got {val!r}")
                    table[ch] = val
                else:
                    table[ch] = as_atom_set(val, f"legend[{ch!r}]")
        raw = text.split("\n")
        first = 0
        while first < len(raw) and not raw[first].strip():
            first += 1
        last = len(raw)
        while last > first and not raw[last - 1].strip():
            last -= 1
        lines = [ln.rstrip() for ln in raw[first:last]]
        if not lines:
            raise ValueError("Expected a non-empty map, got no rows")
        width = len(lines[0])
        for i, ln in enumerate(lines):
            if len(ln) != width:
                raise ValueError(f"Expected every row to have {width} characters (as line "
                                 f"{first + 1}), got {len(ln)} on line {first + i + 1}")
        height = len(lines)
        labels: dict[tuple[int, int], frozenset[str]] = {}
        walls: list[tuple[int, int]] = []
        starts: list[tuple[int, int]] = []
        for i, ln in enumerate(lines):
            y = height - 1 - i
            for x, ch in enumerate(ln):
                val = table.get(ch)
                if val is None:
                    if ch.isdigit():
                        val = frozenset({f"r{ch}"})
                    elif ch.isascii() and ch.islower():
                        val = frozenset({ch})
                    else:
                        raise ValueError(f"Unknown map character {ch!r} at line {first + i + 1}, "
                                         f"column {x + 1}; expected one of "
                                         f"{''.join(sorted(table))}, a digit or a lowercase "
                                         "letter (or give it in legend=)")
                if val == _START:
                    starts.append((x, y))
                elif val == _WALL:
                    walls.append((x, y))
                elif val != _FREE and val:
                    labels[(x, y)] = val
        if len(starts) != 1:
            where = ", ".join(f"line {height - y + first}, column {x + 1}" for x, y in starts)
            raise ValueError(f"Expected exactly one start cell, got {len(starts)}"
                             + (f" ({where})" if starts else ""))
        return cls(width, height, labels=labels, start=starts[0], slip=slip, walls=walls)

    def to_ascii(self) -> str:
        """An ASCII rendering (``S`` start, ``#`` the atom ``o``, ``X`` walls, digits for
        ``r<d>``, lowercase single-letter atoms, ``?`` other labels, ``.`` empty)."""
        rows = []
        for y in range(self.height - 1, -1, -1):
            row = []
            for x in range(self.width):
                s = self.state(x, y)
                lab = self.labels[s]
                if s == self.start:
                    ch = "S"
                elif self.walls[s]:
                    ch = "X"
                elif not lab:
                    ch = "."
                elif lab == {"o"}:
                    ch = "#"
                elif len(lab) == 1:
                    (a,) = lab
                    if len(a) == 2 and a[0] == "r" and a[1].isdigit():
                        ch = a[1]
                    elif len(a) == 1 and a.islower():
                        ch = a
                    else:
                        ch = "?"
                else:
                    ch = "?"
                row.append(ch)
            rows.append("".join(row))
        return "\n".join(rows)

    def __repr__(self) -> str:
        return (f"GridWorld({self.width}x{self.height}, start={self.position(self.start)}, "
                f"slip={self.slip}, atoms={sorted(self.atoms)})")


# --------------------------------------------------------------------------- drawing
def _atom_colour(atom: str, palette: dict[str, str]) -> str:
    if atom in palette:
        return palette[atom]
    from matplotlib import colormaps
    cmap = colormaps["tab20"]
    k = sum(map(ord, atom)) % 20
    return "#%02x%02x%02x" % tuple(int(255 * c) for c in cmap(k)[:3])


def plot_gridworld(grid: GridWorld, *, values: np.ndarray | None = None,
                   policy: np.ndarray | None = None, path: str | Path | None = None,
                   title: str | None = None, ax: Any = None,
                   colours: Mapping[str, str] | None = None,
                   value_label: str = "value", cmap: str = "coolwarm") -> Any:
    """Draw the map: region colours (thesis Fig. 4.2 colours), optional value heat map and
    optional policy arrows; save as PNG when ``path`` is given.

    Args:
        values: ``(S,)`` floats drawn as a heat map (cells with NaN are left blank); region
            cells are then outlined in their colour instead of filled.
        policy: ``(S,)`` ints (actions) or ``(S, 4)`` action probabilities (the most likely
            action is drawn); entries ``< 0`` mean "no action" (e.g. terminal states).
        ax: a matplotlib Axes to draw into (a new Figure otherwise).
    Returns the matplotlib Figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    palette = dict(REGION_COLOURS)
    if colours:
        palette.update(colours)
    W, H, S = grid.width, grid.height, grid.n_states
    if ax is None:
        fig = Figure(figsize=(max(4.0, 0.45 * W + 1.5), max(3.0, 0.45 * H + 0.8)))
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    if values is not None:
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (S,):
            raise ValueError(f"Expected values of shape ({S},), got {values.shape}")
        img = values.reshape(H, W)
        finite = img[np.isfinite(img)]
        vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if vmin == vmax:
            vmin, vmax = vmin - 0.5, vmax + 0.5
        im = ax.imshow(np.ma.masked_invalid(img), origin="lower", cmap=cmap, vmin=vmin,
                       vmax=vmax, extent=(-0.5, W - 0.5, -0.5, H - 0.5), interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=value_label)
    seen: dict[str, str] = {}
    for s in range(S):
        x, y = grid.position(s)
        if grid.walls[s]:
            ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, color=_WALL_COLOUR))
            continue
        lab = sorted(grid.labels[s])
        if lab:
            c = _atom_colour(lab[0], palette)
            seen.setdefault(lab[0], c)
            if values is None:
                ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, color=c, alpha=0.85))
            else:
                ax.add_patch(Rectangle((x - 0.45, y - 0.45), 0.9, 0.9, fill=False, edgecolor=c,
                                       linewidth=2.0))
        if s == grid.start:
            ax.add_patch(Rectangle((x - 0.3, y - 0.3), 0.6, 0.6, color=_START_COLOUR))
            seen.setdefault("start", _START_COLOUR)
    if policy is not None:
        pol = np.asarray(policy)
        if pol.ndim == 2:
            if pol.shape != (S, 4):
                raise ValueError(f"Expected policy of shape ({S},) or ({S}, 4), got {pol.shape}")
            pol = np.argmax(pol, axis=1)
        if pol.shape != (S,):
            raise ValueError(f"Expected policy of shape ({S},) or ({S}, 4), got {pol.shape}")
        pol = pol.astype(np.int64)
        ok = (pol >= 0) & ~grid.walls
        if np.any(pol[ok] > 3):
            raise ValueError(f"Expected actions in 0..3, got {int(pol[ok].max())}")
        pos = grid.positions()[ok]
        d = ACTIONS[pol[ok]].astype(np.float64) * 0.35
        ax.quiver(pos[:, 0] - d[:, 0] / 2, pos[:, 1] - d[:, 1] / 2, d[:, 0], d[:, 1],
                  angles="xy", scale_units="xy", scale=1, width=0.004 + 0.05 / max(W, H),
                  color="black")
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(-0.5, H - 0.5)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(W))
    ax.set_yticks(np.arange(H))
    ax.set_xticks(np.arange(-0.5, W, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, H, 1), minor=True)
    ax.grid(which="minor", color="#bbbbbb", linewidth=0.5)
    ax.tick_params(which="both", length=0, labelsize=7)
    ax.set_ylabel("y")
    if seen:
        from matplotlib.patches import Patch
        order = sorted(seen, key=lambda a: (a != "start", a == "o", a))
        ax.legend(handles=[Patch(color=seen[a], label=a) for a in order],
                  loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=len(seen),
                  fontsize=7, frameon=False, handlelength=1.0, columnspacing=1.0)
    if title:
        ax.set_title(title, fontsize=9)
    if path is not None:
        fig.savefig(path, dpi=110, bbox_inches="tight")
    return fig


# --------------------------------------------------------------------------- gymnasium
class GridWorldEnv(gym.Env):
    """Gymnasium environment of a :class:`GridWorld` (registered as ``ltlrl/GridWorld-v0``).

    ## Description
    The agent moves on a slippery labelled grid (thesis Sec. 4.5, Fig. 4.2): with probability
    ``1 - slip`` the chosen move, otherwise one of the four moves uniformly at random; a move
    off the grid or into a wall leaves it in place. Obstacle cells (``#`` in a map, atom
    ``o``) can be entered. For planning, ``unwrapped.to_mdp()`` returns the exact
    :class:`LabelledMDP` and ``unwrapped.P`` the model in the toy-text format (so
    ``LabelledMDP.from_gymnasium`` works too); ``unwrapped.label(obs)`` is the labeller.

    ## Action Space
    ``Discrete(4)``: ``0`` right, ``1`` up, ``2`` left, ``3`` down.

    ## Observation Space
    ``Discrete(width * height)``: the state index ``s = y * width + x`` (``y`` from the
    bottom). ``info["label"]`` is the frozenset of atoms of the current cell.

    ## Rewards
    Always 0: the environment has no goal of its own; wrap it in
    :class:`ltlrl.product.ProductEnv` to give it an LTL task and its rewards.

    ## Starting State
    The map's start cell (``S``), every episode.

    ## Episode End
    Never terminates; the registered ``ltlrl/GridWorld-v0`` truncates after
    ``max_episode_steps=200``.

    ## Arguments
    - ``map``: an ASCII map (see :meth:`GridWorld.from_ascii`); default: the chapter-4
      world (:data:`ltlrl.envs.maps.CHAPTER4_MAP`). Ignored when ``grid`` is given.
    - ``grid``: a :class:`GridWorld` to run instead of parsing ``map``.
    - ``slip``, ``legend``: passed to :meth:`GridWorld.from_ascii` (default slip 0.1).
    - ``render_mode``: ``None`` or ``"rgb_array"`` (:func:`render_rgb`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, map: str | None = None, *, grid: GridWorld | None = None,
                 slip: float = 0.1, legend: Mapping[str, Any] | None = None,
                 render_mode: str | None = None) -> None:
        if grid is None:
            if map is None:
                map = CHAPTER4_MAP
            grid = GridWorld.from_ascii(map, legend=legend, slip=slip)
        elif not isinstance(grid, GridWorld):
            raise ValueError(f"Expected grid to be a GridWorld, got {type(grid).__name__}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"Expected render_mode None or 'rgb_array', got {render_mode!r}")
        self.grid = grid
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(grid.n_states)
        self.action_space = spaces.Discrete(4)
        self.initial_state_distrib = np.zeros(grid.n_states)
        self.initial_state_distrib[grid.start] = 1.0
        self._P: dict | None = None
        self.s = grid.start

    def label(self, obs: int) -> frozenset[str]:
        """The atoms holding in observation (state) ``obs``."""
        return self.grid.labels[int(obs)]

    def to_mdp(self) -> LabelledMDP:
        return self.grid.to_mdp()

    @property
    def P(self) -> dict:
        """The model as ``P[s][a] = [(prob, next_state, 0.0, False), ...]``."""
        if self._P is None:
            T = self.grid.to_mdp().transitions
            A = 4
            self._P = {
                s: {a: [(float(p), int(j), 0.0, False)
                        for j, p in zip(T.indices[T.indptr[s * A + a]:T.indptr[s * A + a + 1]],
                                        T.data[T.indptr[s * A + a]:T.indptr[s * A + a + 1]])]
                    for a in range(A)}
                for s in range(self.grid.n_states)}
        return self._P

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.s = self.grid.start
        return int(self.s), {"label": self.grid.labels[self.s]}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"Expected an action in 0..3, got {action!r}")
        a = int(action)
        if self.grid.slip > 0 and self.np_random.random() < self.grid.slip:
            a = int(self.np_random.integers(4))
        self.s = int(self.grid.next_state[self.s, a])
        return self.s, 0.0, False, False, {"label": self.grid.labels[self.s]}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return render_rgb(self.grid, self.s)



def _hex(c: str) -> np.ndarray:
    c = c.lstrip("#")
    return np.array([int(c[i:i + 2], 16) for i in (0, 2, 4)], dtype=np.uint8)


def render_rgb(grid: GridWorld, agent: int | None = None, cell: int = 16) -> np.ndarray:
    """An ``(H*cell, W*cell, 3)`` uint8 image of the map (top row first), agent as a disc."""
    W, H = grid.width, grid.height
    img = np.full((H, W, 3), 255, dtype=np.uint8)
    for s, lab in enumerate(grid.labels):
        x, y = grid.position(s)
        if grid.walls[s]:
            img[H - 1 - y, x] = _hex(_WALL_COLOUR)
        elif lab:
            img[H - 1 - y, x] = _hex(_atom_colour(sorted(lab)[0], REGION_COLOURS))
    img = np.repeat(np.repeat(img, cell, axis=0), cell, axis=1)
    img[::cell, :] = 200
    img[:, ::cell] = 200
    if agent is not None:
        x, y = grid.position(int(agent))
        yy, xx = np.mgrid[0:cell, 0:cell]
        disc = (yy - cell / 2 + 0.5) ** 2 + (xx - cell / 2 + 0.5) ** 2 <= (cell * 0.35) ** 2
        block = img[(H - 1 - y) * cell:(H - y) * cell, x * cell:(x + 1) * cell]
        block[disc] = _hex(_START_COLOUR)
    return img

