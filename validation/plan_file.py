"""Rebuild a robot's planning problem and its plan from a file written by `gljmpa plan`."""

from __future__ import annotations

import os

import numpy as np

from gljmpa.models.robot import problem_from_dict
from gljmpa.planner.io import MAX_ARCHIVE_MIB, load_plan


def load_plan_file(path: str | os.PathLike, *, max_mib: float = MAX_ARCHIVE_MIB):
    """(problem, λ, inverse name) from a plan archive.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        The file is corrupt or truncated, not a plan, not a plan of a robot model, or its arrays
        do not fit its problem (other dimensions).
    """
    data = load_plan(path, max_mib=max_mib)
    where = f"plan file {str(path)!r}"
    try:
        problem = problem_from_dict(data["problem"])
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    lam = data["lam"]
    if lam.shape != (problem.s,):
        raise ValueError(f"{where}: λ has shape {lam.shape} but its problem needs "
                         f"({problem.s},) (m = {problem.system.m} inputs × "
                         f"{problem.basis.size} basis functions)")
    x = np.asarray(data["x"])
    if x.ndim != 2 or x.shape[1] != problem.system.n:
        raise ValueError(f"{where}: the state trajectory has shape {x.shape}, expected "
                         f"(samples, {problem.system.n})")
    return problem, lam, str(data.get("inverse", data["summary"].get("inverse", "plan")))
