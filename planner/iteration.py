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
from .steps import N_MIN, choose_steps, refine_steps, richardson_error
from .sweep import SweepResult, run_sweep
from .tableau import Tableau, get_tableau
from .weights import LagrangianWeights, resolve_weights

#: The step count is re-verified whenever λ has moved by this fraction of (1 + ‖λ‖) since the
#: last check, every RECHECK_EVERY iterations, and at convergence; it is refined when the
#: estimated sweep error exceeds REFINE_FACTOR × sweep_tol, and halved when half suffices.
RECHECK_DISTANCE = 0.05
RECHECK_EVERY = 50
REFINE_FACTOR = 10.0

#: Called as progress(iteration, error_norm) after every evaluated iterate.
ProgressCallback = Callable[[int, float], None]


def _finite(sw: SweepResult) -> bool:
    return bool(np.all(np.isfinite(sw.x_T)) and np.all(np.isfinite(sw.Z_T))
                and np.all(np.isfinite(sw.W)) and math.isfinite(sw.length))


def sample_trajectory(problem: PlanningProblem, weights: LagrangianWeights, lam: np.ndarray,
                      steps: int, tableau: Tableau, samples: int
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
    lam = problem.initial_guess(lambda0)
    auto_steps = options.steps is None
    sweeps = 0
    if auto_steps:
        steps, _, sweeps = choose_steps(problem, weights, lam, tableau, options.sweep_tol,
                                        options.max_steps)
    else:
        steps = options.steps

    def accuracy_at(lam_: np.ndarray, sw_: SweepResult) -> float:
        """Step-doubling estimate of the sweep error at λ (one extra sweep with 2N steps)."""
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
    iteration = 0
    accuracy = math.inf
    checked_at, checked_iteration = lam.copy(), 0  # where the step count was last verified
    travelled = 0.0  # ‖Δλ‖ summed since then
    at_floor = False  # the sweep error reached its round-off floor above REFINE_FACTOR·tol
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
        converged = e_norm <= options.tol
        if auto_steps and (converged or iteration - checked_iteration >= RECHECK_EVERY
                           or travelled > RECHECK_DISTANCE * (1.0 + np.linalg.norm(checked_at))):
            # Keep every sweep accurate as λ moves: verify N, refine it when needed.
            accuracy = accuracy_at(lam, sw)
            checked_at, checked_iteration, travelled = lam.copy(), iteration, 0.0
            if accuracy > REFINE_FACTOR * options.sweep_tol and not at_floor:
                if 2 * steps > options.max_steps:
                    status = Status.INACCURATE
                    detail = (f"at iteration {iteration} (‖λ‖ = {np.linalg.norm(lam):.3g}) the "
                              f"sweep needs more than max_steps = {options.max_steps} steps "
                              f"(estimated error {accuracy:.3g} with {steps})")
                    break
                try:
                    steps, accuracy, used = refine_steps(problem, weights, lam, tableau,
                                                         options.sweep_tol, 2 * steps,
                                                         options.max_steps)
                except ValueError as exc:
                    status = Status.INACCURATE
                    detail = f"at iteration {iteration} (‖λ‖ = {np.linalg.norm(lam):.3g}): {exc}"
                    break
                sweeps += used
                # refine_steps stops (and warns) at the round-off floor: accept it from now on
                at_floor = accuracy > REFINE_FACTOR * options.sweep_tol
                continue  # re-evaluate this iterate with the finer grid
            if not converged and steps > N_MIN:
                # λ may have left a region that needed many steps: try half as many.
                coarse = run_sweep(problem, weights, lam, steps=steps // 2, tableau=tableau)
                sweeps += 1
                if richardson_error(coarse, sw, tableau.order) <= options.sweep_tol:
                    steps //= 2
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
        if converged:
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
        step_norm = float(np.linalg.norm(step.delta))
        step_norms.append(step_norm)
        travelled += step_norm
        iteration += 1

    if last is None:
        raise ValueError(f"the sweep at lambda0 is not finite ({detail}); check x0, lambda0 "
                         "and the system's functions")
    lam_final, sw_final, e_final = last
    iterations = len(errors) - 1
    if not (status is Status.CONVERGED and auto_steps):
        accuracy = accuracy_at(lam_final, sw_final)
    limit = REFINE_FACTOR * options.sweep_tol
    if accuracy > limit:
        what = (f"steps = {steps} (fixed)" if not auto_steps
                else f"the largest step count tried ({steps})")
        warnings.warn(f"{weights.name}: estimated sweep error {accuracy:.3g} at the final λ "
                      f"exceeds {limit:g} (10 × sweep_tol) with {what}"
                      + ("; the planning error is not trustworthy" if accuracy > options.tol
                         else "") + "; use more steps or steps=None", RuntimeWarning,
                      stacklevel=2)
    trajectory, fine = sample_trajectory(problem, weights, lam_final, steps, tableau,
                                         options.samples)
    sweeps += 1
    history = History(error_norm=np.array(errors), length=np.array(lengths),
                      energy=np.array(energies), sigma_min=np.array(sigmas),
                      step_norm=np.array(step_norms[:iterations]))
    return PlanResult(
        inverse=weights.name, status=status, message=f"{STATUS_MESSAGE[status]} ({detail})",
        lam=lam_final.copy(), error=e_final, iterations=iterations, sweeps=sweeps,
        length=fine.length, energy=fine.energy, history=history, trajectory=trajectory,
        steps=steps, integration_error=accuracy, method="euler", gamma=options.gamma,
        wall_time=time.perf_counter() - started)
