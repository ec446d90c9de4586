"""Rebuild an SRC planning problem and its plan from a file written by `gljmpa plan`."""

from __future__ import annotations

import os

import numpy as np

from planner.io import load_plan


def load_src_plan(path: str | os.PathLike):
    """(problem, λ, inverse name) from a plan archive.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        The file is corrupt or truncated, not a plan, not an SRC robot plan, or its arrays do
        not fit its problem (other dimensions).
    """
    from models.paper import paper_problem
    from models.src_params import SRCParameters

    data = load_plan(path)
    where = f"plan file {str(path)!r}"
    problem_d = data["problem"]
    meta = problem_d.get("metadata", {})
    if meta.get("model") != "src":
        raise ValueError(f"{where} is not an SRC robot plan (system "
                         f"{problem_d.get('system', '?')!r}); only SRC plans can be replayed")
    try:
        basis = problem_d["basis"]
        params = SRCParameters(**meta["parameters"])
        problem = paper_problem(params=params, a3=float(meta["a3"]), T=float(problem_d["T"]),
                                x0=problem_d["x0"], y_d=problem_d["y_d"],
                                harmonics=int(basis["harmonics"]),
                                orthonormal=bool(basis["orthonormal"]),
                                lambda0=problem_d["lambda0"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{where} has an incomplete problem description: {exc!r}") from None
    except ValueError as exc:
        raise ValueError(f"{where} describes an invalid problem: {exc}") from None
    lam = np.asarray(data["lam"], dtype=float)
    if lam.shape != (problem.s,):
        raise ValueError(f"{where}: λ has shape {lam.shape} but its problem needs "
                         f"({problem.s},) (m = 2 inputs × {problem.basis.size} basis functions)")
    x = np.asarray(data["x"])
    if x.ndim != 2 or x.shape[1] != problem.system.n:
        raise ValueError(f"{where}: the state trajectory has shape {x.shape}, expected "
                         f"(samples, {problem.system.n})")
    if not np.all(np.isfinite(lam)):
        raise ValueError(f"{where}: λ is not finite")
    return problem, lam, str(data.get("inverse", data["summary"].get("inverse", "plan")))
