"""The paper's figures for a set of plans, all inverses overlaid (Figs. 3–6).

Matplotlib's object API with the Agg canvas: no display needed, no global state.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from gljmpa.planner.names import label_of
from gljmpa.planner.result import PlanResult

from .figure_labels import Labels
from .figure_tools import stacked_axes


def _time_series_figure(results: list[PlanResult], labels, values, title: str) -> Figure:
    fig, axes = stacked_axes(len(labels), title)
    for res in results:
        series = values(res.trajectory)
        for i, ax in enumerate(axes):
            ax.plot(res.trajectory.t, series[:, i], label=label_of(res.inverse))
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=8, ncol=3)
    return fig


def controls_figure(results: list[PlanResult], problem) -> Figure:
    """Fig. 3: the controls u(t) of every plan."""
    problem = Labels.of(problem)
    return _time_series_figure(results, problem.input_labels, lambda tr: tr.u,
                               f"Controls — {problem.name}")


def states_figure(results: list[PlanResult], problem) -> Figure:
    """Fig. 4: the state trajectories x(t) of every plan."""
    problem = Labels.of(problem)
    return _time_series_figure(results, problem.state_labels, lambda tr: tr.x,
                               f"State trajectories — {problem.name}")


def length_figure(results: list[PlanResult], problem) -> Figure:
    """Fig. 5: trajectory length l_θ = ∫‖x'_θ‖ dt against iteration θ; where a null-space
    descent followed the convergence of ‖e‖, a dot marks its start and the length falls after
    it."""
    problem = Labels.of(problem)
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.subplots()
    marked = False
    for res in results:
        theta = np.arange(res.history.length.size)
        (line,) = ax.plot(theta, res.history.length,
                          label=f"{label_of(res.inverse)}: {res.length:.4f}")
        start = res.history.descent_start
        if start is not None:
            ax.plot(theta[start], res.history.length[start], "o", color=line.get_color())
            marked = True
    if marked:
        ax.plot([], [], "o", color="0.4", label="‖e‖ <= tol: the null-space descent starts")
    ax.set_xlabel(r"iteration $\theta$")
    ax.set_ylabel(r"$l_\theta = \int_0^T \|\dot x_\theta\|\,dt$")
    ax.set_title(f"Euclidean length of the solutions — {problem.name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def end_effector_axes(labels) -> tuple[int, int]:
    """Where the end effector's x_e and y_e are in the output: (1, 2) after the SRC's or a
    planar robot's φ, (3, 4) after a spatial robot's rotation vector."""
    labels = list(labels)
    if "x_e" in labels and "y_e" in labels:
        return labels.index("x_e"), labels.index("y_e")
    return 1, 2


def output_path_figure(results: list[PlanResult], problem, axes_idx=None) -> Figure:
    """Fig. 6: the path of two outputs, by default the end effector's x_e, y_e in the base
    frame (:func:`end_effector_axes`; a spatial robot's path seen from above)."""
    problem = Labels.of(problem)
    labels = problem.output_labels
    i, j = end_effector_axes(labels) if axes_idx is None else axes_idx
    fig = Figure(figsize=(6.5, 6), layout="constrained")
    ax = fig.subplots()
    for res in results:
        y = res.trajectory.y
        ax.plot(y[:, i], y[:, j], label=label_of(res.inverse))
    if results:
        y0 = results[0].trajectory.y[0]
        ax.plot(y0[i], y0[j], "ko", label="start")
    ax.plot(problem.y_d[i], problem.y_d[j], "r*", markersize=14, label="target $y_d$")
    ax.set_xlabel(f"{labels[i]} [m]")
    ax.set_ylabel(f"{labels[j]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("End-effector paths (base frame)" if "z_e" not in labels
                 else "End-effector paths (base frame, x–y view)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
