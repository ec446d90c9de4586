"""Figures of a study: how far each inverse is from the shortest trajectory, and where in the
workspace GLJI(AB) wins or loses."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gljmpa.planner.names import TABLE_I, label_of
from gljmpa.studies.cases import end_branch_search
from gljmpa.studies.summary import summarize
from gljmpa.studies.table import cell_number as _number

from .figure_tools import save_figure


def _setting(row: Mapping) -> str:
    """The group a row's ratio is drawn in: its descent objective (or "plain"), and the
    end-branch search of a searching guess (the guesses of one λ0 pooled)."""
    objective = row.get("objective") or "none"
    label = "plain" if objective == "none" else f"descent: {objective}"
    search = end_branch_search(str(row.get("guess") or ""))
    if search is None:
        return label
    return label + (", auto end branch" if search == "auto" else f", {search} windings")


def length_ratio_figure(rows: list[Mapping]):
    """Distribution of length / optimizer's shortest, per Table I inverse (converged plans),
    one box per setting (:func:`_setting`) when the study has several."""
    settings = list(dict.fromkeys(_setting(r) for r in rows))
    legend_rows = math.ceil(len(settings) / 2) if len(settings) > 1 else 0
    fig = Figure(figsize=(8, 4.2 + 0.2 * legend_rows), layout="constrained")
    ax = fig.subplots()
    groups = [(label_of(name), lambda r, name=name: r.get("weighting_name") == name)
              for name in TABLE_I]
    groups.append(("sampled", lambda r: r.get("weighting_name") not in TABLE_I))
    width = 0.8 / max(1, len(settings))
    drawn, ticks, labels = False, [], []
    colours = [f"C{i}" for i in range(len(settings))]
    for g, (label, member) in enumerate(groups):
        present = False
        for k, setting in enumerate(settings):
            ratios = [_number(r.get("length_over_opt")) for r in rows
                      if member(r) and _setting(r) == setting]
            ratios = [x for x in ratios if math.isfinite(x)]
            if not ratios:
                continue
            position = g + (k - (len(settings) - 1) / 2) * width
            box = ax.boxplot([ratios], positions=[position], widths=width * 0.9,
                             patch_artist=True, showfliers=True)
            for patch in box["boxes"]:
                patch.set_facecolor(colours[k])
                patch.set_alpha(0.5)
            present = drawn = True
        if present:
            ticks.append(g)
            labels.append(label)
    if drawn:
        ax.set_xticks(ticks, labels)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_ylabel("length / optimizer's shortest")
        if len(settings) > 1:
            for k, setting in enumerate(settings):
                ax.fill_between([], [], color=colours[k], alpha=0.5, label=setting)
            # beside the boxes, not over them: below the axes, two columns
            fig.legend(loc="outside lower center", ncols=2, fontsize=8)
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
