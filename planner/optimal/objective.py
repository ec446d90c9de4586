"""The optimizer's objective J(λ) and constraint e(λ) = 0 with their exact gradients, from one
sweep: J as :mod:`gljmpa.planner.objectives` defines it, and

    e(λ) = k(x_λ(T)) − y_d                     ∂e/∂λ = C(x(T)) Z(T), eq. (5)

With the problem's inequality constraints (``problem.constraints``: joint ranges, rates,
clearance) also g(λ) ≥ 0, every row's margin at every sample of the same sweep kept at its δ
(:func:`gljmpa.planner.constraints.margin_rows`), with ∂g/∂λ exact through the recorded Z(t_k);
the sweep then has at least :data:`~gljmpa.planner.constraints.MIN_SAMPLES` steps.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..constraints import MIN_SAMPLES, margin_rows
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
    inequality : (q,) array or None         g(λ) ≥ 0 (module docstring); None without
    inequality_jacobian : (q, s) array or None   ∂g/∂λ
    """

    value: float
    gradient: np.ndarray
    constraint: np.ndarray
    jacobian: np.ndarray
    sweep: SweepResult
    inequality: np.ndarray | None = None
    inequality_jacobian: np.ndarray | None = None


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
        c = problem.constraints
        self.limits = c if c is not None and not c.empty else None  # g(λ) ≥ 0, or none
        if self.limits is not None:
            self.steps = max(self.steps, MIN_SAMPLES)
        self.sweeps = 0
        self._cache: dict[bytes, ObjectivePoint] = {}

    def sweep(self, lam: np.ndarray, steps: int | None = None) -> SweepResult:
        """One sweep at λ (``steps`` defaults to N); raises NonFiniteSweepError."""
        keep = self.limits is not None
        sw = run_sweep(self.problem, None, lam, steps=steps or self.steps,
                       tableau=self.tableau, smoothing=self.smoothing, gradients=True,
                       record=keep, record_sensitivities=keep)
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
        g = dg = None
        if self.limits is not None:
            g, dg = margin_rows(self.limits, self.problem, lam, sw.xs, sw.Zs)
        ev = ObjectivePoint(value=float(value), gradient=gradient, constraint=e, jacobian=jac,
                            sweep=sw, inequality=g, inequality_jacobian=dg)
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

    def inequality(self, lam: np.ndarray) -> np.ndarray:
        return self.evaluate(lam).inequality.copy()

    def inequality_jacobian(self, lam: np.ndarray) -> np.ndarray:
        return self.evaluate(lam).inequality_jacobian.copy()


