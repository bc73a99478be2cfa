"""Tile coding features for ``Box`` observations (numpy only; Sutton & Barto 2018, Sec. 9.5.4).

A *tiling* is a grid over the box ``[low, high]`` with ``tiles[i]`` tiles of width
``w_i = (high_i - low_i) / tiles[i]`` along axis ``i``, shifted by an offset ``o_k`` in
``[0, w)``; ``n_tilings`` tilings with different offsets partition the box ``n_tilings`` times.
An observation ``x`` activates one tile per tiling, the tile with per-axis index
``floor((x - low + o_k) / w)`` in ``0 .. tiles[i]`` (one more than ``tiles[i]`` because of
the shift), so exactly ``n_tilings`` features are nonzero; two observations share the more
tiles the closer they are (all of them when they are closer than ``min(o_k)`` per axis, none
when further apart than ``w`` along an axis). Linear function approximation on these features
(thesis Ch. 2, ``V(s; w) = w . f(s)``) generalises locally, at cost ``O(n_tilings)`` per step.

Offsets (``offsets=``): ``"uniform"`` (default): tiling ``k`` is shifted by
``(k / n_tilings) * (1, 3, 5, ...) * w`` modulo ``w`` (the asymmetric displacements Sutton &
Barto recommend, odd per-axis factors), then by a random fraction of ``w / n_tilings`` drawn
from ``seed``; ``"random"``: every offset uniform in ``[0, w)`` from ``seed``.

Feature index: tiling ``k``'s tile ``(j_1, ..., j_d)`` is feature ``k * T + ravel(j)`` with
``T = prod(tiles + 1)`` (``size=None``), or, with ``size=M`` (hashed tile coding, for many
dimensions), ``hash(k, j) mod M`` with a fixed multiplicative hash (collisions merge tiles).
The active features have value ``1 / n_tilings`` (``normalise=True``: they sum to 1, so a
value is the mean of ``n_tilings`` weights and step sizes need no division by the number of
tilings) or 1.

``f = TileCoding(low, high, tiles=10, n_tilings=8, seed=0)``: ``f(x)`` maps ``(N, d)`` to dense
``(N, n_features)``; ``f.active(x)`` gives the ``(N, n_tilings)`` active indices. An
observation outside the box (beyond a relative tolerance of ``1e-9``) or with NaN is a
``ValueError`` naming it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["TileCoding", "OFFSETS"]

#: Offset schemes of :class:`TileCoding`.
OFFSETS = ("uniform", "random")
_PRIMES = np.array([1, 2654435761, 2246822519, 3266489917, 668265263, 374761393, 2166136261,
                    16777619, 3323198485, 2870177450], dtype=np.uint64)


class TileCoding:
    """Grid (or hashed) tile coding over a box (see the module docstring).

    Args:
        low, high: the box, ``(d,)`` finite with ``high > low``.
        tiles: tiles per axis of one tiling (int or ``(d,)``, >= 1).
        n_tilings: number of tilings (>= 1).
        seed: seeds the offsets.
        offsets: ``"uniform"`` or ``"random"``.
        size: ``None`` (one feature per tile of every tiling) or the size of the hashed
            feature vector.
        normalise: active features ``1 / n_tilings`` (default) or 1.
    """

    def __init__(self, low: Sequence[float], high: Sequence[float],
                 tiles: int | Sequence[int] = 8, *, n_tilings: int = 8, seed: int = 0,
                 offsets: str = "uniform", size: int | None = None,
                 normalise: bool = True) -> None:
        lo = np.asarray(low, dtype=np.float64).ravel()
        hi = np.asarray(high, dtype=np.float64).ravel()
        if lo.shape != hi.shape or lo.size == 0 or not (np.isfinite(lo).all()
                                                        and np.isfinite(hi).all()):
            raise ValueError(f"Expected finite low and high of one shape, got {lo} and {hi}")
        if not (hi > lo).all():
            raise ValueError(f"Expected high > low in every dimension, got {lo} and {hi}")
        t = np.asarray(tiles)
        if t.dtype.kind not in "iu" or (t.ndim == 1 and t.size != lo.size) or t.ndim > 1:
            raise ValueError(f"Expected tiles an int or {lo.size} ints, got {tiles!r}")
        t = np.broadcast_to(t.astype(np.int64), lo.shape).copy()
        if (t < 1).any():
            raise ValueError(f"Expected at least 1 tile per dimension, got {tiles!r}")
        for name, v in (("n_tilings", n_tilings), ("seed", seed)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"Expected {name} an int, got {v!r}")
        if n_tilings < 1:
            raise ValueError(f"Expected n_tilings >= 1, got {n_tilings!r}")
        if offsets not in OFFSETS:
            raise ValueError(f"Expected offsets in {OFFSETS}, got {offsets!r}")
        if size is not None and (isinstance(size, bool) or not isinstance(size, (int, np.integer))
                                 or size < 1):
            raise ValueError(f"Expected size None or a positive int, got {size!r}")
        self.low, self.high, self.tiles = lo, hi, t
        self.dim = int(lo.size)
        self.n_tilings = int(n_tilings)
        self.width = (hi - lo) / t
        rng = np.random.default_rng(int(seed))
        if offsets == "uniform":
            odd = 2 * np.arange(self.dim) + 1
            frac = (np.arange(self.n_tilings)[:, None] * odd[None] / self.n_tilings) % 1.0
            frac = (frac + rng.random(self.dim)[None] / self.n_tilings) % 1.0
        else:
            frac = rng.random((self.n_tilings, self.dim))
        #: ``(n_tilings, d)`` offsets, each in ``[0, width)``.
        self.offsets = frac * self.width
        self._per_tiling = int(np.prod(t + 1))
        self._strides = np.cumprod(np.concatenate([[1], (t + 1)[::-1][:-1]]))[::-1].astype(
            np.int64)
        self.size = None if size is None else int(size)
        self.n_features = (self.n_tilings * self._per_tiling if size is None else int(size))
        self.value = 1.0 / self.n_tilings if normalise else 1.0

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1 and x.size == self.dim:
            x = x.reshape(1, -1)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"Expected observations of shape (N, {self.dim}), got {x.shape}")
        tol = 1e-9 * (self.high - self.low)
        bad = ~np.isfinite(x).all(axis=1) | (x < self.low - tol).any(axis=1) | (
            x > self.high + tol).any(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"Expected observations in the box [{self.low.tolist()}, "
                             f"{self.high.tolist()}] of the tile coding, got {x[i].tolist()} "
                             f"(row {i})")
        return np.clip(x, self.low, self.high)

    def active(self, x: np.ndarray) -> np.ndarray:
        """``(N, n_tilings)`` int64 indices of the active tiles of ``x`` ``(N, d)``."""
        x = self._check(x)
        rel = (x - self.low)[:, None, :] + self.offsets[None]  # (N, K, d)
        j = np.floor(rel / self.width).astype(np.int64)
        j = np.clip(j, 0, self.tiles)  # x == high with offset 0 lands on the last index
        k = np.arange(self.n_tilings, dtype=np.int64)
        if self.size is None:
            return k[None] * self._per_tiling + j @ self._strides
        h = (k[None].astype(np.uint64) * _PRIMES[-1])
        for i in range(self.dim):
            h = h ^ (j[:, :, i].astype(np.uint64) * _PRIMES[i % (len(_PRIMES) - 1)])
            h = h * np.uint64(0x100000001B3)
        return (h % np.uint64(self.size)).astype(np.int64)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Dense ``(N, n_features)`` features of ``x`` ``(N, d)``."""
        idx = self.active(x)
        out = np.zeros((idx.shape[0], self.n_features))
        rows = np.repeat(np.arange(idx.shape[0]), self.n_tilings)
        np.add.at(out, (rows, idx.ravel()), self.value)
        return out

    def __repr__(self) -> str:
        return (f"TileCoding({self.dim}-d, tiles {self.tiles.tolist()}, {self.n_tilings} "
                f"tilings, {self.n_features} features{', hashed' if self.size else ''})")
