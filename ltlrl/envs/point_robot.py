"""The chapter-4 world as a continuous 2-D point robot (a ``Box`` observation space).

The 15 x 10 map of :data:`~ltlrl.envs.CHAPTER4_MAP` becomes the rectangle
``[0, 15] x [0, 10]`` (``x`` to the right, ``y`` up; map row ``r`` covers
``y in [9 - r, 10 - r]``); every ``#`` cell is an obstacle square labelled ``o``, every digit
cell ``d`` a square labelled ``r<d>``. The robot starts at the centre of the ``S`` cell,
``(0.5, 9.5)``. Action ``a`` in ``Discrete(4)`` moves it by ``speed`` along a heading (0 right,
1 up, 2 left, 3 down, as the grid's actions) plus Gaussian noise ``N(0, noise^2 I)``; the
position is clipped to the rectangle. The labeller :meth:`PointRobotEnv.label` gives the atoms of
the squares containing the position, :meth:`PointRobotEnv.distance` the Euclidean distance to
the nearest square of an atom (0 inside; vectorised over a batch ``(N, 2)``), for
:class:`~ltlrl.shaping.DistancePotential`.

:func:`discretise` is a reference: the :class:`~ltlrl.product.LabelledMDP` on the unit cells
whose transition probabilities are those of a robot at the cell's centre (per axis a normal
CDF over the cells, the clipped tails folded into the border cells). Its exact (step-bounded)
Pmax of the task is what a policy of the continuous robot can be compared with. It is an
approximation (the robot is not at cell centres between steps), good when ``speed`` is 1 and
``noise`` small.

Registered with gymnasium as ``ltlrl/PointRobot-v0`` (200 steps per episode).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import scipy.sparse as sp
from gymnasium import spaces
from scipy.stats import norm

from ltlrl.envs.chapter4 import CHAPTER4_MAP

__all__ = ["PointRobotEnv", "discretise", "HEADINGS"]

#: Unit headings of the four actions (right, up, left, down).
HEADINGS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def _rectangles(text: str) -> tuple[int, int, dict[str, np.ndarray], tuple[float, float]]:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    h, w = len(lines), len(lines[0])
    rects: dict[str, list[list[float]]] = {}
    start = None
    for r, line in enumerate(lines):
        if len(line) != w:
            raise ValueError(f"Expected map lines of length {w}, got {len(line)} in row {r}")
        for c, ch in enumerate(line):
            y0 = h - 1 - r
            atom = "o" if ch == "#" else (f"r{ch}" if ch.isdigit() else None)
            if atom is not None:
                rects.setdefault(atom, []).append([c, y0, c + 1, y0 + 1])
            if ch == "S":
                start = (c + 0.5, y0 + 0.5)
    if start is None:
        raise ValueError("Expected a start cell 'S' in the map")
    return w, h, {a: np.asarray(v, dtype=np.float64) for a, v in rects.items()}, start


class PointRobotEnv(gym.Env):
    """2-D point robot in the chapter-4 world (see the module docstring).

    Args:
        speed: step length (> 0).
        noise: standard deviation of the Gaussian position noise per step (>= 0).
        map_text: an ASCII map in the chapter-4 format (default the chapter-4 world).

    Observation: ``Box([0, 0], [W, H])`` float64 position. ``info["label"]``: the atoms.
    """

    metadata = {"render_modes": []}

    def __init__(self, *, speed: float = 1.0, noise: float = 0.1,
                 map_text: str = CHAPTER4_MAP) -> None:
        for name, v, lo in (("speed", speed, 0.0), ("noise", noise, -1e-300)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) \
                    or not v > lo:
                raise ValueError(f"Expected {name} a finite number {'> 0' if lo == 0 else '>= 0'}"
                                 f", got {v!r}")
        self.speed = float(speed)
        self.noise = float(noise)
        self.width, self.height, self.rects, self.start = _rectangles(map_text)
        self.atoms = tuple(sorted(self.rects))
        self.observation_space = spaces.Box(low=np.zeros(2), high=np.array(
            [float(self.width), float(self.height)]), dtype=np.float64)
        self.action_space = spaces.Discrete(4)
        self._pos = np.array(self.start, dtype=np.float64)
        cells: list[list[set[str]]] = [[set() for _ in range(self.height)]
                                       for _ in range(self.width)]
        for a, r in self.rects.items():
            for x0, y0, _, _ in r.astype(int).tolist():
                cells[x0][y0].add(a)
        self._cell_labels = [[frozenset(c) for c in col] for col in cells]

    def label(self, obs: Any) -> frozenset[str]:
        """Atoms of the unit cell containing the position ``obs`` ``(2,)``; cells are
        half-open, ``[x, x+1) x [y, y+1)``, the last row/column closed at the border."""
        x, y = self._point(obs)
        if not (0.0 <= x <= self.width and 0.0 <= y <= self.height):
            raise ValueError(f"Expected a position in [0, {self.width}] x [0, {self.height}], "
                             f"got {obs!r}")
        return self._cell_labels[min(int(x), self.width - 1)][min(int(y), self.height - 1)]

    def _point(self, obs: Any) -> tuple[float, float]:
        try:
            x, y = obs
            x, y = float(x), float(y)
        except (TypeError, ValueError):
            raise ValueError(f"Expected a position of shape (2,), got {obs!r}") from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise ValueError(f"Expected a finite position, got {obs!r}")
        return x, y

    def distance(self, obs: Any, atom: str) -> np.ndarray | float:
        """Euclidean distance from ``obs`` (``(2,)`` or a batch ``(N, 2)``) to the nearest
        square of ``atom`` (0 inside); a float for one position, ``(N,)`` for a batch."""
        if atom not in self.rects:
            raise ValueError(f"Expected an atom among {list(self.atoms)}, got {atom!r}")
        p = np.asarray(obs, dtype=np.float64)
        single = p.ndim == 1
        p = p.reshape(-1, 2)
        r = self.rects[atom]
        dx = np.maximum(np.maximum(r[None, :, 0] - p[:, None, 0], 0.0), p[:, None, 0]
                        - r[None, :, 2])
        dy = np.maximum(np.maximum(r[None, :, 1] - p[:, None, 1], 0.0), p[:, None, 1]
                        - r[None, :, 3])
        d = np.sqrt(dx * dx + dy * dy).min(axis=1)
        return float(d[0]) if single else d

    # ---- batched model (read by ltlrl.learners.product_vector: a numpy vector env)
    @property
    def cell_labels(self) -> list[frozenset[str]]:
        """Labels of the unit cells by index ``x * H + y`` (see :meth:`cell_index`)."""
        return [self._cell_labels[x][y] for x in range(self.width) for y in range(self.height)]

    def cell_index(self, pos: np.ndarray) -> np.ndarray:
        """``(N,)`` cell indices ``x * H + y`` of positions ``(N, 2)`` (half-open cells, as
        :meth:`label`)."""
        p = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
        x = np.minimum(p[:, 0].astype(np.int64), self.width - 1)
        y = np.minimum(p[:, 1].astype(np.int64), self.height - 1)
        return x * self.height + y

    def batch_step(self, pos: np.ndarray, actions: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
        """The dynamics of :meth:`step` for a batch: positions ``(N, 2)`` and actions ``(N,)``
        in ``0..3`` -> new positions ``(N, 2)`` (noise from ``rng``)."""
        move = self.speed * HEADINGS[np.asarray(actions, dtype=np.int64)]
        if self.noise > 0:
            move = move + self.noise * rng.standard_normal(move.shape)
        return np.clip(pos + move, 0.0, self.observation_space.high)

    #: ``distance`` takes batches ``(N, 2)`` (read by ``ltlrl compare --env``)
    distance.batched = True  # type: ignore[attr-defined]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._pos = np.array(self.start, dtype=np.float64)
        return self._pos.copy(), {"label": self.label(self._pos)}

    def step(self, action: Any):
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) \
                or not 0 <= action < 4:
            raise ValueError(f"Expected an action in Discrete(4), got {action!r}")
        move = self.speed * HEADINGS[int(action)]
        if self.noise > 0:
            move = move + self.noise * self.np_random.standard_normal(2)
        hi = self.observation_space.high
        self._pos = np.clip(self._pos + move, 0.0, hi)
        lab = self.label(self._pos)
        return self._pos.copy(), 0.0, False, False, {"label": lab}


def _axis_probs(n: int, centre: float, sigma: float) -> np.ndarray:
    """Probability of each unit cell ``[i, i+1]``, ``i < n``, for a coordinate ``N(centre,
    sigma^2)`` clipped to ``[0, n]``."""
    edges = np.arange(n + 1, dtype=np.float64)
    if sigma == 0:
        c = min(max(centre, 0.0), float(n))
        p = np.zeros(n)
        p[min(int(np.floor(c)), n - 1)] = 1.0
        return p
    cdf = norm.cdf((edges - centre) / sigma)
    cdf[0], cdf[-1] = 0.0, 1.0  # clipped tails fold into the border cells
    return np.diff(cdf)


def discretise(env: PointRobotEnv):
    """The cell MDP of ``env`` (see the module docstring): a
    :class:`~ltlrl.product.LabelledMDP` with ``W * H`` states (state ``x * H + y`` is the cell
    ``[x, x+1] x [y, y+1]``, position its centre), 4 actions, labels of the cell centres."""
    from ltlrl.product import LabelledMDP

    w, h = env.width, env.height
    n = w * h
    rows, cols, vals = [], [], []
    for x in range(w):
        for y in range(h):
            s = x * h + y
            for a in range(4):
                cx, cy = np.array([x + 0.5, y + 0.5]) + env.speed * HEADINGS[a]
                px = _axis_probs(w, cx, env.noise)
                py = _axis_probs(h, cy, env.noise)
                joint = np.outer(px, py).ravel()  # index x' * h + y'
                nz = np.flatnonzero(joint > 1e-12)
                p = joint[nz] / joint[nz].sum()
                rows += [s * 4 + a] * nz.size
                cols += nz.tolist()
                vals += p.tolist()
    T = sp.csr_matrix((vals, (rows, cols)), shape=(n * 4, n))
    labels = [env.label(np.array([x + 0.5, y + 0.5])) for x in range(w) for y in range(h)]
    sx, sy = int(env.start[0]), int(env.start[1])
    positions = np.array([[x + 0.5, y + 0.5] for x in range(w) for y in range(h)])
    return LabelledMDP(T, labels, sx * h + sy, positions=positions, atoms=env.atoms)
