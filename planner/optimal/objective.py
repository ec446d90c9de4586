"""The optimizer's objective J(λ) and constraint e(λ) = 0 with their exact gradients, from one
sweep: J as :mod:`gljmpa.planner.objectives` defines it, and

    e(λ) = k(x_λ(T)) − y_d                     ∂e/∂λ = C(x(T)) Z(T), eq. (5)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..objectives import check_objective, gram_matrix, objective_and_gradient
from ..problem import PlanningProblem
from ..sweep import SweepResult, run_sweep
from ..tableau import Tableau

__all__ = ["NonFiniteSweepError", "ObjectivePoint", "ObjectiveFunctions", "gram_matrix"]


class NonFiniteSweepError(ArithmeticError):
    """A sweep produced a non-finite state, sensitivity, or objective."""


@dataclasses.dataclass(frozen=True)
class ObjectivePoint:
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


class ObjectiveFunctions:
    """J(λ), ∂J/∂λ, e(λ) and ∂e/∂λ of ``objective`` at a fixed step count.

    ObjectivePoints are cached for the last two distinct λ, so the objective, the constraint and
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
        check_objective(objective)
        self.problem, self.objective = problem, objective
        self.steps, self.tableau, self.smoothing = int(steps), tableau, float(smoothing)
        self.gram = gram_matrix(problem)
        self.sweeps = 0
        self._cache: dict[bytes, ObjectivePoint] = {}

    def sweep(self, lam: np.ndarray, steps: int | None = None) -> SweepResult:
        """One sweep at λ (``steps`` defaults to N); raises NonFiniteSweepError."""
        sw = run_sweep(self.problem, None, lam, steps=steps or self.steps,
                       tableau=self.tableau, smoothing=self.smoothing, gradients=True)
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
        return objective_and_gradient(self.objective, lam, sw, self.gram)

    def evaluate(self, lam: np.ndarray) -> ObjectivePoint:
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
        ev = ObjectivePoint(value=float(value), gradient=gradient, constraint=e, jacobian=jac,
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


