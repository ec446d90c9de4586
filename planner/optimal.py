"""The optimal trajectory in GLJMPA's control space: direct optimisation over λ.

GLJMPA (13) returns *a* solution of k(x_λ(T)) = y_d, and which one depends on the Jacobian
inverse. To compare, this module finds the best solution an optimiser can find in the same
control space u = P(t) λ: for a :class:`~planner.problem.PlanningProblem` it solves

    minimise  J(λ)   over λ ∈ R^s   subject to   e(λ) = k(x_λ(T)) − y_d = 0

with one of the objectives

    "length"   ℓ_ε(λ) = ∫ √(‖x'‖² + ε²) dt     the trajectory length ∫‖x'‖ dt, smoothed
    "energy"   E(λ)   = ∫ ‖u‖² dt = λᵀ G λ     the control energy
    "kinetic"  K(λ)   = ∫ ‖x'‖² dt             the state's 'kinetic energy'

by SLSQP (default) or trust-constr, with exact gradients: ∂ℓ_ε/∂λ and ∂K/∂λ come from the
sweep (:func:`planner.sweep.run_sweep`, the derivatives of the discrete sweep), ∂E/∂λ = 2 G λ,
and the constraint Jacobian is ∂e/∂λ = C(x(T)) Z(T) (eq. (5)). One sweep per point serves the
objective, the constraint and both gradients.

Notation (shapes)::

    n, m, r     state, control, output dimensions;  nb basis functions per input
    s = m · nb  number of coefficients, λ : (s,), input-major as in planner.basis
    e : (r,)    end-point error k(x(T)) − y_d;  ∂e/∂λ = C(x(T)) Z(T) : (r, s)
    G : (s, s)  Gram matrix blockdiag(∫ P_bᵀ P_b dt, …) (m blocks) — ∫‖u‖² dt = λᵀ G λ
    ε ≥ 0       smoothing of the length

**Smoothing.** ‖x'‖ is not differentiable where x' = 0, so the optimiser minimises
ℓ_ε = ∫ √(‖x'‖² + ε²) dt, and the *true* length ∫‖x'‖ dt is reported. Since
‖x'‖ ≤ √(‖x'‖² + ε²) ≤ ‖x'‖ + ε, the true length at a minimiser of ℓ_ε exceeds the smallest
true length (near it) by at most ε T, and by at most ε² T / (2 v) when the speed stays above v
(√(v² + ε²) − v ≤ ε²/(2v)): ~1e-8 relative with the default. The default is
ε = 1e-4 · v̄, v̄ = ℓ(λ0)/T the mean speed at the problem's λ0 (v̄ = 1 if ℓ(λ0) = 0).

**Starts.** Each start is optimised independently: the problem's λ0, every λ in ``starts``
(e.g. GLJMPA solutions), every λ in ``branch_starts`` (warm starts aimed at a branch), then
``random_starts`` random λ from ``np.random.default_rng(seed)``: λ = √(E/s) L⁻ᵀ ξ with
ξ ~ N(0, I_s) and G = L Lᵀ, so that the expected control energy E[∫‖u‖² dt] is E, spread
equally over the basis functions (independent of the basis' scaling). E is drawn per start
log-uniformly between the smallest and the largest non-zero control energy λᵀ G λ among the
given starts (λ0, ``starts``, ``branch_starts``): random starts span the scales of the given
ones. ``random_scale``, an RMS control σ_u, fixes E = σ_u² m T instead; E = m T (unit RMS
control) when every given start is zero.

A start *fails* — it is counted, not used as a minimum — when the optimiser does not report
success, when ‖e‖₂ at its end exceeds ``constraint_tol``, when a sweep is not finite, or when the
sweep's step count cannot be verified accurate at its end.

**Step count.** N is chosen per start by step doubling (:func:`planner.steps.choose_steps`,
target ``sweep_tol``) and re-verified at the optimum (N against 2N: the end values of
:func:`planner.steps.richardson_error` and the objective, relative, with the length's slack);
when the estimate exceeds 10 × ``sweep_tol``, N is refined and the optimisation resumed from
there. Reported values come from the 2N-step sweep.

**Branches.** Which inverse-kinematics branch x(T) lies in decides much of the length. The
converged minima are grouped by ``branch_of(x(T))`` (one branch ``"all"`` without it). Within
a branch, two minima are the same local minimum when their values agree to ``same_value_rtol``
(1e-6) relative and their λ to ``same_lambda_rtol`` (1e-4) relative, ‖λ_a − λ_b‖₂ ≤
1e-4 · max(‖λ_a‖₂, ‖λ_b‖₂); minima are compared with the representatives of the clusters found
so far, in order of increasing value. Note that the true length does not change under a
re-timing of the same path, so for driftless systems λ along such directions is determined
only through ε, and "distinct" minima may be the same path.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import BFGS, NonlinearConstraint, minimize

from .problem import PlanningProblem
from .steps import LENGTH_SLACK, N_MIN, choose_steps, refine_steps, richardson_error
from .sweep import SweepResult, run_sweep
from .tableau import TABLEAUS, Tableau, get_tableau
from .weights import named_weights

OBJECTIVES = ("length", "energy", "kinetic")
METHODS = ("SLSQP", "trust-constr")

#: Relative smoothing of the length: ε = SMOOTHING_FACTOR · (mean speed at λ0).
SMOOTHING_FACTOR = 1e-4
#: The step count at an optimum is refined (and the optimisation resumed) at most this often.
MAX_REFINEMENTS = 3
#: The step count is accurate at an optimum when the estimate is ≤ this factor × sweep_tol.
ACCURACY_FACTOR = 10.0
#: A best length below the branch's lower bound by more than this (relative) is flagged.
BOUND_RTOL = 1e-9

#: Called as progress(done, total, outcome) after every finished start.
ProgressCallback = Callable[[int, int, "StartOutcome"], None]


class StartStatus(enum.Enum):
    CONVERGED = "converged"
    NOT_CONVERGED = "not_converged"
    INFEASIBLE = "infeasible"
    NON_FINITE = "non_finite"
    INACCURATE = "inaccurate"


START_MESSAGE = {
    StartStatus.CONVERGED: "converged: optimiser success and ‖e‖ <= constraint_tol",
    StartStatus.NOT_CONVERGED: "the optimiser did not report success",
    StartStatus.INFEASIBLE: "the optimiser stopped with ‖e‖ > constraint_tol",
    StartStatus.NON_FINITE: "a sweep was not finite",
    StartStatus.INACCURATE: "the sweep's step count could not be verified accurate at the end",
}


class BranchStatus(enum.Enum):
    OK = "ok"
    BELOW_BOUND = "below_bound"


BRANCH_MESSAGE = {
    BranchStatus.OK: "best local minimum of the branch, at or above its lower bound",
    BranchStatus.BELOW_BOUND: "the best length is below the branch's lower bound: the bound or "
                              "the branch labelling is wrong",
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class OptimalOptions:
    """Numerical options of :func:`optimize`; keyword-only, validated on construction."""

    method: str = "SLSQP"  # "SLSQP" or "trust-constr" (scipy.optimize.minimize)
    smoothing: float | None = None  # ε of the length, >= 0; None: 1e-4 × mean speed at λ0
    constraint_tol: float = 1e-8  # a start converged needs ‖e‖₂ <= this at its end; > 0
    ftol: float = 1e-10  # SLSQP ftol on J/J(λ0) and Σ|e_i|; trust-constr gtol; > 0
    max_iter: int = 1000  # optimiser iterations per start (per step-count round); >= 1
    integrator: str = "dop853"  # fixed-step RK scheme of the sweep
    steps: int | None = None  # fixed sweep steps N; None: chosen per start for sweep_tol
    sweep_tol: float = 1e-10  # target error of the sweep's end values when steps is None; > 0
    max_steps: int = 2**16  # cap of a start's chosen step count; a start needing more fails
    random_scale: float | None = None  # RMS control σ_u of random starts; None: see module
    same_value_rtol: float = 1e-6  # minima with values this close (relative) ...
    same_lambda_rtol: float = 1e-4  # ... and λ this close (relative) are one minimum

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown optimisation method {self.method!r}; choose one of "
                             f"{', '.join(METHODS)}")
        if self.smoothing is not None and not (_is_number(self.smoothing)
                                               and self.smoothing >= 0):
            raise ValueError(f"smoothing ε must be a finite number >= 0, got "
                             f"{self.smoothing!r}")
        for name in ("constraint_tol", "ftol", "sweep_tol", "same_value_rtol",
                     "same_lambda_rtol"):
            value = getattr(self, name)
            if not (_is_number(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.random_scale is not None and not (_is_number(self.random_scale)
                                                  and self.random_scale > 0):
            raise ValueError(f"random_scale must be a finite number > 0, got "
                             f"{self.random_scale!r}")
        _check_count("max_iter", self.max_iter, 1)
        _check_count("max_steps", self.max_steps, N_MIN)
        if self.steps is not None:
            _check_count("steps", self.steps, 1)
        if self.integrator not in TABLEAUS:
            raise ValueError(f"unknown integrator {self.integrator!r}; choose one of "
                             f"{', '.join(TABLEAUS)}")


def _is_number(value) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float | np.floating)
            and math.isfinite(value))


def _check_count(name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


# -- results ----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class StartOutcome:
    """What one start led to.

    Attributes
    ----------
    label : str               "lambda0", the key of a given start (or "start <i>"),
                              "branch <name>", or "random <i>"
    objective : str
    status : StartStatus
    message : str             the status, the optimiser's message, the violation
    lam : (s,) array          the last λ (the local minimum when converged)
    value : float or None     objective at ``lam``: the true length for "length"
    length : float or None    ∫‖x'‖ dt at ``lam``
    energy : float or None    ∫‖u‖² dt = λᵀ G λ
    kinetic : float or None   ∫‖x'‖² dt
    constraint_violation : float or None   ‖k(x(T)) − y_d‖₂
    x_T : (n,) array or None  x(T)
    branch : str or None      branch_of(x(T)) when converged
    iterations : int          optimiser iterations (all step-count rounds)
    sweeps : int              sweeps used by this start
    steps : int               sweep steps N at the end
    integration_error : float or None   step-doubling estimate at ``lam`` (N against 2N)

    Values are None where a start failed before they could be computed (never NaN).
    """

    label: str
    objective: str
    status: StartStatus
    message: str
    lam: np.ndarray
    value: float | None
    length: float | None
    energy: float | None
    kinetic: float | None
    constraint_violation: float | None
    x_T: np.ndarray | None
    branch: str | None
    iterations: int
    sweeps: int
    steps: int
    integration_error: float | None

    @property
    def converged(self) -> bool:
        return self.status is StartStatus.CONVERGED

    def to_dict(self) -> dict:
        return {
            "label": self.label, "objective": self.objective, "status": self.status.value,
            "message": self.message, "branch": self.branch, "value": self.value,
            "length": self.length, "energy": self.energy, "kinetic": self.kinetic,
            "constraint_violation": self.constraint_violation, "lambda": self.lam.tolist(),
            "x_T": None if self.x_T is None else self.x_T.tolist(),
            "iterations": self.iterations, "sweeps": self.sweeps, "steps": self.steps,
            "integration_error": self.integration_error,
        }


@dataclasses.dataclass(frozen=True)
class ObjectiveOptimum:
    """The best minimum of another objective in the same branch (``optimize(also=…)``).

    objective : str   value : float   length : float (true)   energy, kinetic : float
    lam : (s,) array  starts : int (converged starts of that objective in the branch)
    """

    objective: str
    value: float
    length: float
    energy: float
    kinetic: float
    lam: np.ndarray
    starts: int

    def to_dict(self) -> dict:
        return {"objective": self.objective, "value": self.value, "length": self.length,
                "energy": self.energy, "kinetic": self.kinetic, "lambda": self.lam.tolist(),
                "starts": self.starts}


@dataclasses.dataclass(frozen=True)
class BranchOptimum:
    """The best local minimum in one branch.

    Attributes
    ----------
    branch : str
    objective : str
    value : float             best objective value (the true length for "length")
    length : float            true length ∫‖x'‖ dt of the best minimum
    lam : (s,) array          its λ
    lower_bound : float       lower bound on the length in this branch (0 without one)
    starts : int              converged starts that ended in this branch
    distinct_minima : int     distinct local minima among them (see the module docstring)
    status : BranchStatus
    message : str
    constraint_violation : float   ‖k(x(T)) − y_d‖₂ of the best
    energy : float            ∫‖u‖² dt of the best
    kinetic : float           ∫‖x'‖² dt of the best
    x_T : (n,) array          x(T) of the best
    best_start : str          label of the start that found the best
    also : tuple of ObjectiveOptimum   other objectives' best minima here (``also=``)
    """

    branch: str
    objective: str
    value: float
    length: float
    lam: np.ndarray
    lower_bound: float
    starts: int
    distinct_minima: int
    status: BranchStatus
    message: str
    constraint_violation: float
    energy: float
    kinetic: float
    x_T: np.ndarray
    best_start: str
    also: tuple[ObjectiveOptimum, ...] = ()

    def to_dict(self) -> dict:
        return {
            "branch": self.branch, "length": self.length, "lambda": self.lam.tolist(),
            "lower_bound": self.lower_bound, "starts": self.starts,
            "distinct_minima": self.distinct_minima, "objective": self.objective,
            "value": self.value, "energy": self.energy, "kinetic": self.kinetic,
            "constraint_violation": self.constraint_violation, "x_T": self.x_T.tolist(),
            "best_start": self.best_start, "status": self.status.value,
            "message": self.message, "also": {o.objective: o.to_dict() for o in self.also},
        }


@dataclasses.dataclass(frozen=True)
class OptimalResult:
    """What :func:`optimize` returns.

    Attributes
    ----------
    problem : str                 the problem's name
    objective : str
    method : str                  the optimiser
    smoothing : float             ε used for the length
    branches : tuple of BranchOptimum   reached branches, best first
    unreached : tuple of str      branches of ``branch_starts`` no converged start ended in
    starts : tuple of StartOutcome      every start of ``objective``, in the order tried
    also_starts : tuple of StartOutcome every start of the ``also`` objectives
    sweeps : int                  sweeps integrated in all
    wall_time : float             seconds
    """

    problem: str
    objective: str
    method: str
    smoothing: float
    branches: tuple[BranchOptimum, ...]
    unreached: tuple[str, ...]
    starts: tuple[StartOutcome, ...]
    also_starts: tuple[StartOutcome, ...]
    sweeps: int
    wall_time: float

    @property
    def best(self) -> BranchOptimum | None:
        """The branch optimum with the smallest objective value (None if no start converged)."""
        return self.branches[0] if self.branches else None

    @property
    def failed(self) -> int:
        """Starts of ``objective`` that did not converge."""
        return sum(not o.converged for o in self.starts)

    def branch(self, name: str) -> BranchOptimum:
        """The optimum of branch ``name`` (KeyError if no start converged there)."""
        for b in self.branches:
            if b.branch == name:
                return b
        raise KeyError(f"no converged start ended in branch {name!r}; reached: "
                       f"{', '.join(b.branch for b in self.branches) or 'none'}")

    def to_dict(self) -> dict:
        """``{"branches": [{"branch", "length", "lambda", "lower_bound", "starts",
        "distinct_minima", …}, …], …}`` — JSON-ready, no NaN."""
        return {
            "branches": [b.to_dict() for b in self.branches],
            "problem": self.problem, "objective": self.objective, "method": self.method,
            "smoothing": self.smoothing, "unreached": list(self.unreached),
            "failed_starts": self.failed, "sweeps": self.sweeps, "wall_time": self.wall_time,
            "starts": [o.to_dict() for o in self.starts],
            "also_starts": [o.to_dict() for o in self.also_starts],
        }


# -- objective and constraint -----------------------------------------------------------------

class NonFiniteSweepError(ArithmeticError):
    """A sweep produced a non-finite state, sensitivity, or objective."""


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Objective and constraint at one λ, with their gradients, from one sweep.

    value : float              J(λ)
    gradient : (s,) array      ∂J/∂λ
    constraint : (r,) array    e = k(x(T)) − y_d
    jacobian : (r, s) array    ∂e/∂λ = C(x(T)) Z(T)
    sweep : SweepResult
    """

    value: float
    gradient: np.ndarray
    constraint: np.ndarray
    jacobian: np.ndarray
    sweep: SweepResult


def gram_matrix(problem: PlanningProblem) -> np.ndarray:
    """G = blockdiag(∫ P_bᵀ P_b dt, …) (m blocks), (s, s): ∫_0^T ‖u‖² dt = λᵀ G λ."""
    return np.kron(np.eye(problem.system.m), problem.basis.gram())


class ObjectiveFunctions:
    """J(λ), ∂J/∂λ, e(λ) and ∂e/∂λ of ``objective`` at a fixed step count.

    Evaluations are cached for the last two distinct λ, so the objective, the constraint and
    their gradients at one point cost one sweep (``sweeps`` counts them).

    Parameters
    ----------
    problem : PlanningProblem
    objective : {"length", "energy", "kinetic"}
    steps : int              sweep steps N
    tableau : Tableau
    smoothing : float        ε of the length, >= 0
    """

    def __init__(self, problem: PlanningProblem, objective: str, *, steps: int,
                 tableau: Tableau, smoothing: float):
        if objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {objective!r}; choose one of "
                             f"{', '.join(OBJECTIVES)}")
        self.problem, self.objective = problem, objective
        self.steps, self.tableau, self.smoothing = int(steps), tableau, float(smoothing)
        self.weights = named_weights("JP", problem.system.n, problem.system.m)  # W unused
        self.gram = gram_matrix(problem)
        self.sweeps = 0
        self._cache: dict[bytes, Evaluation] = {}

    def sweep(self, lam: np.ndarray, steps: int | None = None) -> SweepResult:
        """One sweep at λ (``steps`` defaults to N); raises NonFiniteSweepError."""
        sw = run_sweep(self.problem, self.weights, lam, steps=steps or self.steps,
                       tableau=self.tableau, smoothing=self.smoothing)
        self.sweeps += 1
        # a finite sum means every term is finite (NaN and ±inf propagate); a sum of finite
        # terms that overflows counts as non-finite too
        total = (sw.smooth_length + sw.kinetic + sw.x_T.sum() + sw.Z_T.sum()
                 + sw.length_grad.sum() + sw.kinetic_grad.sum())
        if not math.isfinite(total):
            raise NonFiniteSweepError(f"non-finite sweep at λ = {np.asarray(lam).tolist()}")
        return sw

    def objective_of(self, lam: np.ndarray, sw: SweepResult) -> tuple[float, np.ndarray]:
        """(J, ∂J/∂λ) from a sweep at λ."""
        if self.objective == "length":
            # ℓ_ε = ∫ √(‖x'‖² + ε²) dt,  ∂ℓ_ε/∂λ = ∫ (x'/√(‖x'‖² + ε²))ᵀ (A Z + B P) dt
            return sw.smooth_length, sw.length_grad
        if self.objective == "kinetic":
            # K = ∫ ‖x'‖² dt,  ∂K/∂λ = 2 ∫ x'ᵀ (A Z + B P) dt
            return sw.kinetic, sw.kinetic_grad
        # E = ∫ ‖P λ‖² dt = λᵀ G λ exactly,  ∂E/∂λ = 2 G λ
        G_lam = self.gram @ lam
        return float(lam @ G_lam), 2.0 * G_lam

    def evaluate(self, lam: np.ndarray) -> Evaluation:
        lam = np.array(lam, dtype=float)
        key = lam.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        sw = self.sweep(lam)
        value, gradient = self.objective_of(lam, sw)
        system = self.problem.system
        e = system.k(sw.x_T) - self.problem.y_d  # e = k(x(T)) − y_d
        jac = system.C(sw.x_T) @ sw.Z_T  # ∂e/∂λ = C(x(T)) Z(T), eq. (5)
        if not math.isfinite(e.sum() + jac.sum()):
            raise NonFiniteSweepError(f"non-finite output at λ = {lam.tolist()}")
        ev = Evaluation(value=float(value), gradient=gradient, constraint=e, jacobian=jac,
                        sweep=sw)
        if len(self._cache) >= 2:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = ev
        return ev

    # The four callables scipy needs (copies: scipy may keep references).
    def value(self, lam: np.ndarray) -> float:
        return self.evaluate(lam).value

    def gradient(self, lam: np.ndarray) -> np.ndarray:
        return self.evaluate(lam).gradient.copy()

    def constraint(self, lam: np.ndarray) -> np.ndarray:
        return self.evaluate(lam).constraint.copy()

    def jacobian(self, lam: np.ndarray) -> np.ndarray:
        return self.evaluate(lam).jacobian.copy()


# -- the optimiser ----------------------------------------------------------------------------

def optimize(problem: PlanningProblem, objective: str = "length",
             options: OptimalOptions | None = None, *,
             starts: Mapping[str, np.ndarray] | Sequence[np.ndarray] = (),
             branch_starts: Mapping[str, np.ndarray] | None = None,
             random_starts: int = 0, seed: int = 0,
             branch_of: Callable[[np.ndarray], str] | None = None,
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
    _check_count("random_starts", random_starts, 0)
    _check_count("seed", seed, 0)
    given = [("lambda0", problem.lambda0.copy())]
    items = (starts.items() if isinstance(starts, Mapping)
             else ((f"start {i}", lam) for i, lam in enumerate(starts)))
    given += [(str(label), _start_vector(problem, lam, f"start {str(label)!r}"))
              for label, lam in items]
    aimed = dict(branch_starts or {})
    given += [(f"branch {b}", _start_vector(problem, lam, f"branch start {b!r}"))
              for b, lam in aimed.items()]
    tableau = get_tableau(options.integrator)

    # The step count at λ0, the objective's scale and ε: a problem that fails here is an error.
    weights = named_weights("JP", problem.system.n, problem.system.m)
    try:
        if options.steps is None:
            steps0, _, sweeps = choose_steps(problem, weights, problem.lambda0, tableau,
                                             options.sweep_tol)
        else:
            steps0, sweeps = options.steps, 0
        sw0 = run_sweep(problem, weights, problem.lambda0, steps=steps0, tableau=tableau)
        sweeps += 1
    except ValueError as exc:
        raise ValueError(f"problem {name!r}: {exc}") from None
    if not (math.isfinite(sw0.length) and np.all(np.isfinite(sw0.x_T))):
        raise ValueError(f"problem {name!r}: the sweep at lambda0 is not finite; check x0, "
                         "lambda0 and the system's functions")
    mean_speed = sw0.length / problem.T
    smoothing = (options.smoothing if options.smoothing is not None
                 else SMOOTHING_FACTOR * (mean_speed if mean_speed > 0 else 1.0))

    gram = gram_matrix(problem)
    given += _random_starts(problem, gram, [lam for _, lam in given], random_starts, seed,
                            options.random_scale)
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
            sweeps += outcome.sweeps
            outcomes[obj].append(outcome)
            done += 1
            if progress is not None:
                progress(done, total, outcome)

    branches = _branches(outcomes[objective], objective, options, lower_bound)
    if also:
        branches = [_with_also(b, [(obj, outcomes[obj]) for obj in also]) for b in branches]
    reached = {b.branch for b in branches}
    return OptimalResult(
        problem=name, objective=objective, method=options.method, smoothing=float(smoothing),
        branches=tuple(branches), unreached=tuple(b for b in aimed if b not in reached),
        starts=tuple(outcomes[objective]),
        also_starts=tuple(o for obj in also for o in outcomes[obj]), sweeps=sweeps,
        wall_time=time.perf_counter() - started)


def _start_vector(problem: PlanningProblem, lam, what: str) -> np.ndarray:
    try:
        arr = np.array(lam, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"problem {problem.name!r}: {what} is not a vector of numbers") from None
    if arr.shape != (problem.s,):
        raise ValueError(f"problem {problem.name!r}: {what} must have shape ({problem.s},), "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"problem {problem.name!r}: {what} must be finite, got {arr.tolist()}")
    return arr


def _random_starts(problem: PlanningProblem, gram: np.ndarray, given: list[np.ndarray],
                   count: int, seed: int, random_scale: float | None
                   ) -> list[tuple[str, np.ndarray]]:
    """λ = √(E/s) L⁻ᵀ ξ, ξ ~ N(0, I_s), G = L Lᵀ: E[λᵀ G λ] = E (module docstring)."""
    if count == 0:
        return []
    s, m, T = problem.s, problem.system.m, problem.T
    rng = np.random.default_rng(seed)
    xi = rng.standard_normal((count, s))
    if random_scale is not None:
        energies = np.full(count, random_scale**2 * m * T)  # ∫‖u‖² dt, RMS σ_u per input
    else:
        given_energies = [float(lam @ gram @ lam) for lam in given]
        positive = [e for e in given_energies if e > 0]
        low, high = (min(positive), max(positive)) if positive else (m * T, m * T)
        # log E uniform on [log E_min, log E_max]
        energies = np.exp(rng.uniform(math.log(low), math.log(high), size=count))
    L = np.linalg.cholesky(gram)
    lams = np.linalg.solve(L.T, xi.T).T * np.sqrt(energies / s)[:, None]
    return [(f"random {i}", lams[i].copy()) for i in range(count)]


def _solve_start(problem, objective, label, lam, options, tableau, smoothing, scale,
                 branch_of) -> StartOutcome:
    """Optimise from one start; every failure becomes a status, never an exception."""
    sweeps = 0
    steps = options.steps or 0
    iterations = 0
    weights = named_weights("JP", problem.system.n, problem.system.m)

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
            steps, _, used = choose_steps(problem, weights, lam, tableau, options.sweep_tol,
                                          options.max_steps)
            sweeps += used
    except ValueError as exc:  # not finite at any N, or the accuracy is out of reach
        status = (StartStatus.NON_FINITE if "not finite" in str(exc)
                  else StartStatus.INACCURATE)
        return outcome(status, str(exc), lam)
    current = lam
    for refinement in range(MAX_REFINEMENTS + 1):
        fns = ObjectiveFunctions(problem, objective, steps=steps, tableau=tableau,
                                 smoothing=smoothing)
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
            steps, _, used = refine_steps(problem, weights, current, tableau, options.sweep_tol,
                                          2 * steps, options.max_steps)
            sweeps += used
        except ValueError as exc:
            return outcome(StartStatus.INACCURATE, str(exc), current, fns, fine, estimate)
    reported = _reported(problem, fns, current, fine)
    violation = reported["constraint_violation"]
    if violation > options.constraint_tol:
        return outcome(StartStatus.INFEASIBLE,
                       f"‖e‖ = {violation:.3g} > {options.constraint_tol:g}", current, fns,
                       fine, estimate)
    branch = "all" if branch_of is None else str(branch_of(reported["x_T"].copy()))
    return outcome(StartStatus.CONVERGED, f"‖e‖ = {violation:.3g}, {iterations} iterations, "
                   f"N = {steps}", current, fns, fine, estimate, branch)


def _minimize(fns: ObjectiveFunctions, lam: np.ndarray, options: OptimalOptions, scale: float):
    """scipy.optimize.minimize of J/scale subject to e = 0 from λ."""
    def fun(x):
        return fns.value(x) / scale

    def jac(x):
        return fns.gradient(x) / scale

    if options.method == "SLSQP":
        constraint = {"type": "eq", "fun": fns.constraint, "jac": fns.jacobian}
        return minimize(fun, lam, jac=jac, method="SLSQP", constraints=[constraint],
                        options={"maxiter": options.max_iter, "ftol": options.ftol})
    constraint = NonlinearConstraint(fns.constraint, 0.0, 0.0, jac=fns.jacobian, hess=BFGS())
    with warnings.catch_warnings():
        # BFGS of a linear constraint sees no curvature, which is harmless
        warnings.filterwarnings("ignore", message="delta_grad == 0.0", category=UserWarning)
        return minimize(fun, lam, jac=jac, hess=BFGS(), method="trust-constr",
                        constraints=[constraint],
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


# -- grouping into branches -------------------------------------------------------------------

def _same_minimum(a: StartOutcome, b: StartOutcome, options: OptimalOptions) -> bool:
    """Values within same_value_rtol and λ within same_lambda_rtol (relative, 2-norm)."""
    value_close = abs(a.value - b.value) <= options.same_value_rtol * max(abs(a.value),
                                                                           abs(b.value))
    lam_close = (np.linalg.norm(a.lam - b.lam)
                 <= options.same_lambda_rtol * max(np.linalg.norm(a.lam), np.linalg.norm(b.lam)))
    return bool(value_close and lam_close)


def _branches(outcomes: list[StartOutcome], objective: str, options: OptimalOptions,
              lower_bound: Callable[[str], float] | None) -> list[BranchOptimum]:
    groups: dict[str, list[StartOutcome]] = {}
    for o in outcomes:
        if o.converged:
            groups.setdefault(o.branch, []).append(o)
    result = []
    for branch, members in groups.items():
        members = sorted(members, key=lambda o: o.value)  # stable: ties keep the start order
        representatives: list[StartOutcome] = []
        for o in members:
            if not any(_same_minimum(o, rep, options) for rep in representatives):
                representatives.append(o)
        best = members[0]
        bound = 0.0 if lower_bound is None else float(lower_bound(branch))
        if not math.isfinite(bound):
            raise ValueError(f"lower_bound({branch!r}) is not finite: {bound!r}")
        below = best.length < bound * (1.0 - BOUND_RTOL)
        status = BranchStatus.BELOW_BOUND if below else BranchStatus.OK
        message = (f"{BRANCH_MESSAGE[status]} (length {best.length:.9g}, lower bound "
                   f"{bound:.9g}, from start {best.label!r})")
        result.append(BranchOptimum(
            branch=branch, objective=objective, value=best.value, length=best.length,
            lam=best.lam.copy(), lower_bound=bound, starts=len(members),
            distinct_minima=len(representatives), status=status, message=message,
            constraint_violation=best.constraint_violation, energy=best.energy,
            kinetic=best.kinetic, x_T=best.x_T.copy(), best_start=best.label))
    return sorted(result, key=lambda b: b.value)


def _with_also(branch: BranchOptimum, others: list[tuple[str, list[StartOutcome]]]
               ) -> BranchOptimum:
    found = []
    for obj, outcomes in others:
        members = [o for o in outcomes if o.converged and o.branch == branch.branch]
        if members:
            best = min(members, key=lambda o: o.value)
            found.append(ObjectiveOptimum(objective=obj, value=best.value, length=best.length,
                                          energy=best.energy, kinetic=best.kinetic,
                                          lam=best.lam.copy(), starts=len(members)))
    return dataclasses.replace(branch, also=tuple(found))
