"""Options of the GLJMPA iteration (13)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .names import INTEGRATORS, OBJECTIVES


def _positive(name: str, value, *, upper: float | None = None, closed: bool = True) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if upper is not None and (value > upper if closed else value >= upper):
        raise ValueError(f"{name} must be {'<=' if closed else '<'} {upper}, got {value!r}")


def _count(name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class PlanOptions:
    """Options of :func:`~gljmpa.planner.plan` and :func:`~gljmpa.planner.plan_flow`; keyword-only,
    validated on construction.

    Unknown options are a ``TypeError`` (dataclass constructor).
    """

    gamma: float = 0.02  # γ of (13), the error decay rate per iteration; in (0, 1]
    tol: float = 1e-6  # stop, converged, when ‖e‖₂ <= tol; > 0 (docs/conventions.md §3)
    max_iter: int = 10_000  # iteration cap; >= 0 (0: evaluate λ0 only)
    integrator: str = "dop853"  # fixed-step RK scheme of the sweep: "dop853" (order 8) or "rk4"
    steps: int | None = None  # fixed steps N on [0, T]; None: chosen to meet sweep_tol
    sweep_tol: float = 1e-10  # target absolute error of x(T), Z(T) when steps is None; > 0
    max_steps: int = 2**16  # cap of the chosen step count; reaching it stops as INACCURATE
    singular_tol: float = 1e-9  # singular when σ_min/σ_max of J W^(-1/2) < this; in (0, 1)
    divergence: float = 1e3  # diverged when ‖e‖ > divergence · max(‖e0‖, tol); > 1
    samples: int = 201  # points of the returned trajectory grid; >= 2
    loop: str = "compiled"  # Euler: "compiled" (whole iteration in numba) or "python" (same)
    # Null-space descent after ‖e‖ <= tol (gljmpa.planner.descent); None: the plain plan
    objective: str | None = None  # "length" (∫‖x'‖), "energy" (∫‖u‖²), "kinetic" (∫‖x'‖²)
    eta: float = 1.0  # the descent's gain: its first trial step is −η g; > 0 (a line search)
    objective_tol: float = 1e-6  # stop, converged, when also ‖g‖₂ <= this; > 0
    max_descent: int = 500  # descent steps at most; reaching it stops as STALLED; >= 1
    smoothing: float | None = None  # ε of the length, >= 0; None: 1e-4 × mean speed at λ0

    def __post_init__(self) -> None:
        _positive("gamma", self.gamma, upper=1.0)
        _positive("tol", self.tol)
        _count("max_iter", self.max_iter, 0)
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got "
                             f"{self.integrator!r}")
        if self.steps is not None:
            _count("steps", self.steps, 1)
        _positive("sweep_tol", self.sweep_tol)
        _count("max_steps", self.max_steps, 8)
        if self.steps is not None and self.steps > self.max_steps:
            raise ValueError(f"steps = {self.steps} exceeds max_steps = {self.max_steps}; raise "
                             "max_steps (--max-steps) if this is meant")
        _positive("singular_tol", self.singular_tol, upper=1.0, closed=False)
        _positive("divergence", self.divergence)
        if self.divergence <= 1:
            raise ValueError(f"divergence must be > 1, got {self.divergence!r}")
        _count("samples", self.samples, 2)
        if self.loop not in ("compiled", "python"):
            raise ValueError(f"loop must be 'compiled' or 'python', got {self.loop!r}")
        if self.objective is not None and self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; choose one of "
                             f"{', '.join(OBJECTIVES)} (or None for the plain plan)")
        _positive("eta", self.eta)
        _positive("objective_tol", self.objective_tol)
        _count("max_descent", self.max_descent, 1)
        if self.smoothing is not None and (isinstance(self.smoothing, bool) or not isinstance(
                self.smoothing, int | float) or not math.isfinite(self.smoothing)
                or self.smoothing < 0):
            raise ValueError(f"smoothing must be a finite number >= 0, got {self.smoothing!r}")
        if self.sweep_tol >= self.tol:
            raise ValueError(f"sweep_tol ({self.sweep_tol:g}) must be below tol ({self.tol:g}): "
                             "the integration error would hide the planning error")
