"""The parametric GLJMPA, eq. (13): λ_{θ+1} = λ_θ − γ W⁻¹ Jᵀ M⁻¹ e_θ until ‖e‖ ≤ tol."""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable

import numpy as np

from .glji import SingularStepError, glji_step, sigma_min
from .options import PlanOptions
from .problem import PlanningProblem
from .result import STATUS_MESSAGE, History, PlanResult, Status, Trajectory
from .steps import choose_steps, richardson_error
from .sweep import SweepResult, run_sweep
from .tableau import Tableau, get_tableau
from .weights import LagrangianWeights, resolve_weights

#: How often the step count may be doubled when the accuracy check at convergence fails.
MAX_REFINEMENTS = 4

#: Called as progress(iteration, error_norm) after every evaluated iterate.
ProgressCallback = Callable[[int, float], None]


def _finite(sw: SweepResult) -> bool:
    return bool(np.all(np.isfinite(sw.x_T)) and np.all(np.isfinite(sw.Z_T))
                and np.all(np.isfinite(sw.W)) and math.isfinite(sw.length))


def sample_trajectory(problem: PlanningProblem, weights: LagrangianWeights, lam: np.ndarray,
                      steps: int, tableau: Tableau, samples: int) -> Trajectory:
    """The trajectory at λ on a uniform grid of ``samples`` points (t, x, u, y)."""
    stride = max(1, math.ceil(steps / (samples - 1)))
    sw = run_sweep(problem, weights, lam, steps=stride * (samples - 1), tableau=tableau,
                   sensitivities=False, record=True)
    x = sw.xs[::stride].copy()
    t = np.linspace(0.0, problem.T, samples)
    u = problem.basis.controls(lam, t, problem.system.m)
    y = np.array([problem.system.k(xi) for xi in x])
    return Trajectory(t=t, x=x, u=u, y=y)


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
        ``progress(iteration, error_norm)``, called after each evaluated iterate.

    Returns
    -------
    PlanResult
        Never contains NaN: a non-finite sweep stops with ``Status.DIVERGED`` and the result
        holds the last finite iterate.

    Raises
    ------
    ValueError
        Inadmissible or ill-fitting weights, a bad λ0, a sweep that is not finite at λ0, or an
        unreachable sweep accuracy.
    """
    started = time.perf_counter()
    options = options or PlanOptions()
    system = problem.system
    weights = resolve_weights(inverse, system.n, system.m)
    tableau = get_tableau(options.method)
    lam = problem.lambda0.copy() if lambda0 is None else np.array(lambda0, dtype=float)
    if lam.shape != (problem.s,) or not np.all(np.isfinite(lam)):
        raise ValueError(f"lambda0 must be a finite vector of shape ({problem.s},), got "
                         f"shape {lam.shape}")
    sweeps = 0
    if options.steps is None:
        steps, _, sweeps = choose_steps(problem, weights, lam, tableau, options.sweep_tol)
    else:
        steps = options.steps

    def accuracy_at(lam_: np.ndarray, sw_: SweepResult) -> float:
        nonlocal sweeps
        sweeps += 1
        fine = run_sweep(problem, weights, lam_, steps=2 * steps, tableau=tableau)
        estimate = richardson_error(sw_, fine, tableau.order)
        return estimate if math.isfinite(estimate) else math.inf

    errors: list[float] = []
    lengths: list[float] = []
    energies: list[float] = []
    sigmas: list[float] = []
    step_norms: list[float] = []
    last: tuple[np.ndarray, SweepResult, np.ndarray] | None = None  # last finite iterate
    refinements = 0
    iteration = 0
    accuracy = math.inf
    while True:
        sw = run_sweep(problem, weights, lam, steps=steps, tableau=tableau)
        sweeps += 1
        if not _finite(sw):
            status, detail = Status.DIVERGED, f"non-finite sweep at iteration {iteration}"
            break
        e = system.k(sw.x_T) - problem.y_d  # e = k(x(T)) − y_d
        J = system.C(sw.x_T) @ sw.Z_T  # J = C(T) Z(T), eq. (5)
        e_norm = float(np.linalg.norm(e))
        if not (math.isfinite(e_norm) and np.all(np.isfinite(J))):
            status, detail = Status.DIVERGED, f"non-finite output at iteration {iteration}"
            break
        last = (lam, sw, e)
        errors.append(e_norm)
        lengths.append(sw.length)
        energies.append(sw.energy)
        sigmas.append(sigma_min(J))
        if progress is not None:
            progress(iteration, e_norm)
        if e_norm > options.divergence * max(errors[0], options.tol):
            status = Status.DIVERGED
            detail = (f"‖e‖ = {e_norm:.3g} at iteration {iteration} exceeds "
                      f"{options.divergence:g} × the initial {errors[0]:.3g}")
            break
        if e_norm <= options.tol:
            accuracy = accuracy_at(lam, sw)
            if (options.steps is None and accuracy > 10 * options.sweep_tol
                    and refinements < MAX_REFINEMENTS):
                # The plan moved where N is too coarse: refine, re-evaluate this iterate.
                steps *= 2
                refinements += 1
                for log in (errors, lengths, energies, sigmas):
                    log.pop()
                continue
            status = Status.CONVERGED
            detail = f"‖e‖ = {e_norm:.3g} <= {options.tol:g} after {iteration} iterations"
            break
        if iteration >= options.max_iter:
            status = Status.MAX_ITER
            detail = f"‖e‖ = {e_norm:.3g} > {options.tol:g} after {iteration} iterations"
            break
        try:
            step = glji_step(J, sw.W, e, options.gamma, options.singular_tol)
        except SingularStepError as exc:
            status, detail = Status.SINGULAR, f"at iteration {iteration}: {exc}"
            break
        lam = lam + step.delta  # (13): λ ← λ − γ W⁻¹ Jᵀ M⁻¹ e
        step_norms.append(float(np.linalg.norm(step.delta)))
        iteration += 1

    if last is None:
        raise ValueError(f"the sweep at lambda0 is not finite ({detail}); check x0, lambda0 "
                         "and the system's functions")
    lam_final, sw_final, e_final = last
    iterations = len(errors) - 1
    if status is not Status.CONVERGED:
        accuracy = accuracy_at(lam_final, sw_final)
    if accuracy > options.tol:
        warnings.warn(f"{weights.name}: estimated sweep error {accuracy:.3g} at the final λ "
                      f"exceeds tol = {options.tol:g}; use more steps", RuntimeWarning,
                      stacklevel=2)
    trajectory = sample_trajectory(problem, weights, lam_final, steps, tableau, options.samples)
    sweeps += 1
    history = History(error_norm=np.array(errors), length=np.array(lengths),
                      energy=np.array(energies), sigma_min=np.array(sigmas),
                      step_norm=np.array(step_norms[:iterations]))
    return PlanResult(
        inverse=weights.name, status=status, message=f"{STATUS_MESSAGE[status]} ({detail})",
        lam=lam_final.copy(), error=e_final, iterations=iterations, sweeps=sweeps,
        length=sw_final.length, energy=sw_final.energy, history=history, trajectory=trajectory,
        steps=steps, integration_error=accuracy, method="euler", gamma=options.gamma,
        wall_time=time.perf_counter() - started)
