"""The parametric GLJMPA, eq. (13): λ_{θ+1} = λ_θ − γ W⁻¹ Jᵀ M⁻¹ e_θ until ‖e‖ ≤ tol.

This is the iteration step by step in Python, the reference; by default :func:`plan` runs the
same iteration compiled (:mod:`gljmpa.planner.compiled_iteration`), which gives the same
iterates.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .compiled_iteration import compiles, plan_compiled
from .constrained import (
    BLOCKED_HALVINGS,
    BLOCKED_ITERATIONS,
    MAX_RETREATS,
    SWITCH_HALVINGS,
    blocked_detail,
    deepened,
    halving_window,
    null_space_step,
    prioritized_step,
    with_constraints,
)
from .constraints import evaluate_constraints
from .glji import SingularStepError, glji_step
from .grid import SweepGrid
from .history import HistoryRecorder, ProgressCallback
from .options import PlanOptions
from .outcome import plan_result
from .problem import PlanningProblem
from .result import PlanResult, PlanStop, Status
from .smallmath import norm2
from .weights import LagrangianWeights, resolve_weights


def plan(problem: PlanningProblem, inverse: str | LagrangianWeights = "GLJI_AB",
         options: PlanOptions | None = None, *, lambda0: np.ndarray | None = None,
         progress: ProgressCallback | None = None) -> PlanResult:
    """Solve ``problem`` with GLJMPA (13) and the Jacobian inverse ``inverse``.

    Parameters
    ----------
    problem : PlanningProblem
    inverse : str or LagrangianWeights
        A Table I name (``JP``, ``LJI``, ``GLJI1``, ``GLJI2``, ``GLJI3``, ``GLJI_AB``) or weights.
    options : PlanOptions, optional
    lambda0 : (s,) array, optional
        Initial guess; defaults to ``problem.lambda0``.
    progress : callable, optional
        ``progress(iteration, error_norm)``, called for each evaluated iterate in order (the
        compiled loop calls it after each chunk of up to 25 iterations), and for each step of
        the null-space descent.

    With ``options.objective`` set, the converged plan goes on to a local minimum of that
    objective on the solution set (:mod:`gljmpa.planner.descent`); the result then also
    carries the objective's value and its projected gradient.

    Returns
    -------
    PlanResult
        Never contains NaN: a non-finite sweep stops with ``Status.DIVERGED`` and the result
        holds the last finite iterate.

    Raises
    ------
    ValueError
        Inadmissible or ill-fitting weights, a bad λ0, a sweep that is not finite at λ0, or an
        unreachable sweep accuracy at λ0.
    """
    started = time.perf_counter()
    options = options or PlanOptions()
    weights = resolve_weights(inverse, problem.system.n, problem.system.m)
    lam = problem.initial_guess(lambda0)
    if options.loop == "compiled" and compiles(weights) and (
            problem.constraints is None or problem.constraints.empty):
        plain = plan_compiled(problem, weights, options, lam, progress, started)
    else:
        plain = _plan_python(problem, weights, options, lam, progress, started)
    return with_constraints(problem, weights, plain, options, progress=progress,
                            started=started)


def _plan_python(problem: PlanningProblem, weights: LagrangianWeights, options: PlanOptions,
                 lam: np.ndarray, progress: ProgressCallback | None, started: float
                 ) -> PlanResult:
    """(13) step by step, the reference of the compiled loop."""
    grid = SweepGrid(problem, weights, options, lam)
    constraints = problem.constraints if problem.constraints and \
        not problem.constraints.empty else None
    grid.record = constraints is not None  # the constraints' samples, for (N) below
    history = HistoryRecorder(progress)
    last, accuracy, iteration = None, math.inf, 0
    before, retreats = None, 0  # the constraints at the last accepted iterate; halvings since
    # ‖e‖ at the last halving and its iteration; whether the constraints' rows come first (N')
    mark_e, mark_it, rows_first = math.inf, 0, False
    switch_after = halving_window(SWITCH_HALVINGS, options.gamma)
    blocked_after = min(halving_window(BLOCKED_HALVINGS, options.gamma), BLOCKED_ITERATIONS)
    while True:
        try:
            ev = grid.evaluate(lam, f"at iteration {iteration}")
            converged = ev.e_norm <= options.tol
            if grid.due(iteration, converged):  # keep every sweep accurate as λ moves
                accuracy = grid.accuracy(ev)
                if grid.refine(ev, accuracy, f"at iteration {iteration}", iteration=iteration):
                    continue  # evaluate this iterate again on the finer grid
                if not converged:
                    grid.coarsen(ev)
        except PlanStop as stop:
            status, detail = stop.status, stop.detail
            break
        if constraints is not None:
            values = evaluate_constraints(constraints, problem, ev.lam, ev.sweep.xs,
                                          ev.sweep.Zs, rows=True)
            if before is not None and retreats < MAX_RETREATS and deepened(before, values):
                lam = last.lam + 0.5 * (lam - last.lam)  # halve the step that went through
                history.step_norms[-1] *= 0.5
                retreats += 1
                continue
            before, retreats = values, 0
        last = ev
        history.record(ev, iteration)
        e_norm, e0 = ev.e_norm, history.first_error
        if e_norm > options.divergence * max(e0, options.tol):
            status, detail = Status.DIVERGED, (f"‖e‖ = {e_norm:.3g} at iteration {iteration} "
                                               f"exceeds {options.divergence:g} × the initial "
                                               f"{e0:.3g}")
            break
        if converged or iteration >= options.max_iter:
            status = Status.CONVERGED if converged else Status.MAX_ITER
            detail = (f"‖e‖ = {e_norm:.3g} {'<=' if converged else '>'} {options.tol:g} after "
                      f"{iteration} iterations")
            break
        if constraints is not None:
            if e_norm <= 0.5 * mark_e:
                mark_e, mark_it = e_norm, iteration
            elif rows_first and iteration - mark_it > blocked_after:
                status, detail = Status.BLOCKED, blocked_detail(e_norm, iteration - mark_it,
                                                                values)
                break
            elif not rows_first and iteration - mark_it > switch_after:
                rows_first, mark_e, mark_it = True, e_norm, iteration
        try:
            step = glji_step(ev.J, ev.sweep.W, ev.e, options.gamma, options.singular_tol)
        except SingularStepError as exc:
            status, detail = Status.SINGULAR, f"at iteration {iteration}: {exc}"
            break
        delta = step.delta  # (13): λ ← λ − γ W⁻¹ Jᵀ M⁻¹ e
        if rows_first:  # the rows short of their margin first, the task in their null space
            delta = prioritized_step(ev.J, ev.sweep.W, delta, values, options.gamma)  # (N')
        elif constraints is not None:  # the constraints in the null space of the task: (N)
            delta = delta + options.gamma * null_space_step(ev.J, ev.sweep.W, values)
        lam = lam + delta
        history.step(norm2(delta))
        grid.moved(history.step_norms[-1])
        iteration += 1
    if last is None:
        raise ValueError(f"the sweep at lambda0 is not finite ({detail}); check x0, lambda0 "
                         "and the system's functions")
    if not (status is Status.CONVERGED and grid.automatic):
        accuracy = math.inf  # measured at the last iterate by plan_result
    return plan_result(grid, history, last, status, detail, accuracy, options, method="euler",
                       started=started)

