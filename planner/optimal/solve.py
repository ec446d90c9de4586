"""The optimizer's solve loop: every start minimised in turn, then grouped by branch."""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import BFGS, NonlinearConstraint, minimize

from ..constrained import fine_check
from ..objectives import lambda0_sweep, length_smoothing
from ..problem import PlanningProblem
from ..steps import (
    LENGTH_SLACK,
    SweepAccuracyError,
    SweepNotFiniteError,
    choose_steps,
    refine_steps,
    richardson_error,
)
from ..sweep import SweepResult
from ..tableau import get_tableau
from .branches import branch_optima, with_also
from .objective import NonFiniteSweepError, ObjectiveFunctions, gram_matrix
from .options import OBJECTIVES, OptimalOptions, check_count
from .result import START_MESSAGE, OptimalResult, StartOutcome, StartStatus
from .starts import given_starts, seeded_starts

#: The step count at an optimum is refined (and the optimisation resumed) at most this often.
MAX_REFINEMENTS = 3
#: The step count is accurate at an optimum when the estimate is ≤ this factor × sweep_tol.
ACCURACY_FACTOR = 10.0

#: Called as progress(done, total, outcome) after every finished start.
ProgressCallback = Callable[[int, int, StartOutcome], None]


def optimize(problem: PlanningProblem, objective: str = "length",
             options: OptimalOptions | None = None, *,
             starts: Mapping[str, np.ndarray] | Sequence[np.ndarray] = (),
             branch_starts: Mapping[str, np.ndarray] | None = None,
             random_starts: int = 0, seed: int = 0,
             branch_of: Callable[[np.ndarray], str] | None = None,
             aims: Mapping[str, str] | None = None,
             lower_bound: Callable[[str], float] | None = None,
             also: Sequence[str] = (),
             progress: ProgressCallback | None = None) -> OptimalResult:
    """Minimise ``objective`` over λ subject to k(x_λ(T)) = y_d, from many starts.

    Parameters
    ----------
    problem : PlanningProblem
    objective : {"length", "energy", "kinetic"}
        What to minimise (see the module docstring); "length" reports the true length.
    options : OptimalOptions, optional
    starts : mapping label → (s,) array, or sequence of (s,) arrays
        Starts besides the problem's λ0 (e.g. GLJMPA solutions); labelled by key, or
        ``"start <i>"``.
    branch_starts : mapping branch → (s,) array, optional
        Warm starts aimed at a branch; a branch none of whose starts converge is ``unreached``
        (where the start actually ends is still decided by ``branch_of``).
    random_starts : int
        Number of seeded random starts (distribution: module docstring).
    seed : int
        Seed of ``np.random.default_rng``.
    branch_of : callable ``(x_T (n,)) -> str``, optional
        Names the branch a trajectory ends in; None: one branch "all".
    aims : mapping label → branch, optional
        The branch each of ``starts`` aims at (a start of ``branch_starts`` aims at its key);
        every outcome records its ``aim`` beside the ``branch`` it ended in, and only the
        branch it ended in counts it.
    lower_bound : callable ``(branch) -> float``, optional
        A lower bound on the length in a branch; None: 0.
    also : sequence of objective names
        Other objectives minimised from the same starts; each branch then carries their best
        minimum there (``BranchOptimum.also``).
    progress : callable, optional
        ``progress(done, total, outcome)`` after every finished start.

    Returns
    -------
    OptimalResult
        ``branches`` best first; ``starts`` has every start, failed ones included.

    Raises
    ------
    ValueError
        Unknown objective; a start of the wrong shape or not finite; ``random_starts`` or
        ``seed`` not a non-negative integer; a problem whose sweep is not finite at λ0 (the
        message names the problem); bad options (from :class:`OptimalOptions`).
    """
    started = time.perf_counter()
    options = options or OptimalOptions()
    name = problem.name
    objectives = [objective, *also]
    for obj in objectives:
        if obj not in OBJECTIVES:
            raise ValueError(f"{name}: unknown objective {obj!r}; choose one of "
                             f"{', '.join(OBJECTIVES)}")
    check_count("random_starts", random_starts, 0)
    check_count("seed", seed, 0)
    given = given_starts(problem, starts, branch_starts)
    tableau = get_tableau(options.integrator)
    steps0, sw0, sweeps = _sweep_at_lambda0(problem, options, tableau)
    smoothing = (options.smoothing if options.smoothing is not None
                 else length_smoothing(problem, sw0.length))
    given += seeded_starts(problem, gram_matrix(problem), [lam for _, lam in given],
                           random_starts, seed, options.random_scale)
    aim_of = {f"branch {b}": str(b) for b in (branch_starts or {})}
    aim_of.update({str(label): str(b) for label, b in (aims or {}).items()})
    unknown = sorted(set(aim_of) - {label for label, _ in given})
    if unknown:
        raise ValueError(f"{name}: aims names no start {unknown[0]!r}")
    total = len(given) * len(objectives)
    done = 0
    outcomes: dict[str, list[StartOutcome]] = {}
    for obj in objectives:
        probe = ObjectiveFunctions(problem, obj, steps=steps0, tableau=tableau,
                                   smoothing=smoothing)
        value0, _ = probe.objective_of(problem.lambda0, sw0)
        scale = value0 if math.isfinite(value0) and value0 > 0 else 1.0
        outcomes[obj] = []
        for label, lam in given:
            outcome = _solve_start(problem, obj, label, lam, options, tableau, smoothing,
                                   scale, branch_of)
            outcome = dataclasses.replace(outcome, aim=aim_of.get(label))
            sweeps += outcome.sweeps
            outcomes[obj].append(outcome)
            done += 1
            if progress is not None:
                progress(done, total, outcome)

    branches = branch_optima(outcomes[objective], objective, options, lower_bound)
    if also:
        branches = [with_also(b, [(obj, outcomes[obj]) for obj in also]) for b in branches]
    reached = {b.branch for b in branches}
    wanted = list(dict.fromkeys(aim_of[label] for label, _ in given if label in aim_of))
    return OptimalResult(
        problem=name, objective=objective, optimizer=options.optimizer,
        smoothing=float(smoothing), branches=tuple(branches),
        unreached=tuple(b for b in wanted if b not in reached),
        starts=tuple(outcomes[objective]),
        also_starts=tuple(o for obj in also for o in outcomes[obj]), sweeps=sweeps,
        wall_time=time.perf_counter() - started)




def _sweep_at_lambda0(problem: PlanningProblem, options: OptimalOptions, tableau
                      ) -> tuple[int, SweepResult, int]:
    """(N, the sweep, sweeps used) at the problem's λ0, which sets the objective's scale and ε:
    a problem whose sweep fails there is an error (ValueError naming it)."""
    name = problem.name
    try:
        steps0, sw0, sweeps = lambda0_sweep(problem, tableau, steps=options.steps,
                                            sweep_tol=options.sweep_tol)
    except ValueError as exc:
        raise ValueError(f"problem {name!r}: {exc}") from None
    if not (math.isfinite(sw0.length) and np.all(np.isfinite(sw0.x_T))):
        raise ValueError(f"problem {name!r}: the sweep at lambda0 is not finite; check x0, "
                         "lambda0 and the system's functions")
    return steps0, sw0, sweeps


def _solve_start(problem, objective, label, lam, options, tableau, smoothing, scale,
                 branch_of) -> StartOutcome:
    """Optimise from one start; every failure becomes a status, never an exception."""
    sweeps = 0
    steps = options.steps or 0
    iterations = 0

    def outcome(status, detail, lam_, fns=None, fine=None, estimate=None, branch=None):
        values = dict(value=None, length=None, energy=None, kinetic=None,
                      constraint_violation=None, x_T=None)
        if fine is not None:
            values = _reported(problem, fns, lam_, fine)
        message = START_MESSAGE[status] + (f" ({detail})" if detail else "")
        return StartOutcome(label=label, objective=objective, status=status, message=message,
                            lam=np.array(lam_, dtype=float), branch=branch,
                            iterations=iterations, sweeps=sweeps, steps=steps,
                            integration_error=estimate, **values)

    try:
        if options.steps is None:
            steps, _, used = choose_steps(problem, None, lam, tableau, options.sweep_tol,
                                          options.max_steps)
            sweeps += used
    except SweepNotFiniteError as exc:
        return outcome(StartStatus.NON_FINITE, str(exc), lam)
    except SweepAccuracyError as exc:
        return outcome(StartStatus.INACCURATE, str(exc), lam)
    current = lam
    for refinement in range(MAX_REFINEMENTS + 1):
        fns = ObjectiveFunctions(problem, objective, steps=steps, tableau=tableau,
                                 smoothing=smoothing)
        steps = fns.steps  # at least the constraints' samples when there are any
        try:
            res = _minimize(fns, current, options, scale)
            iterations += int(res.get("nit", 0))
            current = np.array(res.x, dtype=float)
            coarse = fns.evaluate(current).sweep
            fine = fns.sweep(current, 2 * steps)
        except NonFiniteSweepError as exc:
            sweeps += fns.sweeps
            return outcome(StartStatus.NON_FINITE, str(exc), current)
        sweeps += fns.sweeps
        if not res.success:
            return outcome(StartStatus.NOT_CONVERGED, str(res.message), current, fns, fine)
        estimate = _accuracy(fns, current, coarse, fine)
        if estimate <= ACCURACY_FACTOR * options.sweep_tol:
            break
        if options.steps is not None or refinement == MAX_REFINEMENTS:
            return outcome(StartStatus.INACCURATE,
                           f"estimated sweep error {estimate:.3g} with N = {steps}", current,
                           fns, fine, estimate)
        if 2 * steps > options.max_steps:
            return outcome(StartStatus.INACCURATE,
                           f"estimated sweep error {estimate:.3g} with N = {steps}; more than "
                           f"max_steps = {options.max_steps} steps needed", current, fns, fine,
                           estimate)
        try:
            steps, _, used = refine_steps(problem, None, current, tableau, options.sweep_tol,
                                          2 * steps, options.max_steps)
            sweeps += used
        except (SweepNotFiniteError, SweepAccuracyError) as exc:
            return outcome(StartStatus.INACCURATE, str(exc), current, fns, fine, estimate)
    reported = _reported(problem, fns, current, fine)
    violation = reported["constraint_violation"]
    if violation > options.constraint_tol:
        return outcome(StartStatus.INFEASIBLE,
                       f"‖e‖ = {violation:.3g} > {options.constraint_tol:g}", current, fns,
                       fine, estimate)
    if fns.limits is not None:  # the constraints between the samples: the planner's check
        fine_values = fine_check(problem, current, options)
        if not fine_values.admissible():
            return outcome(StartStatus.INFEASIBLE, "the constraints on the fine grid: "
                           + "; ".join(fine_values.violations()), current, fns, fine,
                           estimate)
    branch = "all" if branch_of is None else str(branch_of(reported["x_T"].copy()))
    return outcome(StartStatus.CONVERGED, f"‖e‖ = {violation:.3g}, {iterations} iterations, "
                   f"N = {steps}", current, fns, fine, estimate, branch)


def _minimize(fns: ObjectiveFunctions, lam: np.ndarray, options: OptimalOptions,
              scale: float):
    """scipy.optimize.minimize of J/scale subject to e = 0 from λ."""
    def fun(x):
        return fns.value(x) / scale

    def jac(x):
        return fns.gradient(x) / scale

    limited = fns.limits is not None  # the problem's inequality constraints g(λ) ≥ 0
    if options.optimizer == "SLSQP":
        constraints = [{"type": "eq", "fun": fns.constraint, "jac": fns.jacobian}]
        if limited:
            constraints.append({"type": "ineq", "fun": fns.inequality,
                                "jac": fns.inequality_jacobian})
        return minimize(fun, lam, jac=jac, method="SLSQP", constraints=constraints,
                        options={"maxiter": options.max_iter, "ftol": options.ftol})
    constraints = [NonlinearConstraint(fns.constraint, 0.0, 0.0, jac=fns.jacobian,
                                       hess=BFGS())]
    if limited:
        constraints.append(NonlinearConstraint(fns.inequality, 0.0, np.inf,
                                               jac=fns.inequality_jacobian, hess=BFGS()))
    with warnings.catch_warnings():
        # BFGS of a linear constraint sees no curvature, which is harmless
        warnings.filterwarnings("ignore", message="delta_grad == 0.0", category=UserWarning)
        return minimize(fun, lam, jac=jac, hess=BFGS(), method="trust-constr",
                        constraints=constraints,
                        options={"maxiter": options.max_iter, "gtol": options.ftol,
                                 "xtol": 1e-14, "verbose": 0})


def _accuracy(fns: ObjectiveFunctions, lam: np.ndarray, coarse: SweepResult,
              fine: SweepResult) -> float:
    """Step-doubling error estimate of the N-step sweep at λ: end values and objective."""
    factor = 2.0**fns.tableau.order
    value_c, _ = fns.objective_of(lam, coarse)
    value_f, _ = fns.objective_of(lam, fine)
    objective_error = (abs(value_c - value_f) * factor / (factor - 1.0)
                       / (LENGTH_SLACK * max(1.0, abs(value_f))))
    return max(richardson_error(coarse, fine, fns.tableau.order), objective_error)


def _reported(problem: PlanningProblem, fns: ObjectiveFunctions, lam: np.ndarray,
              fine: SweepResult) -> dict:
    """Values at λ from the 2N-step sweep: the true length, E = λᵀ G λ, K, ‖e‖, x(T)."""
    energy = float(lam @ fns.gram @ lam)
    value = {"length": fine.length, "energy": energy, "kinetic": fine.kinetic}[fns.objective]
    violation = float(np.linalg.norm(problem.system.k(fine.x_T) - problem.y_d))
    return dict(value=float(value), length=float(fine.length), energy=energy,
                kinetic=float(fine.kinetic), constraint_violation=violation,
                x_T=fine.x_T.copy())


