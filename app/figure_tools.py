"""Figure helpers shared by the paper's, the validation's and the studies' figures.

Matplotlib's object API with the Agg canvas: no display needed, no global state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gljmpa.planner.atomic import atomic_write


def save_figure(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)

    def write(tmp: str) -> None:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=130)

    return atomic_write(path, write)


def stacked_axes(rows: int, title: str) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(8, 2.2 * rows + 0.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, 1, sharex=True))
    fig.suptitle(title)
    return fig, axes
