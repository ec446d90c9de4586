"""Null-space descent: from GLJMPA's solution to a locally shortest (or least-energy) plan.

Once the iteration (13), or the flow's limit (12), has reached ‖e‖ ≤ tol, the objective F
(:mod:`gljmpa.planner.objectives`) is decreased on the solution set {λ : e(λ) = 0} by gradient
projection with restoration, starting in the metric W of the chosen inverse::

    d_k      = (I − J#_B J) B_k⁻¹ ∇F(λ_k)               projected gradient in the metric B_k,
                                                        B_0 = W (nullspace; the metric below)
    λ_trial  = λ_k − α_k d_k                            a step in the null space of J
    λ_{k+1}  = λ_trial restored: λ ← λ − J# e, the step (13) with γ = 1, until ‖e‖ ≤ tol
    accepted when  L_k(λ_{k+1}) ≤ L_k(λ_k) − c α_k ∇F(λ_k)ᵀ d_k,   else α_k ← α_k / 2

L_k(λ) = F(λ) − μ_kᵀ e(λ) is the Lagrangian with the multipliers μ_k = M⁻¹ J W⁻¹ ∇F of λ_k: on
points with ‖e‖ ≤ tol it differs from F by at most ‖μ_k‖ tol, and it does not see the first-order
change of F that moving within that tolerance makes, which near a minimum is larger than the
decrease being tested.

Why restoration, rather than adding η g to (13): the solution set is curved, so a tangent step
leaves it by O(α²); with γ = 0.02 the slow correction and the descent fight, the error grows past
the tolerance and F stalls. Restoring after every step keeps each accepted iterate feasible, so
the plans compared are all solutions; Newton's quadratic convergence makes a restoration cost one
or two sweeps, and its corrections −J# e are W-orthogonal to the null space, so they do not undo
the descent to first order. A second-order correction would save a sweep per step but needs the
curvature of e, which the sweep does not compute.

The metric: the first direction is the projected gradient g in the metric W of the chosen
inverse (the projector I − J# J of that inverse, W⁻¹ applied to the gradient). Plain steepest
descent in a fixed metric converges linearly, at a rate set by the conditioning of F on the
solution set; on the paper's problem it had not reached ‖g‖ ≤ 1e-6 after 500 steps. So the
metric then learns the curvature: B starts at W and takes Powell's damped BFGS update of the
Lagrangian's Hessian after every accepted step (the secant pair s = λ_{k+1} − λ_k,
y = ∇L(λ_{k+1}, μ) − ∇L(λ_k, μ)), and the direction is the projected gradient in the metric B,
(I − J#_B J) B⁻¹ ∇F. The trial step is α = η (``PlanOptions.eta``, default 1: the quasi-Newton
step), halved until the Armijo test holds. The optimality measure stays the one of W,
‖(I − J# J) W⁻¹ ∇F‖₂, whatever B has learnt.

The descent stops CONVERGED when ‖g‖₂ ≤ ``objective_tol`` at an iterate with ‖e‖ ≤ tol (a
first-order optimality test on the solution set), and STALLED when the line search finds no
decrease, the budget ``max_descent`` runs out, or a sweep at an accepted point fails. A trial
point whose sweep is not finite, or that cannot be restored, only shortens the step. Either way
the plan returned is the last accepted iterate, the best feasible one.
"""

from __future__ import annotations

import math

import numpy as np

from .evaluation import Evaluation
from .glji import SingularStepError, glji_step
from .grid import SweepGrid
from .history import HistoryRecorder, ProgressCallback
from .nullspace import ProjectedGradient, projected_gradient
from .objectives import (
    gram_matrix,
    lambda0_sweep,
    length_smoothing,
    objective_and_gradient,
    reported_value,
)
from .options import PlanOptions
from .outcome import plan_result
from .result import STATUS_MESSAGE, DescentInfo, PlanResult, PlanStop, Status
from .smallmath import norm2
from .tableau import get_tableau
from .weights import LagrangianWeights

#: Armijo's sufficient-decrease constant c.
ARMIJO = 1e-4
#: Halvings of a trial step before the descent counts as stalled.
MAX_BACKTRACKS = 40
#: Newton steps (γ = 1) a restoration may take.
MAX_CORRECTIONS = 8


class Penalty:
    """ρ V of a constrained descent: ``values(ev)`` gives the constraints at an iterate
    (:class:`~gljmpa.planner.constraints.ConstraintValues`, V and ∂V/∂λ); ``done(values)``
    ends the descent early, converged (the constraints met)."""

    def __init__(self, values, rho: float, done=None):
        self.values, self.rho, self.done = values, float(rho), done


class _Point:
    """An iterate with its objective and projected gradient (and its constraints' values)."""

    constraints = None

    def __init__(self, ev: Evaluation, value: float, gradient: np.ndarray,
                 projected: ProjectedGradient):
        self.ev, self.value, self.gradient, self.projected = ev, value, gradient, projected

    @property
    def lam(self) -> np.ndarray:
        return self.ev.lam


class _Descent:
    """The state of one descent: its sweeps, its objective and the counters."""

    def __init__(self, problem, options: PlanOptions, grid: SweepGrid, *,
                 penalty: Penalty | None = None):
        self.options, self.grid = options, grid
        self.objective = options.objective
        self.penalty = penalty
        self.gram = gram_matrix(problem)
        self.corrections = self.backtracks = 0

    def point(self, lam: np.ndarray, where: str) -> _Point:
        """The iterate λ: e, J, W from one sweep, F and ∇F from the same sweep, and g.
        :class:`PlanStop` when the sweep or F is not finite or J is singular there."""
        return self._at(self.grid.evaluate(lam, where), where)

    def _at(self, ev: Evaluation, where: str) -> _Point:
        if self.objective is not None:
            value, gradient = objective_and_gradient(self.objective, ev.lam, ev.sweep,
                                                     self.gram)
        else:
            value, gradient = 0.0, np.zeros(ev.lam.size)
        values = None
        if self.penalty is not None:  # F + ρ V, V the constraints' penalty (P)
            values = self.penalty.values(ev)
            value = value + self.penalty.rho * values.penalty
            gradient = gradient + self.penalty.rho * values.gradient
        if not (math.isfinite(value) and np.all(np.isfinite(gradient))):
            raise PlanStop(Status.DIVERGED, f"the {self.objective or 'penalty'} or its "
                           f"gradient is not finite {where}")
        try:
            projected = projected_gradient(ev.J, ev.sweep.W, gradient,
                                           self.options.singular_tol)
        except SingularStepError as exc:
            raise PlanStop(Status.SINGULAR, f"{where}: {exc}") from None
        point = _Point(ev, value, gradient, projected)
        point.constraints = values
        return point

    def restore(self, lam: np.ndarray) -> _Point | None:
        """Newton steps λ ← λ − J# e (13, γ = 1) from λ until ‖e‖ ≤ tol; None when that fails
        within MAX_CORRECTIONS steps (or a sweep on the way is not finite or singular)."""
        where = "at a descent trial"
        try:
            for _ in range(MAX_CORRECTIONS):
                ev = self.grid.evaluate(lam, where)
                if ev.e_norm <= self.options.tol:
                    return self._at(ev, where)
                step = glji_step(ev.J, ev.sweep.W, ev.e, 1.0, self.options.singular_tol)
                lam = lam + step.delta  # (13) with γ = 1: λ ← λ − J# e
                self.corrections += 1
            ev = self.grid.evaluate(lam, where)
            return self._at(ev, where) if ev.e_norm <= self.options.tol else None
        except (PlanStop, SingularStepError):
            return None

    def recheck(self, here: _Point, history: HistoryRecorder, iteration: int, where: str
                ) -> tuple[_Point, float, bool]:
        """The sweep error at ``here`` (one sweep with 2N steps), N refined if it is too large:
        (the iterate, evaluated again on the finer grid if N changed, the error estimate, inf
        when N changed, whether it did). :class:`PlanStop` when N may not grow."""
        accuracy = self.grid.accuracy(here.ev)
        if not self.grid.refine(here.ev, accuracy, where, iteration=iteration):
            return here, accuracy, False
        try:
            here = self.point(here.lam, "on the refined grid")
        except PlanStop:
            return here, math.inf, True
        history.projected[-1] = here.projected.norm
        return here, math.inf, True

    def line_search(self, here: _Point, B: np.ndarray) -> _Point | None:
        """The first trial step α = η, η/2, … along −d, d the projected gradient in the metric
        B, whose restored point decreases the Lagrangian enough (module docstring); None when
        none does (or d cannot be computed)."""
        try:
            d = projected_gradient(here.ev.J, B, here.gradient, self.options.singular_tol)
        except SingularStepError:
            return None
        mu = _multipliers(here)
        merit = here.value - float(mu @ here.ev.e)  # L_k(λ_k) = F(λ_k) − μ_kᵀ e(λ_k)
        alpha = float(self.options.eta)
        for _ in range(MAX_BACKTRACKS):
            trial = self.restore(here.lam - alpha * d.g)
            if trial is not None:
                value = trial.value - float(mu @ trial.ev.e)
                if value <= merit - ARMIJO * alpha * d.decrease:
                    return trial
            self.backtracks += 1
            alpha *= 0.5
        return None


def _multipliers(point: _Point) -> np.ndarray:
    """μ with Jᵀ μ = ∇F − W g (the multipliers the metric W picks), by least squares."""
    return np.linalg.lstsq(point.ev.J.T, point.gradient - point.projected.lagrangian,
                           rcond=None)[0]


def _bfgs(B: np.ndarray, old: _Point, new: _Point) -> np.ndarray:
    """Powell's damped BFGS update of the Lagrangian's Hessian B by the step s = λ_new − λ_old
    and y = ∇L(λ_new, μ) − ∇L(λ_old, μ), μ the new point's multipliers: B stays positive
    definite (Nocedal & Wright, Procedure 18.2)."""
    mu = _multipliers(new)
    s = new.lam - old.lam
    y = (new.gradient - new.ev.J.T @ mu) - (old.gradient - old.ev.J.T @ mu)
    Bs = B @ s
    sBs = float(s @ Bs)
    sy = float(s @ y)
    if not sBs > 0.0:
        return B
    theta = 1.0 if sy >= 0.2 * sBs else 0.8 * sBs / (sBs - sy)
    r = theta * y + (1.0 - theta) * Bs
    B = B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / float(s @ r)
    return 0.5 * (B + B.T)


def with_descent(problem, weights: LagrangianWeights, plain: PlanResult, options: PlanOptions,
                 *, progress: ProgressCallback | None, started: float) -> PlanResult:
    """``plain`` itself without an objective or when it did not converge; else
    :func:`descend` from it."""
    if options.objective is None or not plain.converged:
        return plain
    return descend(problem, weights, plain, options, progress=progress, started=started)


def descend(problem, weights: LagrangianWeights, plain: PlanResult, options: PlanOptions, *,
            progress: ProgressCallback | None, started: float,
            history: HistoryRecorder | None = None) -> PlanResult:
    """Minimise ``options.objective`` on the solution set from the converged ``plain`` plan
    (module docstring); returns the plan with its objective, projected gradient and
    :class:`DescentInfo`, the history going on from ``plain``'s (or ``history``)."""
    return _descend(problem, weights, plain, options, progress=progress, started=started,
                    penalty=None, steps=None, history=history)[0]


def descend_penalized(problem, weights: LagrangianWeights, plain: PlanResult,
                      options: PlanOptions, penalty: Penalty, *,
                      progress: ProgressCallback | None, started: float, steps: int):
    """:func:`descend` of ``options.objective`` (None: nothing but the penalty) plus ρ V of
    ``penalty``; the sweeps record their samples, with at least ``steps`` steps, and
    ``penalty.done`` may end the descent. Returns (the plan, the constraints' values there)."""
    return _descend(problem, weights, plain, options, progress=progress, started=started,
                    penalty=penalty, steps=steps, history=None)


def _descend(problem, weights, plain, options, *, progress, started, penalty, steps,
             history):
    """The descent of :func:`descend` and :func:`descend_penalized`: (plan, the last
    constraints' values, None without a penalty)."""
    objective = options.objective
    if objective == "length":
        smoothing = (options.smoothing if options.smoothing is not None else
                     _default_smoothing(problem, options))
    else:
        smoothing = 0.0
    grid = SweepGrid(problem, weights, options, plain.lam, steps=max(plain.steps, steps or 0),
                     smoothing=smoothing)
    grid.record = penalty is not None
    grid.sweeps = plain.sweeps
    history = history or HistoryRecorder.continuing(plain.history, progress)
    descent = _Descent(problem, options, grid, penalty=penalty)
    first_sweep = grid.sweeps
    what = objective or "constraints' penalty"
    try:
        here = descent.point(plain.lam, "at the plain solution")
    except PlanStop as stop:
        raise ValueError(f"the {what} cannot be computed at the plain solution: "
                         f"{stop.detail}") from None
    history.projected = [here.projected.norm]  # the plain solution, the descent's first iterate
    start_value = (reported_value(objective, here.lam, here.ev.sweep, descent.gram)
                   if objective else here.value)
    start_g = here.projected.norm
    B = here.ev.sweep.W.copy()  # the metric of the inverse, then its curvature-updated form
    accuracy, iterations = math.inf, 0
    while True:
        g_norm = here.projected.norm
        if penalty is not None and penalty.done is not None and penalty.done(here.constraints):
            status = Status.CONVERGED
            detail = f"the constraints are met after {iterations} descent steps"
            break
        if g_norm <= options.objective_tol:
            if grid.automatic and not grid.at_floor:  # the end must be on an accurate grid
                try:
                    here, accuracy, refined = descent.recheck(here, history, iterations,
                                                              "at the descent's end")
                except PlanStop as stop:
                    status, detail = Status.STALLED, stop.detail
                    break
                if refined:
                    continue
            status = Status.CONVERGED
            detail = (f"‖g‖ = {g_norm:.3g} <= {options.objective_tol:g} after {iterations} "
                      "descent steps")
            break
        if iterations >= options.max_descent:
            status, detail = Status.STALLED, (f"‖g‖ = {g_norm:.3g} > {options.objective_tol:g} "
                                              f"after max_descent = {options.max_descent} "
                                              "descent steps")
            break
        new = descent.line_search(here, B)
        if new is None:
            status, detail = Status.STALLED, (f"no decrease of the {what} along the "
                                              f"projected gradient (‖g‖ = {g_norm:.3g}) after "
                                              f"{MAX_BACKTRACKS} halvings of the step")
            break
        step = norm2(new.lam - here.lam)
        B = _bfgs(B, here, new)
        here = new
        iterations += 1
        history.step(step)
        history.record(here.ev, len(history.errors), projected_gradient=here.projected.norm)
        grid.moved(step)
        if grid.due(iterations, False):
            try:
                here, accuracy, _ = descent.recheck(here, history, iterations,
                                                    f"at descent step {iterations}")
            except PlanStop as stop:
                status, detail = Status.STALLED, stop.detail
                break
    descent.last = here
    info = DescentInfo(objective=objective or "penalty", smoothing=float(smoothing),
                       status=status,
                       detail=detail, iterations=iterations, corrections=descent.corrections,
                       backtracks=descent.backtracks, sweeps=grid.sweeps - first_sweep,
                       start_value=start_value,
                       start_projected_gradient=float(start_g))
    message_detail = f"{_plain_detail(plain)}; descent: {detail}"
    result = plan_result(grid, history, here.ev, status, message_detail, accuracy, options,
                         method=plain.method, started=started, flow=plain.flow, descent=info,
                         projected=here.projected.norm)
    return result, here.constraints


def _default_smoothing(problem, options: PlanOptions) -> float:
    """ε from the length of the problem's λ0 as the optimizer takes it (:func:`lambda0_sweep`),
    so that it does not depend on the inverse."""
    _, sw, _ = lambda0_sweep(problem, get_tableau(options.integrator), steps=options.steps,
                             sweep_tol=options.sweep_tol, max_steps=options.max_steps)
    return length_smoothing(problem, sw.length)


def _plain_detail(plain: PlanResult) -> str:
    """The detail of the converged plain plan's message (:func:`plan_result` writes
    ``"<status message> (<detail>)"``)."""
    return (plain.message.removeprefix(f"{STATUS_MESSAGE[plain.status]} (")
            .removesuffix(")"))
