"""Butcher tableaus of the explicit Runge–Kutta schemes the sweep can use.

The sweep integrates the augmented system (x, Z, W, ℓ) with a fixed step; W and ℓ are pure
quadratures, so the scheme's weights b give their quadrature rule for free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop853


@dataclass(frozen=True)
class Tableau:
    """Explicit RK scheme: stage matrix a (s × s, strictly lower), weights b, nodes c; order."""

    name: str
    order: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


RK4 = Tableau(
    name="rk4",
    order=4,
    a=np.array([[0.0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]]),
    b=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    c=np.array([0.0, 0.5, 0.5, 1.0]),
)

# The 8th-order propagating scheme of Dormand–Prince DOP853 (12 stages), used with a fixed step.
# Coefficients from scipy, the same ones its adaptive DOP853 uses.
DOP853 = Tableau(
    name="dop853",
    order=8,
    a=np.ascontiguousarray(_dop853.A[: _dop853.N_STAGES, : _dop853.N_STAGES], dtype=float),
    b=np.ascontiguousarray(_dop853.B, dtype=float),
    c=np.ascontiguousarray(_dop853.C[: _dop853.N_STAGES], dtype=float),
)

TABLEAUS = {t.name: t for t in (RK4, DOP853)}


def get_tableau(name: str) -> Tableau:
    try:
        return TABLEAUS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}; choose one of "
                         f"{', '.join(TABLEAUS)}") from None
