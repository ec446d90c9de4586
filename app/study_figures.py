"""Figures of a study: how far each inverse is from the shortest trajectory, and where in the
workspace GLJI(AB) wins or loses."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gljmpa.planner.names import TABLE_I, label_of
from gljmpa.studies.summary import summarize
from gljmpa.studies.table import cell_number as _number

from .figure_tools import save_figure


def length_ratio_figure(rows: list[Mapping]):
    """Distribution of length / optimizer's shortest, per Table I inverse (converged plans)."""
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    data, labels = [], []
    for name in TABLE_I:
        ratios = [_number(r.get("length_over_opt")) for r in rows
                  if r.get("weighting_name") == name]
        ratios = [x for x in ratios if math.isfinite(x)]
        if ratios:
            data.append(ratios)
            labels.append(label_of(name))
    others = [_number(r.get("length_over_opt")) for r in rows
              if r.get("weighting_name") not in TABLE_I]
    others = [x for x in others if math.isfinite(x)]
    if others:
        data.append(others)
        labels.append("sampled")
    if data:
        ax.boxplot(data, tick_labels=labels, showfliers=True)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_ylabel("length / optimizer's shortest")
    else:
        ax.text(0.5, 0.5, "no converged plan with an optimizer result", ha="center",
                transform=ax.transAxes)
    ax.set_title("Trajectory length relative to the shortest found")
    return fig


def workspace_figure(rows: list[Mapping]):
    """Targets in the base frame, coloured by the fraction of comparisons GLJI(AB) wins there
    (shortest among Table I)."""
    per_target: dict[tuple, list[bool]] = {}
    for c in summarize(rows)["per_comparison"]:
        per_target.setdefault((c["target"][1], c["target"][2]), []).append(c["rank_named"] == 1)
    fig = Figure(figsize=(5.5, 5), layout="constrained")
    ax = fig.subplots()
    rejected = [(_number(r["target_x"]), _number(r["target_y"])) for r in rows
                if r.get("plan_status") == "rejected"]
    if rejected:
        rx, ry = zip(*set(rejected), strict=True)
        ax.scatter(rx, ry, marker="x", color="0.6", label="unreachable")
    if per_target:
        xy = np.array(list(per_target))
        share = np.array([np.mean(v) for v in per_target.values()])
        points = ax.scatter(xy[:, 0], xy[:, 1], c=share, cmap="RdYlGn", vmin=0, vmax=1, s=60,
                            edgecolors="k", label="targets")
        fig.colorbar(points, ax=ax, label="fraction where GLJI(AB) is shortest (Table I)")
    ax.plot(0, 0, "ks", ms=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x_e [m]")
    ax.set_ylabel("y_e [m]")
    ax.set_title("Where GLJI(AB) wins")
    if rejected or per_target:
        ax.legend(loc="best", fontsize=8)
    return fig


def write_figures(rows: list[Mapping], out: Path) -> list[Path]:
    """fig_length_ratio.png and fig_workspace.png into ``out`` (atomically)."""
    return [save_figure(length_ratio_figure(rows), Path(out) / "fig_length_ratio.png"),
            save_figure(workspace_figure(rows), Path(out) / "fig_workspace.png")]
