"""Shrinking-horizon replanning: GLJMPA from a measured state over what is left of [0, T].

At time t the controller measures the state x_m and the momentum, and plans again over [t, T]
for the same target y_d. The new problem's basis is the plan's basis on its tail
(:class:`~gljmpa.planner.basis.TailBasis`): P(τ) = P_full(t + τ), so the current plan's λ is
the same control signal from t on and is the warm start. Its error from x_m is small (the
plant has drifted from the plan since the last replan), so the iteration (13) runs with γ = 1,
Newton's step: (13) reduces e by the factor (1 − γ) per step to first order, and with the error
this small the second-order terms are far below the tolerance after one or two steps; a few
iterations are allowed (``iterations``). A replan that does not converge so (a large
correction: the first one with a model learnt from the motion, or a big disturbance) is run
again from the same warm start with the damped iteration, γ = ``fallback_gamma`` (0.3), for
up to ``fallback_iterations``, and the better of the two is kept. The reduced model a replan
uses is the caller's: the nominal one, or one learnt from the motion
(:mod:`gljmpa.validation.identification`).

A replan plans with the problem's constraints (the robot's joint, rate and torque limits and
clearance, :mod:`gljmpa.planner.constrained`), checked on its tail at the whole plan's spacing
(:func:`~gljmpa.planner.constrained.check_steps`). It is **accepted** when it converged (‖e‖ ≤ tol,
and with constraints every one met), or when it did not but left a smaller error than the
current plan has from x_m with every constraint met (status ``improved``). Otherwise
(singular, diverged, no better, ``infeasible``) the controller keeps the current plan and the
replan is recorded with its status; so is a replan whose sweep the planner itself doubted (a
warning that its estimated error exceeds its target: status ``inaccurate``). The executor
(:mod:`gljmpa.validation.execution`) also rejects a replan whose feedforward needs more than
the plant's torque limit (status ``over the torque limit``), one whose rates its motors would
take too long to reach (``switch too slow``, :mod:`gljmpa.validation.torque_budget`) and one
that would be applied after T (``too late``).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from gljmpa.planner import PlanningProblem, PlanOptions, plan
from gljmpa.planner.basis import TailBasis

#: What a replan's status says when its replan on the learnt model failed and the nominal
#: model's was made instead (gljmpa.validation.execution).
LEARNT_FAILED = "(nominal; learnt:"


@dataclass(frozen=True)
class Replan:
    """One replanning at time ``t``: what it found and what it cost."""

    t: float
    status: str  # the planner's status, "improved", or "failed: <error>"
    accepted: bool
    iterations: int
    sweeps: int
    seconds: float  # wall time of the planning
    error_before: float  # ‖e‖ of the current plan from the measured state
    error_after: float  # ‖e‖ of the new plan (nan when it failed)
    momentum: tuple  # the momentum it assumed (measured)
    step: float  # ‖λ_new − λ_current‖ (0 when not accepted)
    peak_feedforward: float | None = None  # max |τ_ff| of the new plan over [t, T] [N m]
    switch_step: float = 0.0  # max |Δτ| an immediate switch to it would command [N m]
    learnt: bool = False  # planned with the momentum law learnt from the motion
    latency: float = 0.0  # [s] after which it was applied (gljmpa.validation.execution)
    applied_t: float | None = None  # when its plan took over (None: not applied)
    switch_time: float = 0.0  # [s] the motors need to reach its rates (torque_budget)

    def to_dict(self) -> dict:
        """JSON-ready (a value that is not finite, e.g. the error of a failed replan, is
        None)."""
        def number(v):
            return float(v) if v is not None and math.isfinite(v) else None

        return {"t": self.t, "status": self.status, "accepted": self.accepted,
                "iterations": self.iterations, "sweeps": self.sweeps, "seconds": self.seconds,
                "error_before": number(self.error_before), "error_after": number(self.error_after),
                "momentum": [number(v) for v in self.momentum], "step": number(self.step),
                "peak_feedforward": number(self.peak_feedforward),
                "switch_step": number(self.switch_step), "learnt": self.learnt,
                "latency": number(self.latency), "applied_t": number(self.applied_t),
                "switch_time": number(self.switch_time)}


def tail_problem(system, problem: PlanningProblem, t: float, x: np.ndarray,
                 lam: np.ndarray) -> PlanningProblem:
    """``problem`` (its basis the whole horizon's) from state ``x`` at time ``t`` over [t, T],
    for the reduced model ``system``, warm-started from ``lam`` on the basis's tail (the same
    controls, exactly), with ``problem``'s constraints."""
    if t == 0.0:
        basis = problem.basis
    else:
        full, start = ((problem.basis.basis, problem.basis.start)
                       if isinstance(problem.basis, TailBasis) else (problem.basis, 0.0))
        basis = TailBasis(basis=full, start=start + float(t))
    return PlanningProblem(system=system, x0=x, y_d=problem.y_d, basis=basis,
                           lambda0=lam, name=f"{problem.name} from t = {t:g} s",
                           max_coefficients=problem.max_coefficients,
                           constraints=problem.constraints)


def warm_up(system, problem: PlanningProblem, lam: np.ndarray, inverse: str) -> None:
    """Compile what replans on ``system`` need (a planar robot's learnt models run on kernels
    of their own: :meth:`~gljmpa.models.MJCFRobot.system_with`), so that no replan's time
    includes a compile: one sweep of ``problem`` on it."""
    plan(tail_problem(system, problem, 0.0, problem.x0, lam), inverse, PlanOptions(max_iter=0))


def replan(system, problem: PlanningProblem, start: float, t: float, x: np.ndarray, momentum,
           lam: np.ndarray, inverse: str, *, gamma: float = 1.0, tol: float = 1e-6,
           iterations: int = 5, fallback_gamma: float = 0.3,
           fallback_iterations: int = 100) -> tuple[Replan, PlanningProblem | None, np.ndarray]:
    """Plan again from the measured ``x`` at time ``t`` with the reduced model ``system`` (the
    nominal one, or one learnt from the motion, which assumes ``momentum``): the plan
    in charge is ``problem`` (made at time ``start``) with ``lam``. Returns (record, the new
    problem (on [t, T]) or None when the current plan stays, λ to follow)."""
    started = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _replan(system, problem, start, t, x, momentum, lam, inverse, gamma, tol,
                      iterations, fallback_gamma, fallback_iterations, started)
    doubts = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    record, tail, new = out
    if doubts and record.accepted:  # the planner doubted its own sweep: keep the current plan
        record = dataclasses.replace(record, status="inaccurate", accepted=False, step=0.0)
        return record, None, lam
    return record, tail, new


def _replan(system, problem, start, t, x, momentum, lam, inverse, gamma, tol, iterations,
            fallback_gamma, fallback_iterations, started):
    try:
        tail = tail_problem(system, problem, t - start, x, lam)
        result = plan(tail, inverse, PlanOptions(gamma=gamma, tol=tol, max_iter=iterations))
        iterations_done, sweeps_done = result.iterations, result.sweeps
        if not result.converged and fallback_gamma < gamma:
            # a large correction (a model just learnt, a big disturbance): damped steps
            again = plan(tail, inverse, PlanOptions(gamma=fallback_gamma, tol=tol,
                                                    max_iter=fallback_iterations))
            iterations_done += again.iterations
            sweeps_done += again.sweeps
            if again.converged or again.error_norm < result.error_norm:
                result = again
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
        seconds = time.perf_counter() - started
        return Replan(t=t, status=f"failed: {' '.join(str(exc).split())}", accepted=False,
                      iterations=0, sweeps=0, seconds=seconds, error_before=float("nan"),
                      error_after=float("nan"), momentum=tuple(np.atleast_1d(momentum)),
                      step=0.0), None, lam
    seconds = time.perf_counter() - started
    before = float(result.history.error_norm[0])
    after = float(result.error_norm)
    status = result.status.value
    accepted = result.converged
    # a plan that breaks the constraints is not applied, however close it gets
    admissible = result.constraints is None or bool(result.constraints.get("admissible"))
    if not accepted and admissible and np.isfinite(after) and after < before and np.all(
            np.isfinite(result.lam)):
        status, accepted = "improved", True
    new = result.lam if accepted else lam
    return Replan(t=t, status=status, accepted=accepted, iterations=int(iterations_done),
                  sweeps=int(sweeps_done), seconds=seconds, error_before=before,
                  error_after=after, momentum=tuple(float(v) for v in np.atleast_1d(momentum)),
                  step=float(np.linalg.norm(new - tail.lambda0)) if accepted else 0.0), (
        tail if accepted else None), new
