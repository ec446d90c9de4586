"""Which figures a command writes, queued on a :class:`~gljmpa.app.figure_workers.FigureWriter`
by name: the command's process need not import matplotlib when helpers draw them."""

from __future__ import annotations

import os
from pathlib import Path

from .figure_labels import Labels
from .figure_workers import FigureWriter

#: Figs. 3–6 of the paper: file name, drawing function in gljmpa.app.paper_figures.
PAPER = (("fig3_controls.png", "controls_figure"), ("fig4_states.png", "states_figure"),
         ("fig5_length.png", "length_figure"), ("fig6_end_effector.png", "output_path_figure"))

#: The MuJoCo validation's figures: file name, function in gljmpa.app.validation_figures.
VALIDATION = (("mujoco_base_angle.png", "base_angle_figure"),
              ("mujoco_joint_angles.png", "joint_angles_figure"),
              ("mujoco_end_effector.png", "end_effector_figure"),
              ("mujoco_momentum.png", "momentum_figure"))


def submit_paper_figures(writer: FigureWriter, results: list, problem,
                         folder: str | os.PathLike) -> None:
    """Queue Figs. 3–6 of ``results`` on ``writer``."""
    labels = Labels.of(problem)
    for file, name in PAPER:
        writer.submit(f"gljmpa.app.paper_figures:{name}", (results, labels), Path(folder) / file)


def submit_validation_figures(writer: FigureWriter, replays: list, folder: str | os.PathLike,
                              target=None) -> None:
    """Queue the four validation figures of ``replays`` on ``writer``."""
    for file, name in VALIDATION:
        args = (replays, target) if name == "end_effector_figure" else (replays,)
        writer.submit(f"gljmpa.app.validation_figures:{name}", args, Path(folder) / file)


def write_paper_figures(results: list, problem, folder: str | os.PathLike, *,
                        workers: int | None = 1) -> list[Path]:
    """Write Figs. 3–6 into ``folder`` (drawn in this process by default); their paths."""
    with FigureWriter(workers) as writer:
        submit_paper_figures(writer, results, problem, folder)
        return writer.finish()


def write_validation_figures(replays: list, folder: str | os.PathLike, target=None, *,
                             workers: int | None = 1) -> list[Path]:
    """Write the four validation figures into ``folder``; their paths."""
    with FigureWriter(workers) as writer:
        submit_validation_figures(writer, replays, folder, target)
        return writer.finish()
