"""A motion planning problem: drive the output of system (1) from x0 to y_d at time T."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .basis import FourierBasis
from .checks import finite_vector
from .constraints import Constraints
from .names import MAX_COEFFICIENTS
from .system import ControlAffineSystem


def _vector(value, size: int, what: str) -> np.ndarray:
    arr = finite_vector(value, size, what)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, kw_only=True, eq=False)
class PlanningProblem:
    """Find λ with k(x_λ(T)) = y_d, u = P(t) λ (Sec. II, eq. (2)).

    Parameters
    ----------
    system : ControlAffineSystem
    x0 : (n,) array_like          initial state
    y_d : (r,) array_like         desired output at T
    basis : FourierBasis          control basis; its horizon is T
    lambda0 : (s,) array_like     initial guess λ0 (default: zeros), s = m · basis.size
    name : str                    a short name for reports
    max_coefficients : int        the largest s accepted (default :data:`MAX_COEFFICIENTS`)
    constraints : Constraints, optional   inequality constraints the plan must meet along
                                  [0, T] (:mod:`gljmpa.planner.constraints`); None: none

    Raises
    ------
    ValueError
        Wrong shapes, non-finite values, a basis too small for J (r × s) to have full rank r
        (s < r) or larger than ``max_coefficients``, or a target the system rejects
        (``target_check``).
    """

    system: ControlAffineSystem
    x0: np.ndarray
    y_d: np.ndarray
    basis: FourierBasis
    lambda0: np.ndarray | None = None
    name: str = "problem"
    max_coefficients: int = MAX_COEFFICIENTS
    constraints: Constraints | None = None
    s: int = field(init=False)

    def __post_init__(self) -> None:
        sys_ = self.system
        if not isinstance(sys_, ControlAffineSystem):
            raise TypeError(f"system must be a ControlAffineSystem, got {type(sys_).__name__}")
        set_ = object.__setattr__
        set_(self, "s", sys_.m * self.basis.size)
        if self.s < sys_.r:  # J = C(T) Z(T) is r × s: rank r needs s ≥ r
            raise ValueError(
                f"the basis is too small: s = m * {self.basis.size} = {self.s} coefficients "
                f"cannot steer r = {sys_.r} outputs (the Jacobian J is {sys_.r} x {self.s}, so "
                f"M = J W^-1 J^T is always singular); use more basis functions (harmonics)")
        if self.s > self.max_coefficients:
            raise ValueError(
                f"the basis is too large: s = {self.s} coefficients, above the limit of "
                f"{self.max_coefficients} (W alone would hold {self.s**2:.3g} numbers); raise "
                "max_coefficients (--max-coefficients) if this is meant")
        set_(self, "x0", _vector(self.x0, sys_.n, "x0"))
        set_(self, "y_d", _vector(self.y_d, sys_.r, "target y_d"))
        lam0 = np.zeros(self.s) if self.lambda0 is None else self.lambda0
        set_(self, "lambda0", _vector(lam0, self.s, f"lambda0 (s = m * {self.basis.size})"))
        if sys_.target_check is not None:
            sys_.target_check(self.y_d)
        sys_.check_functions(self.x0)

    def initial_guess(self, lambda0=None) -> np.ndarray:
        """A writable copy of λ0: ``lambda0`` if given (checked), else the problem's."""
        if lambda0 is None:
            return self.lambda0.copy()
        try:
            lam = np.array(lambda0, dtype=float)
        except (TypeError, ValueError):
            lam = np.array([np.nan])
        if lam.shape != (self.s,) or not np.all(np.isfinite(lam)):
            raise ValueError(f"lambda0 must be a finite vector of shape ({self.s},), got "
                             f"shape {lam.shape}")
        return lam

    @property
    def T(self) -> float:
        """Control horizon T."""
        return self.basis.T

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "system": self.system.name,
            "n": self.system.n, "m": self.system.m, "r": self.system.r,
            "params": self.system.params.tolist(),
            "model": None if self.system.model is None else self.system.model.to_dict(),
            "x0": self.x0.tolist(),
            "y_d": self.y_d.tolist(),
            "T": self.T,
            "basis": self.basis.to_dict(),
            "lambda0": self.lambda0.tolist(),
            **({"constraints": self.constraints.source} if self.constraints is not None
               and self.constraints.source is not None else {}),
        }
