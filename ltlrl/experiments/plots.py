"""Figures shared by the experiments: a headless pyplot and the responsibilities plot.

- :func:`pyplot`: ``matplotlib.pyplot`` on the non-interactive ``Agg`` backend (imported
  only when a figure is drawn, so the experiments run without a display);
- :func:`plot_responsibilities`: ``P(c_j | tau^i)`` against the demonstration index, one
  panel per cluster (thesis Fig. 3.1), used by ``ltlrl reproduce chapter3`` and
  ``ltlrl cluster``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["pyplot", "plot_responsibilities"]


def pyplot() -> Any:
    """``matplotlib.pyplot`` with the ``Agg`` backend selected (if no other was forced)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def plot_responsibilities(resp: np.ndarray, path: str | Path, *, title: str,
                          order: list[int] | None = None,
                          column_titles: list[str] | None = None) -> Path:
    """Responsibilities ``resp`` ``(n, K)`` as ``K`` panels of ``P(c_j | tau^i)`` against
    ``i = 1..n`` (Fig. 3.1), written to ``path`` (PNG).

    Args:
        resp: ``(n, K)`` responsibilities, rows sum to 1.
        path: the image file.
        title: the figure's title.
        order: the clusters in panel order (default ``0..K-1``).
        column_titles: a title per panel (default ``"cluster c"``).

    Returns:
        ``path``.
    """
    plt = pyplot()
    resp = np.asarray(resp)
    K = resp.shape[1]
    order = list(range(K)) if order is None else order
    fig, axes = plt.subplots(1, K, figsize=(3.0 * K, 2.6), sharey=True, squeeze=False)
    idx = np.arange(1, resp.shape[0] + 1)
    for c, j in enumerate(order):
        ax = axes[0, c]
        ax.plot(idx, resp[:, j], ".", ms=4)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("demonstration i")
        ax.set_title(column_titles[c] if column_titles else f"cluster {c + 1}")
    axes[0, 0].set_ylabel(r"$P(c_j \mid \tau^i)$")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
