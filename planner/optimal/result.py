"""What the optimizer returns: per start, per branch, and in all."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np


class StartStatus(enum.Enum):
    CONVERGED = "converged"
    NOT_CONVERGED = "not_converged"
    INFEASIBLE = "infeasible"
    NON_FINITE = "non_finite"
    INACCURATE = "inaccurate"


START_MESSAGE = {
    StartStatus.CONVERGED: "converged: optimiser success and ‖e‖ <= constraint_tol",
    StartStatus.NOT_CONVERGED: "the optimiser did not report success",
    StartStatus.INFEASIBLE: "the optimiser stopped with ‖e‖ > constraint_tol, or with the "
                            "problem's limits broken between the samples",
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
    branch : str or None      branch_of(x(T)) when converged: the branch the start ended in
    iterations : int          optimiser iterations (all step-count rounds)
    sweeps : int              sweeps used by this start
    steps : int               sweep steps N at the end
    integration_error : float or None   step-doubling estimate at ``lam`` (N against 2N)
    aim : str or None         the branch the start aimed at (a branch start's, or given in
                              ``aims``); None when it aimed at none. Where it ended is
                              ``branch``, which need not be ``aim``.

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
    aim: str | None = None

    @property
    def converged(self) -> bool:
        return self.status is StartStatus.CONVERGED

    @property
    def strayed(self) -> bool:
        """Converged in another branch than the one it aimed at."""
        return self.converged and self.aim is not None and self.branch != self.aim

    def to_dict(self) -> dict:
        return {
            "label": self.label, "objective": self.objective, "status": self.status.value,
            "message": self.message, "aim": self.aim, "branch": self.branch,
            "value": self.value,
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
    starts : int              converged starts that ended in this branch (the only ones the
                              best and the minima are taken from, wherever they aimed)
    distinct_minima : int     distinct local minima among them (see the module docstring)
    status : BranchStatus
    message : str
    constraint_violation : float   ‖k(x(T)) − y_d‖₂ of the best
    energy : float            ∫‖u‖² dt of the best
    kinetic : float           ∫‖x'‖² dt of the best
    x_T : (n,) array          x(T) of the best
    best_start : str          label of the start that found the best
    also : tuple of ObjectiveOptimum   other objectives' best minima here (``also=``)
    aimed : int               starts aimed at this branch
    strayed : int             of those, the converged ones that ended in another branch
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
    aimed: int = 0
    strayed: int = 0

    def to_dict(self) -> dict:
        return {
            "branch": self.branch, "length": self.length, "lambda": self.lam.tolist(),
            "lower_bound": self.lower_bound, "starts": self.starts,
            "distinct_minima": self.distinct_minima, "objective": self.objective,
            "value": self.value, "energy": self.energy, "kinetic": self.kinetic,
            "constraint_violation": self.constraint_violation, "x_T": self.x_T.tolist(),
            "best_start": self.best_start, "aimed": self.aimed, "strayed": self.strayed,
            "status": self.status.value,
            "message": self.message, "also": {o.objective: o.to_dict() for o in self.also},
        }


@dataclasses.dataclass(frozen=True)
class OptimalResult:
    """What :func:`optimize` returns.

    Attributes
    ----------
    problem : str                 the problem's name
    objective : str
    optimizer : str               the scipy optimiser
    smoothing : float             ε used for the length
    branches : tuple of BranchOptimum   reached branches, best first
    unreached : tuple of str      branches some start aimed at (``branch_starts``, ``aims``)
                                  that no converged start ended in
    starts : tuple of StartOutcome      every start of ``objective``, in the order tried
    also_starts : tuple of StartOutcome every start of the ``also`` objectives
    sweeps : int                  sweeps integrated in all
    wall_time : float             seconds
    """

    problem: str
    objective: str
    optimizer: str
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
    def strays(self) -> tuple[StartOutcome, ...]:
        """Converged starts of ``objective`` that ended in another branch than they aimed at
        (counted in the branch they ended in, never in the one they aimed at)."""
        return tuple(o for o in self.starts if o.strayed)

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
            "problem": self.problem, "objective": self.objective, "optimizer": self.optimizer,
            "smoothing": self.smoothing, "unreached": list(self.unreached),
            "failed_starts": self.failed, "sweeps": self.sweeps, "wall_time": self.wall_time,
            "starts": [o.to_dict() for o in self.starts],
            "also_starts": [o.to_dict() for o in self.also_starts],
        }


