"""Results of a GLJMPA run: status, answer, per-iteration history and the final trajectory."""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import numpy as np


class Status(enum.Enum):
    CONVERGED = "converged"
    MAX_ITER = "max_iter"
    SINGULAR = "singular"
    DIVERGED = "diverged"
    INACCURATE = "inaccurate"
    PATH_BUDGET = "path_budget"
    STALLED = "stalled"
    OTHER_BRANCH = "other_branch"
    INFEASIBLE = "infeasible"
    BLOCKED = "blocked"


STATUS_MESSAGE = {
    Status.CONVERGED: "converged: ‖e‖ <= tol",
    Status.MAX_ITER: "iteration cap reached before ‖e‖ <= tol",
    Status.SINGULAR: "singular Jacobian: M = J W^-1 J^T cannot be inverted",
    Status.DIVERGED: "diverged: the error grew without bound or became non-finite",
    Status.INACCURATE: "stopped: the sweep cannot reach its accuracy target within max_steps",
    Status.PATH_BUDGET: "stopped: the flow's path spent its sweep budget (max_path_sweeps) "
                        "before s = 1",
    Status.STALLED: "feasible, not optimal: the null-space descent stopped before its "
                    "projected gradient fell to objective_tol; the best feasible plan is kept",
    Status.OTHER_BRANCH: "not in the requested branch: no start's plan converged to an end "
                         "state in the inverse-kinematics branch asked for; the plan kept "
                         "ends in another",
    Status.INFEASIBLE: "infeasible: no plan on the solution set that the descent reached "
                       "meets the constraints; the plan kept violates the one named",
    Status.BLOCKED: "blocked: with the constraints first, ‖e‖ stopped falling before tol; the "
                    "constraint named holds the motion back from the target",
}


class PlanStop(Exception):
    """Ends a plan early with ``status``; ``detail`` says where and why (used internally)."""

    def __init__(self, status: Status, detail: str):
        super().__init__(detail)
        self.status, self.detail = status, detail


@dataclass(frozen=True)
class History:
    """Per-iteration log; entry θ belongs to iterate λ_θ, θ = 0 … K.

    Attributes
    ----------
    error_norm : (K+1,) array   ‖e_θ‖₂, e_θ = k(x_θ(T)) − y_d
    length : (K+1,) array       trajectory length l_θ = ∫‖x'_θ‖ dt (Fig. 5)
    energy : (K+1,) array       control energy ∫‖u_θ‖² dt
    sigma_min : (K+1,) array    smallest singular value of J_θ
    step_norm : (K,) array      ‖λ_{θ+1} − λ_θ‖₂
    projected_gradient : (D,) array   ‖(I − J#J) W⁻¹ ∇F‖₂ of the objective F at the last D
                                iterates, those of the null-space descent (the plain solution
                                first); empty without a descent
    """

    error_norm: np.ndarray
    length: np.ndarray
    energy: np.ndarray
    sigma_min: np.ndarray
    step_norm: np.ndarray
    projected_gradient: np.ndarray

    @property
    def descent_start(self) -> int | None:
        """The index θ of the descent's first iterate (the plain solution), or None."""
        if not self.projected_gradient.size:
            return None
        return self.error_norm.size - self.projected_gradient.size


@dataclass(frozen=True)
class Trajectory:
    """The final plan sampled on a uniform grid (time-major).

    t : (N,)   x : (N, n)   u : (N, m)   y : (N, r)
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class FlowInfo:
    """The continuation path of ``method="flow"`` (see :mod:`gljmpa.planner.flow`).

    s : (K,) array          accepted path parameters, 0 … 1
    defect : (K,) array     ‖e(λ(s)) − (1 − s) e0‖ at each accepted point
    max_defect : float      its maximum
    rtol : float            tolerance of the adaptive path integration
    path_sweeps : int       sweeps spent on the path (right-hand sides and checks)
    polish_iterations : int full Newton steps (γ = 1) after the path
    """

    s: np.ndarray
    defect: np.ndarray
    max_defect: float
    rtol: float
    path_sweeps: int
    polish_iterations: int


@dataclass(frozen=True)
class DescentInfo:
    """The null-space descent of a plan with an objective (:mod:`gljmpa.planner.descent`).

    objective : str            "length", "energy" or "kinetic"
    smoothing : float          ε of the smoothed length it minimised (0 for the others)
    status : Status            CONVERGED (‖e‖ <= tol and ‖g‖ <= objective_tol) or STALLED
    detail : str               why it stopped
    iterations : int           accepted descent steps
    corrections : int          Newton steps (γ = 1) that restored ‖e‖ <= tol after them
    backtracks : int           trial steps the line search rejected
    sweeps : int               sweeps the descent used
    start_value : float        the objective at the plain solution (as reported, unsmoothed)
    start_projected_gradient : float   ‖g‖₂ there
    """

    objective: str
    smoothing: float
    status: Status
    detail: str
    iterations: int
    corrections: int
    backtracks: int
    sweeps: int
    start_value: float
    start_projected_gradient: float


@dataclass(frozen=True)
class PlanResult:
    """What :func:`~gljmpa.planner.plan` and :func:`~gljmpa.planner.plan_flow` return.

    Attributes
    ----------
    inverse : str            name of the weights (Table I name or the user's)
    status : Status
    message : str            human-readable, names the iteration and σ_min when singular
    lam : (s,) array         the last evaluated iterate λ (the plan when converged)
    error : (r,) array       e = k(x_λ(T)) − y_d at ``lam``
    iterations : int         number of updates (13) made
    sweeps : int             number of sweeps integrated (iterations, step selection, checks)
    length : float           ∫‖x'‖ dt of the final trajectory (from the sampling sweep, which
                             uses at least twice the iteration's steps)
    energy : float           ∫‖u‖² dt of the final trajectory (likewise)
    history : History
    trajectory : Trajectory
    steps : int              fixed integration steps N used by the sweep
    integration_error : float  estimated error of x(T), Z(T) at ``lam`` (N vs 2N)
    method : str             "euler" for iteration (13), "flow" for the flow's limit
    gamma : float or None    γ of (13); None for the flow, whose limit does not depend on γ
    wall_time : float        seconds
    flow : FlowInfo or None  the path, for method "flow"
    objective : str or None  what the null-space descent minimised (None: the plain plan)
    objective_value : float or None   its value at ``lam`` (the true length for "length")
    projected_gradient : float or None   ‖(I − J#J) W⁻¹ ∇F‖₂ at ``lam``
    descent : DescentInfo or None
    branch : str or None     the inverse-kinematics branch x(T) lies in, where the robot has
                             branches (set by the caller that knows them, e.g. --end-branch)
    start : str or None      which initial guess the plan came from, where several were tried
    tried : tuple or None    what became of each start then (``multistart.Tried``)
    constraints : dict or None   the plan's constraints, where the problem has some
                             (:mod:`gljmpa.planner.constrained`): its figures, violations,
                             and how the constrained descent went
    """

    inverse: str
    status: Status
    message: str
    lam: np.ndarray
    error: np.ndarray
    iterations: int
    sweeps: int
    length: float
    energy: float
    history: History
    trajectory: Trajectory
    steps: int
    integration_error: float
    method: str
    gamma: float | None
    wall_time: float
    flow: FlowInfo | None = None
    objective: str | None = None
    objective_value: float | None = None
    projected_gradient: float | None = None
    descent: DescentInfo | None = None
    branch: str | None = None
    start: str | None = None
    tried: tuple | None = None
    constraints: dict | None = None

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def error_norm(self) -> float:
        return float(np.linalg.norm(self.error))

    def to_dict(self) -> dict:
        """The JSON summary entry of this result."""
        return {
            "inverse": self.inverse,
            "status": self.status.value,
            "message": self.message,
            "method": self.method,
            "gamma": self.gamma,
            "iterations": self.iterations,
            "sweeps": self.sweeps,
            "error": self.error_norm,
            "error_vector": self.error.tolist(),
            "length": self.length,
            "energy": self.energy,
            "lambda": self.lam.tolist(),
            "x_T": self.trajectory.x[-1].tolist(),
            "steps": self.steps,
            "integration_error": self.integration_error,
            "wall_time": self.wall_time,
            "objective": self.objective,
            "objective_value": self.objective_value,
            "projected_gradient": self.projected_gradient,
            "branch": self.branch,
            **({"max_defect": self.flow.max_defect, "flow_rtol": self.flow.rtol,
                "path_sweeps": self.flow.path_sweeps,
                "polish_iterations": self.flow.polish_iterations} if self.flow else {}),
            **({"start": self.start} if self.start is not None else {}),
            **({"constraints": self.constraints} if self.constraints is not None else {}),
            **({"starts": [t.to_dict() for t in self.tried]} if self.tried else {}),
            **({"descent": {**{k: v for k, v in dataclasses.asdict(self.descent).items()
                               if k != "objective"}, "status": self.descent.status.value}}
               if self.descent else {}),
        }
