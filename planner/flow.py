"""The limit of the continuation flow (12), computed as the end of a path in λ.

Along the exact flow (12), λ' = −γ J#(λ) e(λ) with J# = W⁻¹ Jᵀ M⁻¹, the error obeys
e' = J λ' = −γ e, so e(θ) = e0 exp(−γθ). In s = 1 − exp(−γθ) ∈ [0, 1)

    dλ/ds = −J#(λ) e0,        λ(0) = λ0,        e(λ(s)) = (1 − s) e0               (12)

and the flow's limit u_d = lim_{θ→∞} u_θ is the end λ(1) of this path: it does not depend on γ,
unlike the Euler iteration (13) (docs/conventions.md §6). The path is integrated with scipy's
adaptive, error-controlled DOP853; its defect ‖e(λ(s)) − (1 − s) e0‖ is measured at every
accepted step, where the sweep's step count is verified too (:mod:`gljmpa.planner.grid`); then
a few full Newton steps (γ = 1) polish λ(1) to ‖e‖ ≤ ``polish_tol``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .constrained import with_constraints
from .evaluation import Evaluation
from .glji import SingularStepError, glji_step
from .grid import SweepGrid
from .history import HistoryRecorder, ProgressCallback
from .options import PlanOptions
from .outcome import plan_result
from .problem import PlanningProblem
from .result import FlowInfo, PlanResult, PlanStop, Status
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


@dataclass
class _Path:
    """The accepted points of the path: s, the defect there, and the end λ(1)."""

    s: list[float]
    defect: list[float]
    end: np.ndarray
    sweeps: int


def plan_flow(problem: PlanningProblem, inverse: str | LagrangianWeights = "GLJI_AB",
              options: PlanOptions | None = None, flow: FlowOptions | None = None, *,
              lambda0: np.ndarray | None = None,
              progress: ProgressCallback | None = None) -> PlanResult:
    """The limit of the flow (12) from λ0 for the inverse ``inverse``.

    ``options`` supplies the sweep settings (integrator, steps, sweep_tol, max_steps,
    singular_tol, samples, and the null-space descent's objective); γ and the iteration cap do
    not apply. The sweep accuracy is
    tightened to ``polish_tol / 100`` if needed. Statuses are those of :func:`plan`, and
    ``path_budget`` when the path spends ``max_path_sweeps`` before s = 1.
    """
    started = time.perf_counter()
    options = options or PlanOptions()
    flow = flow or FlowOptions()
    weights = resolve_weights(inverse, problem.system.n, problem.system.m)
    lam0 = problem.initial_guess(lambda0)
    grid = SweepGrid(problem, weights, options, lam0,
                     sweep_tol=min(options.sweep_tol, flow.polish_tol / 100))
    history = HistoryRecorder(progress)
    e0 = grid.evaluate(lam0, "at lambda0").e
    path = _Path(s=[], defect=[], end=lam0, sweeps=0)
    lam, polish, accuracy = lam0, 0, math.inf
    try:
        path = _integrate_path(grid, history, lam0, e0, options, flow)
        lam = path.end
        while True:  # Newton polish: (13) with γ = 1
            ev = grid.evaluate(lam, "in the Newton polish")
            if ev.e_norm <= flow.polish_tol:
                accuracy = grid.accuracy(ev)
                status, detail = Status.CONVERGED, (
                    f"path to s = 1 in {len(path.s) - 1} steps, max defect "
                    f"{max(path.defect):.3g}, {polish} Newton steps to ‖e‖ = {ev.e_norm:.3g}")
                break
            if polish >= flow.max_polish:
                status, detail = Status.MAX_ITER, (f"‖e‖ = {ev.e_norm:.3g} > "
                                                   f"{flow.polish_tol:g} after {polish} "
                                                   "Newton steps")
                break
            step = _step(ev, ev.e, options, "in the Newton polish")
            lam = lam + step
            history.record(ev)
            history.step(np.linalg.norm(step))
            polish += 1
    except PlanStop as stop:
        status, detail = stop.status, stop.detail
    if not len(history):  # stopped before the first accepted point
        lam = lam0
        history.record(grid.evaluate(lam0, "at lambda0"))
    last = grid.evaluate(lam, "at the end of the path")
    history.record(last)
    info = FlowInfo(s=np.array(path.s), defect=np.array(path.defect),
                    max_defect=float(max(path.defect)) if path.defect else 0.0,
                    rtol=flow.rtol, path_sweeps=path.sweeps, polish_iterations=polish)
    plain = plan_result(grid, history, last, status, detail, accuracy, options, method="flow",
                        started=started, flow=info)
    return with_constraints(problem, weights, plain, options, progress=progress,
                            started=started)


def _step(ev: Evaluation, error: np.ndarray, options: PlanOptions, where: str) -> np.ndarray:
    """−J# error at ``ev``: the γ = 1 step of (13); :class:`PlanStop` when singular."""
    try:
        return glji_step(ev.J, ev.sweep.W, error, 1.0, options.singular_tol).delta
    except SingularStepError as exc:
        raise PlanStop(Status.SINGULAR, f"{where}: {exc}") from None


def _integrate_path(grid: SweepGrid, history: HistoryRecorder, lam0: np.ndarray,
                    e0: np.ndarray, options: PlanOptions, flow: FlowOptions) -> _Path:
    """dλ/ds = −J#(λ) e0 on [0, 1] by adaptive DOP853, its accepted points checked and logged;
    the whole path again on a finer sweep grid when a point needs one."""
    from scipy.integrate import solve_ivp  # here: scipy.integrate takes ~0.3 s to import

    scale = max(1.0, float(np.linalg.norm(lam0)))
    for _attempt in range(MAX_PATH_REFINEMENTS + 1):
        start = grid.sweeps

        def rhs(s, lam):
            if grid.sweeps - start > flow.max_path_sweeps:
                raise PlanStop(Status.PATH_BUDGET, f"the path used more than "
                               f"{flow.max_path_sweeps} sweeps before s = 1 (at s = {s:.4g})")
            return _step(grid.evaluate(lam, "along the path"), e0, options, f"at s = {s:.6g}")

        sol = solve_ivp(rhs, (0.0, 1.0), lam0, method="DOP853", rtol=flow.rtol,
                        atol=flow.rtol * scale)
        if not sol.success:
            raise PlanStop(Status.DIVERGED, f"path integration failed: {sol.message}")
        history.clear()
        path = _Path(s=[], defect=[], end=sol.y[:, -1].copy(), sweeps=0)
        for k, (s, lam) in enumerate(zip(sol.t, sol.y.T, strict=True)):
            ev = grid.evaluate(lam, "along the path")
            if grid.refine(ev, grid.accuracy(ev), f"at s = {s:.6g}"):
                break  # the whole path again, on the finer grid
            path.s.append(float(s))
            path.defect.append(float(np.linalg.norm(ev.e - (1.0 - s) * e0)))
            history.record(ev, k)
            if k:
                history.step(np.linalg.norm(lam - sol.y[:, k - 1]))
        else:
            path.sweeps = grid.sweeps - start
            return path
    raise PlanStop(Status.MAX_ITER, "the sweep grid kept needing refinement")
