"""A figure per constrained plan, ``constraints_<INVERSE>.png``: its constraints over time.

From the plan's fine check (:func:`gljmpa.planner.constrained.fine_check`, the instants its
``constraints`` figures come from), one panel per kind the problem has:

* clearance: the smallest distance over the collision pairs, min_p d_p(t) [m], with the
  required D drawn and the closest pair named at its minimum;
* joint margins: μ_i(t) = min(θ_i − lo_i, hi_i − θ_i) [rad] per limited joint, the limit at 0;
* rates: |θ_j'(t)| / r_j per rate-limited joint, the limit at 1.

The data (:func:`constraint_series`) are computed where the plan is (the sweep's kernel is
there); the drawing (:func:`constraints_figure`) runs in a figure process.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

#: File name of a plan's figure; ``{inverse}`` its inverse's name.
FILE = "constraints_{inverse}.png"


def constraint_series(problem, lam: np.ndarray, options, inverse: str) -> dict:
    """The curves of the figure of the plan λ of ``problem`` (constrained), from its fine check:
    ``t`` (K,); ``clearance`` D or None; ``distance`` min over pairs of d (K,) or None and
    ``closest`` (pair name, t, d) at its minimum; ``joint_names``, ``joint_margin`` (K, a);
    ``rate_names``, ``rate_ratio`` (K, b) = |u|/limit."""
    from gljmpa.planner.constrained import fine_check

    values = fine_check(problem, np.asarray(lam, dtype=float), options)
    c = values.constraints
    series = {"inverse": inverse, "t": values.t, "clearance": None, "distance": None,
              "closest": None, "joint_names": tuple(c.state_names),
              "joint_margin": values.state, "rate_names": tuple(c.input_names),
              "rate_ratio": 1.0 - values.inputs}
    if values.distance.size:
        d = values.distance + c.clearance  # d_p = μ_p + D
        k, p = np.unravel_index(int(np.argmin(d)), d.shape)
        series.update(clearance=float(c.clearance), distance=d.min(axis=1),
                      closest=(str(c.distance.names[p]), float(values.t[k]), float(d[k, p])))
    return series


def constraints_figure(series: dict):
    """The figure of :func:`constraint_series`'s ``series`` (module docstring)."""
    from .figure_tools import stacked_axes

    panels = [kind for kind, present in (("clearance", series["distance"] is not None),
                                         ("joints", len(series["joint_names"]) > 0),
                                         ("rates", len(series["rate_names"]) > 0)) if present]
    fig, axes = stacked_axes(max(len(panels), 1),
                             f"{series['inverse']}: constraints along the plan")
    t = series["t"]
    for ax, kind in zip(axes, panels, strict=False):
        if kind == "clearance":
            ax.plot(t, series["distance"], label="smallest distance over the pairs")
            ax.axhline(series["clearance"], color="red", linestyle="--",
                       label=f"required D = {series['clearance']:g} m")
            name, tk, dk = series["closest"]
            ax.plot([tk], [dk], "o", color="black")
            ax.annotate(f"{name}: {dk:.3g} m", (tk, dk), textcoords="offset points",
                        xytext=(6, 6))
            ax.set_ylabel("clearance [m]")
        elif kind == "joints":
            for j, name in enumerate(series["joint_names"]):
                ax.plot(t, series["joint_margin"][:, j], label=name)
            ax.axhline(0.0, color="red", linestyle="--", label="limit")
            ax.set_ylabel("joint margin [rad]")
        else:
            for j, name in enumerate(series["rate_names"]):
                ax.plot(t, series["rate_ratio"][:, j], label=f"|{name}|")
            ax.axhline(1.0, color="red", linestyle="--", label="limit")
            ax.set_ylabel("|rate| / limit")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return fig


def submit_constraint_figures(writer, problem, options, results: list,
                              folder: str | os.PathLike) -> None:
    """Queue ``constraints_<INVERSE>.png`` of every result with constraints on ``writer``."""
    if problem.constraints is None:
        return
    for r in results:
        if r.constraints is None:
            continue
        series = constraint_series(problem, r.lam, options, r.inverse)
        writer.submit("gljmpa.app.constraint_figures:constraints_figure", (series,),
                      Path(folder) / FILE.format(inverse=r.inverse))
