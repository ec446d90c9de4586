"""Options of the shortest-trajectory optimizer, and the objectives it knows."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..names import INTEGRATORS, N_MIN, OBJECTIVES, OPTIMIZERS

__all__ = ["OptimalOptions", "OBJECTIVES", "OPTIMIZERS", "is_number", "check_count"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class OptimalOptions:
    """Numerical options of :func:`optimize`; keyword-only, validated on construction."""

    optimizer: str = "SLSQP"  # "SLSQP" or "trust-constr" (scipy.optimize.minimize)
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
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer {self.optimizer!r}; choose one of "
                             f"{', '.join(OPTIMIZERS)}")
        if self.smoothing is not None and not (is_number(self.smoothing)
                                               and self.smoothing >= 0):
            raise ValueError(f"smoothing ε must be a finite number >= 0, got "
                             f"{self.smoothing!r}")
        for name in ("constraint_tol", "ftol", "sweep_tol", "same_value_rtol",
                     "same_lambda_rtol"):
            value = getattr(self, name)
            if not (is_number(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if self.random_scale is not None and not (is_number(self.random_scale)
                                                  and self.random_scale > 0):
            raise ValueError(f"random_scale must be a finite number > 0, got "
                             f"{self.random_scale!r}")
        check_count("max_iter", self.max_iter, 1)
        check_count("max_steps", self.max_steps, N_MIN)
        if self.steps is not None:
            check_count("steps", self.steps, 1)
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {self.integrator!r}; choose one of "
                             f"{', '.join(INTEGRATORS)}")


def is_number(value) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float | np.floating)
            and math.isfinite(value))


def check_count(name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


