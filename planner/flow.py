"""The limit of the continuation flow (12), computed as the end of a path in λ.

Along the exact flow (12), λ' = −γ J#(λ) e(λ) with J# = W⁻¹ Jᵀ M⁻¹, the error obeys
e' = J λ' = −γ e, so e(θ) = e0 exp(−γθ). In s = 1 − exp(−γθ) ∈ [0, 1)

    dλ/ds = −J#(λ) e0,        λ(0) = λ0,        e(λ(s)) = (1 − s) e0               (12)

and the flow's limit u_d = lim_{θ→∞} u_θ is the end λ(1) of this path: it does not depend on γ,
unlike the Euler iteration (13) (NOTES.md point 6). The path is integrated with scipy's
adaptive, error-controlled DOP853; its defect ‖e(λ(s)) − (1 − s) e0‖ is measured at every
accepted step; then a few full Newton steps (γ = 1) polish λ(1) to ‖e‖ ≤ ``polish_tol``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .glji import SingularStepError, glji_step, sigma_min
from .iteration import sample_trajectory
from .options import PlanOptions
from .problem import PlanningProblem
from .result import STATUS_MESSAGE, FlowInfo, History, PlanResult, Status
from .steps import choose_steps, refine_steps, richardson_error
from .sweep import run_sweep
from .tableau import get_tableau
from .weights import LagrangianWeights, resolve_weights

#: How often the whole path may be recomputed with a finer sweep grid.
MAX_PATH_REFINEMENTS = 3


@dataclass(frozen=True, kw_only=True)
class FlowOptions:
    """Options of :func:`plan_flow`; keyword-only, validated on construction."""

    rtol: float = 1e-8  # tolerance of the adaptive path integration, in (0, 1e-2]
    polish_tol: float = 1e-10  # Newton polish target ‖e‖₂, > 0
    max_polish: int = 20  # Newton steps at most
    max_path_sweeps: int = 50_000  # sweeps the path may use at most

    def __post_init__(self) -> None:
        for name, upper in (("rtol", 1e-2), ("polish_tol", 1.0)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and 0 < value
                    <= upper):
                raise ValueError(f"{name} must be in (0, {upper:g}], got {value!r}")
        for name in ("max_polish", "max_path_sweeps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


class _Stop(Exception):
    def __init__(self, status: Status, detail: str):
        super().__init__(detail)
        self.status, self.detail = status, detail


def plan_flow(problem: PlanningProblem, inverse: str | LagrangianWeights = "GLJI_AB",
              options: PlanOptions | None = None, flow: FlowOptions | None = None, *,
              lambda0: np.ndarray | None = None, progress=None) -> PlanResult:
    """The limit of the flow (12) from λ0 for the inverse ``inverse``.

    ``options`` supplies the sweep settings (method, steps, sweep_tol, singular_tol,
    samples); γ and the iteration cap do not apply. The sweep accuracy is tightened to
    ``polish_tol / 100`` if needed.
    """
    started = time.perf_counter()
    options = options or PlanOptions()
    flow = flow or FlowOptions()
    system = problem.system
    weights = resolve_weights(inverse, system.n, system.m)
    tableau = get_tableau(options.method)
    lam0 = problem.initial_guess(lambda0)
    sweep_tol = min(options.sweep_tol, flow.polish_tol / 100)
    sweeps = 0
    if options.steps is None:
        steps, _, sweeps = choose_steps(problem, weights, lam0, tableau, sweep_tol)
    else:
        steps = options.steps

    def evaluate(lam: np.ndarray):
        nonlocal sweeps
        sweeps += 1
        sw = run_sweep(problem, weights, lam, steps=steps, tableau=tableau)
        e = system.k(sw.x_T) - problem.y_d
        J = system.C(sw.x_T) @ sw.Z_T
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(J)) and np.all(np.isfinite(sw.W))):
            raise _Stop(Status.DIVERGED, "non-finite sweep along the path")
        return sw, e, J

    def accuracy(lam: np.ndarray, sw) -> float:
        nonlocal sweeps
        sweeps += 1
        fine = run_sweep(problem, weights, lam, steps=2 * steps, tableau=tableau)
        estimate = richardson_error(sw, fine, tableau.order)
        return estimate if math.isfinite(estimate) else math.inf

    _, e0, _ = evaluate(lam0)
    scale = max(1.0, float(np.linalg.norm(lam0)))
    status, detail = Status.CONVERGED, ""
    errors, lengths, energies, sigmas, steps_norm, defects, s_acc = ([] for _ in range(7))
    lam_end = lam0
    path_sweeps = 0
    for _attempt in range(MAX_PATH_REFINEMENTS + 1):
        start_sweeps = sweeps

        def rhs(s, lam):
            if sweeps - start_sweeps > flow.max_path_sweeps:
                raise _Stop(Status.MAX_ITER, f"the path used more than {flow.max_path_sweeps} "
                                             f"sweeps before s = 1 (at s = {s:.4g})")
            _, _, J = sw_e_J = evaluate(lam)
            try:  # dλ/ds = −J# e0: the γ = 1 step of (13) with the initial error
                return glji_step(J, sw_e_J[0].W, e0, 1.0, options.singular_tol).delta
            except SingularStepError as exc:
                raise _Stop(Status.SINGULAR, f"at s = {s:.6g}: {exc}") from None

        try:
            sol = solve_ivp(rhs, (0.0, 1.0), lam0, method="DOP853", rtol=flow.rtol,
                            atol=flow.rtol * scale)
        except _Stop as stop:
            status, detail = stop.status, stop.detail
            break
        if not sol.success:
            status, detail = Status.DIVERGED, f"path integration failed: {sol.message}"
            break
        # Defect and sweep accuracy at every accepted point.
        refine = False
        errors.clear(), lengths.clear(), energies.clear(), sigmas.clear()
        defects.clear(), s_acc.clear(), steps_norm.clear()
        for k, (s, lam) in enumerate(zip(sol.t, sol.y.T, strict=True)):
            sw, e, J = evaluate(lam)
            if accuracy(lam, sw) > 10 * sweep_tol and options.steps is None:
                steps, _, used = refine_steps(problem, weights, lam, tableau, sweep_tol,
                                              2 * steps)
                sweeps += used
                refine = True
                break
            s_acc.append(float(s))
            defects.append(float(np.linalg.norm(e - (1.0 - s) * e0)))
            errors.append(float(np.linalg.norm(e)))
            lengths.append(sw.length)
            energies.append(sw.energy)
            sigmas.append(sigma_min(J))
            if k:
                steps_norm.append(float(np.linalg.norm(lam - sol.y[:, k - 1])))
            if progress is not None:
                progress(k, errors[-1])
        path_sweeps = sweeps - start_sweeps
        if not refine:
            lam_end = sol.y[:, -1].copy()
            break
    else:
        status, detail = Status.MAX_ITER, "the sweep grid kept needing refinement"

    lam = lam_end
    polish = 0
    accuracy_final = math.inf
    if status is Status.CONVERGED:
        status, detail = Status.MAX_ITER, ""
        try:
            while True:
                sw, e, J = evaluate(lam)
                e_norm = float(np.linalg.norm(e))
                if e_norm <= flow.polish_tol:
                    accuracy_final = accuracy(lam, sw)
                    status = Status.CONVERGED
                    detail = (f"path to s = 1 in {len(s_acc) - 1} steps, max defect "
                              f"{max(defects):.3g}, {polish} Newton steps to ‖e‖ = "
                              f"{e_norm:.3g}")
                    break
                if polish >= flow.max_polish:
                    detail = f"‖e‖ = {e_norm:.3g} > {flow.polish_tol:g} after {polish} Newton steps"
                    break
                step = glji_step(J, sw.W, e, 1.0, options.singular_tol)
                lam = lam + step.delta
                errors.append(e_norm)
                lengths.append(sw.length)
                energies.append(sw.energy)
                sigmas.append(sigma_min(J))
                steps_norm.append(float(np.linalg.norm(step.delta)))
                polish += 1
        except SingularStepError as exc:
            status, detail = Status.SINGULAR, f"in the Newton polish: {exc}"
        except _Stop as stop:
            status, detail = stop.status, stop.detail
    if not errors:  # stopped before the first accepted point
        sw, e, J = evaluate(lam0)
        errors, lengths, energies, sigmas = ([float(np.linalg.norm(e))], [sw.length],
                                             [sw.energy], [sigma_min(J)])
        lam = lam0
    sw, e, _ = evaluate(lam)
    if not math.isfinite(accuracy_final):
        accuracy_final = accuracy(lam, sw)
    trajectory, fine = sample_trajectory(problem, weights, lam, steps, tableau, options.samples)
    sweeps += 1
    errors.append(float(np.linalg.norm(e)))
    lengths.append(sw.length)
    energies.append(sw.energy)
    sigmas.append(sigma_min(system.C(sw.x_T) @ sw.Z_T))
    history = History(error_norm=np.array(errors), length=np.array(lengths),
                      energy=np.array(energies), sigma_min=np.array(sigmas),
                      step_norm=np.array(steps_norm[: len(errors) - 1]))
    info = FlowInfo(s=np.array(s_acc), defect=np.array(defects),
                    max_defect=float(max(defects)) if defects else 0.0, rtol=flow.rtol,
                    path_sweeps=path_sweeps, polish_iterations=polish)
    return PlanResult(
        inverse=weights.name, status=status, message=f"{STATUS_MESSAGE[status]} ({detail})",
        lam=lam.copy(), error=e, iterations=len(errors) - 1, sweeps=sweeps, length=fine.length,
        energy=fine.energy, history=history, trajectory=trajectory, steps=steps,
        integration_error=accuracy_final, method="flow", gamma=0.0,
        wall_time=time.perf_counter() - started, flow=info)
