"""Figure helpers shared by the paper's, the validation's and the studies' figures.

Matplotlib's object API with the Agg canvas: no display needed, no global state.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gljmpa.planner.atomic import atomic_write

#: Figure resolution (dots per inch) of every PNG the application writes.
DPI = 130

#: Samples a curve is drawn with at most: more than a figure's pixels across, far fewer than a
#: replay's 20,001 records.
CURVE_POINTS = 3000


def save_figure(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)

    def write(tmp: str) -> None:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=DPI)

    return atomic_write(path, write)


def png_bytes(draw, args: tuple) -> bytes:
    """The PNG of ``draw(*args)``, a matplotlib Figure on the Agg canvas."""
    fig = draw(*args)
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def sampled(n: int, points: int = CURVE_POINTS) -> np.ndarray:
    """Indices of every k-th of ``n`` samples and the last, k the smallest stride that keeps
    at most about ``points``: for smooth curves and paths."""
    k = max(1, -(-n // points))
    return np.unique(np.append(np.arange(0, n, k), n - 1)) if n else np.arange(0)


def envelope(t: np.ndarray, y: np.ndarray, points: int = CURVE_POINTS
             ) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to about ``points`` samples that draw as the full curve does: the data in
    buckets of k samples, each bucket's minimum and maximum in time order. Every extreme of a
    jagged error curve is kept; a curve short enough is returned unchanged."""
    n = len(y)
    k = -(-2 * n // points)
    if k <= 2:
        return t, y
    full = n - n % k
    idx = np.arange(full).reshape(-1, k)
    lo = idx[np.arange(len(idx)), np.argmin(y[:full].reshape(-1, k), axis=1)]
    hi = idx[np.arange(len(idx)), np.argmax(y[:full].reshape(-1, k), axis=1)]
    keep = np.sort(np.unique(np.concatenate([lo, hi, np.arange(full, n), [0, n - 1]])))
    return t[keep], y[keep]


def stacked_axes(rows: int, title: str) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(8, 2.2 * rows + 0.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, 1, sharex=True))
    fig.suptitle(title)
    return fig, axes
