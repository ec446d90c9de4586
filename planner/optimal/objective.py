"""The objective J(λ), the constraint e(λ) = 0 and their exact gradients, from one sweep.

    "length"   ℓ_ε(λ) = ∫ √(‖x'‖² + ε²) dt     ∂ℓ_ε/∂λ = ∫ (x'/√(‖x'‖² + ε²))ᵀ (A Z + B P) dt
    "energy"   E(λ)   = ∫ ‖u‖² dt = λᵀ G λ     ∂E/∂λ = 2 G λ
    "kinetic"  K(λ)   = ∫ ‖x'‖² dt             ∂K/∂λ = 2 ∫ x'ᵀ (A Z + B P) dt
    e(λ) = k(x_λ(T)) − y_d                     ∂e/∂λ = C(x(T)) Z(T), eq. (5)

The length and kinetic gradients come out of the sweep itself (Z's stages are the derivatives
of x's stages), so they are exact for the integrated values.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..problem import PlanningProblem
from ..sweep import SweepResult, run_sweep
from ..tableau import Tableau
from .options import OBJECTIVES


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


def gram_matrix(problem: PlanningProblem) -> np.ndarray:
    """G = blockdiag(∫ P_bᵀ P_b dt, …) (m blocks), (s, s): ∫_0^T ‖u‖² dt = λᵀ G λ."""
    return np.kron(np.eye(problem.system.m), problem.basis.gram())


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
        if objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {objective!r}; choose one of "
                             f"{', '.join(OBJECTIVES)}")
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
        if self.objective == "length":
            # ℓ_ε = ∫ √(‖x'‖² + ε²) dt,  ∂ℓ_ε/∂λ = ∫ (x'/√(‖x'‖² + ε²))ᵀ (A Z + B P) dt
            return sw.smooth_length, sw.length_grad
        if self.objective == "kinetic":
            # K = ∫ ‖x'‖² dt,  ∂K/∂λ = 2 ∫ x'ᵀ (A Z + B P) dt
            return sw.kinetic, sw.kinetic_grad
        # E = ∫ ‖P λ‖² dt = λᵀ G λ exactly,  ∂E/∂λ = 2 G λ
        G_lam = self.gram @ lam
        return float(lam @ G_lam), 2.0 * G_lam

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


