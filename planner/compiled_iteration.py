"""The Euler iteration (13) run by the compiled kernel, chunk by chunk.

:func:`gljmpa.planner.plan` calls :func:`plan_compiled` unless told ``loop="python"`` (or the
weights are functions of the state, whose admissibility the Python loop checks after every
sweep). The kernel's ``euler_chunk`` (:mod:`gljmpa.planner.euler_template`) does in numba what
:mod:`gljmpa.planner.iteration` and :mod:`gljmpa.planner.grid` do in Python, in the same order
with the same compiled helpers, so both give the same iterates; Python runs once per chunk of
:data:`CHUNK` iterations, to report progress (every iterate of the chunk, after the chunk) and
to assemble the result.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .evaluation import Evaluation
from .grid import RECHECK_DISTANCE, RECHECK_EVERY, REFINE_FACTOR, SweepGrid
from .history import HistoryRecorder, ProgressCallback
from .kernels import kernels_for
from .options import PlanOptions
from .outcome import plan_result
from .result import PlanResult, Status
from .smallmath import norm2
from .steps import LENGTH_SLACK, N_GIVE_UP, N_MIN, N_STAGNATION, STAGNATION
from .sweep import SweepResult, zero_blocks
from .weights import LagrangianWeights, WeightKind

#: Iterations per call of the compiled loop (progress is reported between calls).
CHUNK = 25

_CONSTS = np.array([RECHECK_DISTANCE, RECHECK_EVERY, REFINE_FACTOR, LENGTH_SLACK, N_GIVE_UP,
                    N_STAGNATION, STAGNATION, N_MIN], dtype=float)


def compiles(weights: LagrangianWeights) -> bool:
    """Whether the compiled loop runs these weights (all but functions of the state)."""
    return weights.kind in (WeightKind.CONSTANT, WeightKind.AB)


def plan_compiled(problem, weights: LagrangianWeights, options: PlanOptions, lam: np.ndarray,
                  progress: ProgressCallback | None, started: float) -> PlanResult:
    """(13) from ``lam`` by the compiled loop; the same result as the Python loop."""
    system, basis = problem.system, problem.basis
    grid = SweepGrid(problem, weights, options, lam)
    kernel = kernels_for(system, basis, weights)
    tab = grid.tableau
    n, s, r = system.n, problem.s, system.r
    omega = (weights.omega if weights.kind == WeightKind.CONSTANT
             else np.zeros((n + system.m,) * 2))
    q_zero, s_zero = zero_blocks(omega, n)
    lam = lam.copy()
    checked_at = lam.copy()
    last = {"lam": np.zeros(s), "e": np.zeros(r), "x": np.zeros(n), "Z": np.zeros((n, s)),
            "W": np.zeros((s, s))}
    ist = np.zeros(11, dtype=np.int64)
    ist[kernel.STEPS], ist[kernel.AUTO], ist[kernel.SWEEPS] = grid.steps, int(grid.automatic), \
        grid.sweeps
    fst = np.zeros(9)
    fst[kernel.ACCURACY], fst[kernel.E0] = math.inf, -1.0
    hist = np.zeros((CHUNK, 5))
    rows: list[np.ndarray] = []
    while True:
        code = kernel.euler_chunk(
            system.params, basis.kernel_params, problem.x0, problem.T, tab.a, tab.b, tab.c,
            int(weights.kind), omega, float(weights.alpha), q_zero, s_zero, problem.y_d,
            float(options.gamma),
            float(options.tol), int(options.max_iter), float(grid.tol), int(grid.max_steps),
            float(options.singular_tol), float(options.divergence), int(tab.order), _CONSTS,
            lam, checked_at, last["lam"], last["e"], last["x"], last["Z"], last["W"], ist, fst,
            hist, CHUNK)
        count = int(ist[kernel.COUNT])
        rows.append(hist[:count].copy())
        if ist[kernel.REFINE_CODE] == 3:  # refinement stopped at the round-off floor
            warnings.warn(f"{problem.name}: the sweep's estimated error stagnates at "
                          f"{fst[kernel.DETAIL2]:.3g} (round-off, ‖λ‖ = "
                          f"{fst[kernel.LAMNORM]:.3g}) above the target {grid.tol:g}; "
                          f"continuing with N = {int(ist[kernel.FLOOR_STEPS])} steps",
                          RuntimeWarning, stacklevel=3)
            ist[kernel.REFINE_CODE] = 0
        if progress is not None:  # every iterate of the chunk, in order, as the Python loop
            done = sum(len(chunk) for chunk in rows[:-1])
            for offset, error in enumerate(rows[-1][:, 0]):
                progress(done + offset, float(error))
        if code != kernel.CONTINUE:
            break
    grid.steps, grid.sweeps = int(ist[kernel.STEPS]), int(ist[kernel.SWEEPS])
    grid.at_floor = bool(ist[kernel.AT_FLOOR])
    table = np.vstack(rows) if rows else np.zeros((0, 5))
    if table.shape[0] == 0:
        raise ValueError("the sweep at lambda0 is not finite (non-finite sweep at iteration "
                         "0); check x0, lambda0 and the system's functions")
    status, detail = _outcome(kernel, code, ist, fst, options, grid, lam, float(table[-1, 3]))
    history = _history(table)
    sweep = SweepResult(x_T=last["x"].copy(), Z_T=last["Z"].copy(), W=last["W"].copy(),
                        length=float(fst[kernel.LAST_LENGTH]),
                        energy=float(fst[kernel.LAST_ENERGY]), steps=int(ist[kernel.LAST_STEPS]))
    evaluation = Evaluation(lam=last["lam"].copy(), sweep=sweep, e=last["e"].copy(),
                            J=np.zeros((r, s)))
    accuracy = (float(fst[kernel.ACCURACY]) if status is Status.CONVERGED and grid.automatic
                else math.inf)
    return plan_result(grid, history, evaluation, status, detail, accuracy, options,
                       method="euler", started=started)


def _history(table: np.ndarray) -> HistoryRecorder:
    history = HistoryRecorder()
    history.errors = table[:, 0].tolist()
    history.lengths = table[:, 1].tolist()
    history.energies = table[:, 2].tolist()
    history.sigmas = table[:, 3].tolist()
    history.step_norms = table[:-1, 4].tolist()
    return history


def _outcome(kernel, code: int, ist, fst, options: PlanOptions, grid: SweepGrid,
             lam: np.ndarray, last_sigma: float) -> tuple[Status, str]:
    """The status and the message the Python loop gives for the same stop."""
    iteration = int(ist[kernel.STOP_IT])
    e_norm = float(fst[kernel.ENORM])
    if code == kernel.CONVERGED:
        return Status.CONVERGED, f"‖e‖ = {e_norm:.3g} <= {options.tol:g} after {iteration} " \
                                 "iterations"
    if code == kernel.MAX_ITER:
        return Status.MAX_ITER, f"‖e‖ = {e_norm:.3g} > {options.tol:g} after {iteration} " \
                                "iterations"
    if code == kernel.DIVERGED_SWEEP:
        return Status.DIVERGED, f"non-finite sweep at iteration {iteration}"
    if code == kernel.DIVERGED_GROWTH:
        return Status.DIVERGED, (f"‖e‖ = {e_norm:.3g} at iteration {iteration} exceeds "
                                 f"{options.divergence:g} × the initial "
                                 f"{fst[kernel.E0]:.3g}")
    if code == kernel.SINGULAR_W:
        return Status.SINGULAR, f"at iteration {iteration}: W is not positive definite"
    if code == kernel.SINGULAR:  # σ_min(J) of the singular iterate: its history's last entry
        return Status.SINGULAR, (
            f"at iteration {iteration}: M = J W^-1 J^T is singular: sigma_min(J) = "
            f"{last_sigma:.3g}, sigma_min/sigma_max of J W^-1/2 = "
            f"{fst[kernel.DETAIL1]:.3g} < {options.singular_tol:g}")
    at = f"at iteration {iteration} (‖λ‖ = {norm2(lam):.3g})"
    if code == kernel.INACCURATE_CAP:
        return Status.INACCURATE, (f"{at} the sweep needs more than max_steps = "
                                   f"{grid.max_steps} steps (estimated error "
                                   f"{fst[kernel.DETAIL1]:.3g} with {int(ist[kernel.STEPS])})")
    if ist[kernel.REFINE_CODE] == 1:
        reason = (f"the sweep is not finite at this λ even with N = "
                  f"{2 * int(ist[kernel.FLOOR_STEPS])} steps (does the state escape before "
                  "T?); check x0, lambda0, T and the system")
    else:
        advice = "raise sweep_tol" + (" or use integrator='dop853'"
                                      if grid.tableau.name != "dop853" else "")
        reason = (f"the sweep cannot reach an accuracy of {grid.tol:g} with "
                  f"{grid.tableau.name} and N <= {grid.max_steps} steps (estimated error "
                  f"{fst[kernel.DETAIL1]:.3g}); {advice}")
    return Status.INACCURATE, f"{at}: {reason}"
