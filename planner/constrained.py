"""GLJMPA with inequality constraints: the main task first, the constraints in its null space.

The choice (docs/conventions.md §16) is Ratajczak & Tchoń's prioritarian scheme: the output task
e(λ) = 0 has priority, and the constraints are a second task solved in its null space. Once the
iteration (13) (or the flow's limit) has reached ‖e‖ ≤ tol:

1. **Meet the constraints.** If some sample's margin is below its δ, the penalty V of (P)
   (:mod:`gljmpa.planner.constraints`) is descended on the solution set by the null-space
   descent (:mod:`gljmpa.planner.descent`: d = (I − J# J) B⁻¹ ∇V, restored to ‖e‖ ≤ tol after
   every step), until every margin is ≥ δ. A descent that stalls with V > 0 has found no
   admissible plan on the part of the solution set it can reach: the plan is
   ``infeasible``, and the verdict names the row furthest from its limit.
2. **With an objective** F (``options.objective``), F + ρ V is descended from there; ρ starts
   at |F| / δ² (a margin δ short costs as much as F) and grows tenfold until the minimum keeps
   every margin ≥ δ (at most :data:`PENALTY_ROUNDS` rounds; else the admissible plan of step 1
   is kept, ``stalled``).
3. **Check on a fine grid.** The plan's states at :data:`~gljmpa.planner.constraints.CHECK_SAMPLES`
   + 1 instants must keep every margin ≥ 0; if not, the samples of steps 1 and 2 are doubled
   and both are run again from the plan. A replan's problem (a
   :class:`~gljmpa.planner.basis.TailBasis`, the plan's tail over [start, T]) is checked at the
   whole horizon's spacing, T / CHECK_SAMPLES, not CHECK_SAMPLES instants on its shorter tail
   (:func:`check_steps`).

The constraints' samples are the states at the steps of the sweep, with at least
:data:`~gljmpa.planner.constraints.MIN_SAMPLES` steps on [0, T]. The figures (``constraints`` of
the result) are those of the fine grid. Without constraints (``problem.constraints`` None) the
plan is that of :func:`~gljmpa.planner.descent.with_descent`, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .basis import TailBasis
from .constraints import (
    CHECK_SAMPLES,
    KIND_NAMES,
    MIN_SAMPLES,
    ConstraintValues,
    evaluate_constraints,
    shortfall,
)
from .descent import Penalty, descend_penalized, with_descent
from .history import ProgressCallback
from .options import PlanOptions
from .result import STATUS_MESSAGE, PlanResult, Status
from .sweep import run_sweep
from .tableau import get_tableau
from .weights import LagrangianWeights

#: Rounds of F + ρ V, ρ tenfold each, before the objective gives way to the constraints.
PENALTY_ROUNDS = 4
#: Doublings of the constraints' samples when the fine grid finds a violation between them.
REFINEMENTS = 3


#: Levenberg damping of the in-iteration constraint step, relative to ‖A‖² (below).
DAMPING = 1e-3


def null_space_step(J: np.ndarray, W: np.ndarray, values: ConstraintValues) -> np.ndarray:
    """The constraints' step within the iteration (13), in the null space of the main task
    (taken with the iteration's γ, as (13)'s own: λ ← λ − γ J# e + γ δ):

        δ = argmin ‖r + R δ‖² + μ ‖δ‖²_W  subject to  J δ = 0                            (N)

    r, R = ∂r/∂λ the residuals of V (:func:`evaluate_constraints` with ``rows``). With
    W = L Lᵀ and J L⁻ᵀ = U Σ Vᵀ, the null space is δ = L⁻ᵀ N z (N the right singular vectors
    past rank r), A = R L⁻ᵀ N, z = −(Aᵀ A + μ I)⁻¹ Aᵀ r, μ = DAMPING · ‖A‖²₂. Zero when no
    row is short of its margin."""
    r, R = values.residual, values.residual_jacobian
    s = J.shape[1]
    if r is None or r.size == 0:
        return np.zeros(s)
    L = np.linalg.cholesky(W)
    Linv_T = np.linalg.inv(L).T  # L⁻ᵀ
    _, _, Vt = np.linalg.svd(J @ Linv_T)
    N = Vt[J.shape[0]:].T  # orthonormal basis of the null space of J L⁻ᵀ
    A = R @ Linv_T @ N
    if not A.size:
        return np.zeros(s)
    mu = DAMPING * float(np.linalg.norm(A, 2)) ** 2
    z = -np.linalg.solve(A.T @ A + mu * np.eye(A.shape[1]), A.T @ r)
    return Linv_T @ (N @ z)


#: Singular values of R̃ below this × the largest do not freeze a direction of the task.
RANK_TOL = 1e-3


def prioritized_step(J: np.ndarray, W: np.ndarray, main: np.ndarray, values: ConstraintValues,
                     gamma: float) -> np.ndarray:
    """One step of (13) with the rows short of their margin first and the task in their null
    space, once the task-first steps (N) stall (:data:`SWITCH_HALVINGS`; docs/conventions.md
    §16):

        ξ_c = −γ R̃ᵀ (R̃ R̃ᵀ + μ I)⁻¹ r                                                   (N')
        ξ = ξ_c + N z,  z = Aᵀ (A Aᵀ + μ' I)⁻¹ (J Δλ − J̃ ξ_c),  A = J̃ N,  step = L⁻ᵀ ξ

    with W = L Lᵀ, J̃ = J L⁻ᵀ, R̃ = R L⁻ᵀ (r, R = ∂r/∂λ the residuals of V,
    :func:`evaluate_constraints` with ``rows``), N the right singular vectors of R̃ past its
    rank (singular values ≤ RANK_TOL × the largest), μ = DAMPING ‖R̃‖²₂, μ' = DAMPING ‖J̃‖²₂,
    and Δλ = ``main`` the step of (13) (J Δλ = −γ e). The rows short of their margin are
    restored by the factor 1 − γ, and the task reaches J Δλ = −γ e where their null space
    allows. Without such rows the step is ``main`` itself."""
    r, R = values.residual, values.residual_jacobian
    if r is None or r.size == 0:
        return main
    L = np.linalg.cholesky(W)
    Linv_T = np.linalg.inv(L).T  # L⁻ᵀ
    Jt, Rt = J @ Linv_T, R @ Linv_T
    _, sv, Vt = np.linalg.svd(Rt)
    mu = DAMPING * float(sv[0]) ** 2
    xi = -gamma * Rt.T @ np.linalg.solve(Rt @ Rt.T + mu * np.eye(r.size), r)
    N = Vt[int(np.sum(sv > RANK_TOL * sv[0])):].T  # orthonormal basis of R̃'s null space
    if N.shape[1]:
        A = Jt @ N
        nu = DAMPING * float(np.linalg.norm(Jt, 2)) ** 2
        xi = xi + N @ (A.T @ np.linalg.solve(A @ A.T + nu * np.eye(A.shape[0]),
                                             J @ main - Jt @ xi))
    return Linv_T @ xi


#: The task-first steps (N) give way to the constraints-first steps (N') when ‖e‖ has not
#: halved in this many halving times of (13), ln 2 / γ iterations each.
SWITCH_HALVINGS = 10
#: The constraints-first iteration is ``blocked`` when ‖e‖ has not halved in this many, or in
#: BLOCKED_ITERATIONS iterations if fewer (a small γ's halving time is long).
BLOCKED_HALVINGS = 1000
BLOCKED_ITERATIONS = 2000


def halving_window(halvings: int, gamma: float) -> int:
    """Iterations of ``halvings`` halving times of (13), ln 2 / γ each (‖e‖ falls by about
    the factor 1 − γ per iteration)."""
    return math.ceil(halvings * math.log(2.0) / gamma)


#: Halvings of one step of (13) when it carries the plan deeper past a limit (below).
MAX_RETREATS = 8


def deepened(before: ConstraintValues, after: ConstraintValues) -> bool:
    """Whether a step took some kind's smallest margin more than 2δ below both its value
    before and zero: a step of (13) that carries two geoms through each other (or a joint past
    its limit) in one go, which the null-space step (N), acting only where margins are small,
    cannot undo; the iteration then halves that step (at most MAX_RETREATS times)."""
    c = before.constraints
    lowest = {kind: float(values.min()) for kind, values, _ in after.kinds()}
    for kind, values, _ in before.kinds():
        if lowest[kind] < min(float(values.min()), 0.0) - 2.0 * c.safety(kind):
            return True
    return False


def check_steps(problem) -> int:
    """Steps of the fine check (module docstring, step 3): CHECK_SAMPLES on the whole horizon
    [0, T]; on a tail [start, T] (a replan's) the whole horizon's spacing, with at least
    MIN_SAMPLES steps."""
    basis = problem.basis
    if isinstance(basis, TailBasis):
        return max(MIN_SAMPLES, math.ceil(CHECK_SAMPLES * basis.T / basis.basis.T - 1e-9))
    return CHECK_SAMPLES


def fine_check(problem, lam: np.ndarray, options: PlanOptions, steps: int | None = None
               ) -> ConstraintValues:
    """The constraints at ``steps`` + 1 instants of the plan λ (no gradients; default
    :func:`check_steps`)."""
    steps = check_steps(problem) if steps is None else steps
    sw = run_sweep(problem, None, lam, steps=steps,
                   tableau=get_tableau(options.integrator), sensitivities=False, record=True)
    return evaluate_constraints(problem.constraints, problem, lam, sw.xs, None)


def report(values: ConstraintValues, *, status: str, detail: str) -> dict:
    """The ``constraints`` entry of a result: the fine grid's figures and what became of the
    constrained descent."""
    c = values.constraints
    return {**values.summary(), "clearance": c.clearance if c.distance else None,
            "admissible": values.admissible(), "violations": values.violations(),
            "instants": int(values.t.size), "status": status, "detail": detail,
            **(c.source or {})}  # the mode and the limits it was planned with


def with_constraints(problem, weights: LagrangianWeights, plain: PlanResult,
                     options: PlanOptions, *, progress: ProgressCallback | None,
                     started: float) -> PlanResult:
    """``plain`` carried on to meet ``problem.constraints`` (module docstring), then its
    objective; without constraints, :func:`with_descent`."""
    c = problem.constraints
    if c is None or c.empty:
        return with_descent(problem, weights, plain, options, progress=progress,
                            started=started)
    if not plain.converged:
        values = fine_check(problem, plain.lam, options)
        return dataclasses.replace(plain, constraints=report(
            values, status="not_planned", detail="the plan did not converge"))

    def values_at(ev) -> ConstraintValues:
        return evaluate_constraints(c, problem, ev.lam, ev.sweep.xs, ev.sweep.Zs)

    steps, fine_steps = max(plain.steps, MIN_SAMPLES), check_steps(problem)
    result, detail = plain, "the plain plan meets them"
    for _ in range(REFINEMENTS + 1):
        result, values, detail, ok = _meet(problem, weights, result, options, values_at,
                                           steps, progress, started, detail)
        if not ok:
            return result
        fine = fine_check(problem, result.lam, options, fine_steps)
        if fine.admissible() or steps >= fine_steps:
            break
        steps *= 2  # a violation between the samples: sample twice as finely
        detail = f"refined to {steps} samples"
    if not fine.admissible():
        return _verdict(result, fine, Status.INFEASIBLE, detail + "; the fine grid finds a "
                        "violation between the samples")
    return dataclasses.replace(result, constraints=report(fine, status="met", detail=detail))


def _meet(problem, weights, result, options, values_at, steps, progress, started, detail):
    """Steps 1 and 2 of the module docstring from ``result``: (result, its values, detail,
    whether to go on)."""
    feasibility = dataclasses.replace(options, objective=None)
    first = fine_check(problem, result.lam, options, steps)
    if not first.tight():
        found, values = descend_penalized(problem, weights, result, feasibility,
                                          Penalty(values_at, 1.0, done=ConstraintValues.tight),
                                          progress=progress, started=started, steps=steps)
        if not values.tight():
            fine = fine_check(problem, found.lam, options)
            return _verdict(found, fine, Status.INFEASIBLE, _cannot(values)), values, "", False
        result = found  # converged: the descent ends as soon as the margins are met
        detail = (f"met by the descent of their penalty in {found.descent.iterations} steps "
                  f"({found.descent.sweeps} sweeps)")
    else:
        values = first
    if options.objective is None:
        return result, values, detail, True
    objective = problem_objective_value(result)
    rho = max(abs(objective), 1e-12) / min(_deltas(problem.constraints)) ** 2
    for round_ in range(PENALTY_ROUNDS):
        candidate, cvalues = descend_penalized(problem, weights, result, options,
                                               Penalty(values_at, rho), progress=progress,
                                               started=started, steps=steps)
        if cvalues.tight() and candidate.descent is not None:
            return candidate, cvalues, detail + f"; the {options.objective} with the penalty " \
                f"(ρ = {rho:.3g}, round {round_ + 1})", True
        rho *= 10.0
    stalled = dataclasses.replace(result, status=Status.STALLED,
                                  message=f"{STATUS_MESSAGE[Status.STALLED]} (the "
                                          f"{options.objective} could not be decreased while "
                                          f"keeping the constraints' margins in "
                                          f"{PENALTY_ROUNDS} rounds of the penalty)")
    return stalled, values, detail, True


def problem_objective_value(result: PlanResult) -> float:
    """The objective's scale for ρ: its value where known, else the plan's length."""
    return result.objective_value if result.objective_value is not None else result.length


def _deltas(c) -> list[float]:
    """δ/ν of each kind the constraints have."""
    out = []
    if len(c.state_index):
        out.append(c.safety("state"))
    if len(c.input_index):
        out.append(c.safety("input"))
    if c.distance is not None:
        out.append(c.safety("distance") / c.distance_unit)
    if c.torque is not None:
        out.append(c.safety("torque"))
    return out


def _worst_row(values: ConstraintValues, limit: str) -> tuple[str, str]:
    """("the <kind> <row>", "<its shortfall against ``limit``> at t = … s") of the row furthest
    below its margin, for a verdict."""
    kind, name, margin, t = values.worst()
    return (f"the {KIND_NAMES[kind]} {name}",
            f"{shortfall(kind, margin, values.constraints, limit)} at t = {t:.4g} s")


def _cannot(values: ConstraintValues) -> str:
    """The verdict of a stalled descent: the row furthest below its margin."""
    row, where = _worst_row(values, "it")
    return f"{row} cannot be met: {where}"


def blocked_detail(e_norm: float, iterations: int, values: ConstraintValues) -> str:
    """The detail of a constraints-first iteration whose ‖e‖ no longer falls (``blocked``)."""
    said = ""
    if values.worst() is not None:
        row, where = _worst_row(values, "the limit")
        said = f"; {row} holds it back ({where})"
    return (f"‖e‖ = {e_norm:.3g} has not halved in {iterations} iterations with the "
            f"constraints first{said}: no admissible plan was reached from this start")


def _verdict(result: PlanResult, fine: ConstraintValues, status: Status, detail: str
             ) -> PlanResult:
    return dataclasses.replace(result, status=status,
                               message=f"{STATUS_MESSAGE[status]} ({detail})",
                               constraints=report(fine, status=status.value, detail=detail))
