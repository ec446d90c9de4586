"""The paper's experiment (Sec. V): the SRC robot from x0 = (0, 0, π/8) to y_d = (0, 0.6, 0)."""

from __future__ import annotations

import numpy as np

from gljmpa.planner.basis import FourierBasis
from gljmpa.planner.problem import MAX_COEFFICIENTS, PlanningProblem

from .paper_values import A3, GAMMA, HARMONICS, NAME, X0, Y_D, T
from .src_model import SRCModel
from .src_params import SRCParameters

__all__ = ["paper_problem", "paper_lambda0", "X0", "Y_D", "T", "A3", "GAMMA", "HARMONICS", "NAME"]


def paper_lambda0(harmonics: int = HARMONICS) -> np.ndarray:
    """λ0 of Sec. V: u1 = u2 = 0.04 sin ωt, i.e. (0, 0.04, 0, 0, 0, 0, 0.04, 0, 0, 0)."""
    size = 2 * harmonics + 1
    lam = np.zeros(2 * size)
    if harmonics >= 1:
        lam[1] = lam[size + 1] = 0.04
    return lam


def paper_problem(*, params: SRCParameters | None = None, a3: float = A3, T: float = T,
                  x0=X0, y_d=Y_D, harmonics: int = HARMONICS, orthonormal: bool = False,
                  lambda0=None, max_coefficients: int = MAX_COEFFICIENTS) -> PlanningProblem:
    """The paper's planning problem; every quantity can be overridden.

    With ``orthonormal=True`` the default λ0 is mapped so that u(t) is the paper's.
    """
    model = SRCModel(params or SRCParameters(), a3)
    if lambda0 is None and 2 * (2 * harmonics + 1) <= max_coefficients:
        basis = FourierBasis(T=T, harmonics=harmonics, orthonormal=orthonormal)
        lambda0 = paper_lambda0(harmonics) / np.tile(basis.scale, 2)
    return model.problem(x0=x0, y_d=y_d, T=T, harmonics=harmonics, orthonormal=orthonormal,
                         lambda0=lambda0, name=NAME, max_coefficients=max_coefficients)
