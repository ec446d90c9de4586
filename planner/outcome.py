"""The end of a plan: the last iterate's accuracy, its trajectory, and the :class:`PlanResult`."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from .evaluation import Evaluation
from .grid import REFINE_FACTOR, SweepGrid
from .history import HistoryRecorder
from .names import OBJECTIVES
from .objectives import gram_matrix, reported_value
from .options import PlanOptions
from .result import STATUS_MESSAGE, DescentInfo, FlowInfo, PlanResult, Status, Trajectory
from .sweep import SweepResult, run_sweep


def sample_trajectory(problem, weights, lam: np.ndarray, steps: int, tableau, samples: int
                      ) -> tuple[Trajectory, SweepResult]:
    """The trajectory at λ on a uniform grid of ``samples`` points (t, x, u, y).

    Integrated with at least 2·``steps`` steps (a multiple of samples − 1); the sweep is
    returned too, for its (more accurate) length and energy.
    """
    stride = max(1, math.ceil(2 * steps / (samples - 1)))
    sw = run_sweep(problem, weights, lam, steps=stride * (samples - 1), tableau=tableau,
                   sensitivities=False, record=True)
    x = sw.xs[::stride].copy()
    t = np.linspace(0.0, problem.T, samples)
    u = problem.basis.controls(lam, t, problem.system.m)
    y = np.array([problem.system.k(xi) for xi in x])
    return Trajectory(t=t, x=x, u=u, y=y), sw


def plan_result(grid: SweepGrid, history: HistoryRecorder, last: Evaluation, status: Status,
                detail: str, accuracy: float, options: PlanOptions, *, method: str,
                started: float, flow: FlowInfo | None = None,
                descent: DescentInfo | None = None, projected: float | None = None
                ) -> PlanResult:
    """Assemble the result at the last iterate ``last``; with ``descent``, the objective's
    value there (from the sampling sweep) and ``projected``, the norm of its projected gradient.

    ``accuracy`` is the sweep-error estimate at ``last`` if known (else ``inf``: it is measured
    now). An estimate above REFINE_FACTOR × sweep_tol gives a ``RuntimeWarning``.
    """
    if not math.isfinite(accuracy):
        accuracy = grid.accuracy(last)
    limit = REFINE_FACTOR * grid.tol
    if accuracy > limit:
        what = (f"steps = {grid.steps} (fixed)" if not grid.automatic
                else f"the largest step count tried ({grid.steps})")
        warnings.warn(f"{grid.weights.name}: estimated sweep error {accuracy:.3g} at the final λ "
                      f"exceeds {limit:g} (10 × sweep_tol) with {what}"
                      + ("; the planning error is not trustworthy" if accuracy > options.tol
                         else "") + "; use more steps or steps=None", RuntimeWarning,
                      stacklevel=3)
    trajectory, fine = sample_trajectory(grid.problem, grid.weights, last.lam, grid.steps,
                                         grid.tableau, options.samples)
    grid.sweeps += 1
    objective = (descent.objective if descent is not None and descent.objective in OBJECTIVES
                 else None)  # a descent of the constraints' penalty alone reports no objective
    value = (None if objective is None else
             reported_value(objective, last.lam, fine, gram_matrix(grid.problem)))
    return PlanResult(
        inverse=grid.weights.name, status=status,
        message=f"{STATUS_MESSAGE[status]} ({detail})", lam=last.lam.copy(), error=last.e,
        iterations=len(history) - 1, sweeps=grid.sweeps, length=fine.length,
        energy=fine.energy, history=history.history(), trajectory=trajectory, steps=grid.steps,
        integration_error=accuracy, method=method,
        gamma=options.gamma if method == "euler" else None,
        wall_time=time.perf_counter() - started, flow=flow, objective=objective,
        objective_value=value, projected_gradient=projected, descent=descent)
