"""Butcher tableaus of the explicit Runge–Kutta schemes the sweep can use.

The sweep integrates the augmented system (x, Z, W, ℓ) with a fixed step; W and ℓ are pure
quadratures, so the scheme's weights b give their quadrature rule for free.
"""

from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .names import INTEGRATORS

_COEFFICIENTS = "scipy.integrate._ivp.dop853_coefficients"


def _scipy_dop853():
    """scipy's module of DOP853 coefficients (plain numpy constants), loaded on its own:
    importing it by name runs scipy.integrate's ``__init__``, which loads scipy.special,
    scipy.optimize and scipy.sparse (~0.3 s at every start of gljmpa)."""
    if _COEFFICIENTS in sys.modules:
        return sys.modules[_COEFFICIENTS]
    scipy = importlib.util.find_spec("scipy")
    path = Path(scipy.origin).parent / "integrate" / "_ivp" / "dop853_coefficients.py"
    spec = importlib.util.spec_from_file_location(_COEFFICIENTS, path)
    if spec is None or not path.is_file():  # another layout of scipy: the ordinary import
        return importlib.import_module(_COEFFICIENTS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dop853 = _scipy_dop853()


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

TABLEAUS = {t.name: t for t in (DOP853, RK4)}
assert tuple(TABLEAUS) == INTEGRATORS


def get_tableau(name: str) -> Tableau:
    try:
        return TABLEAUS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r}; choose one of "
                         f"{', '.join(TABLEAUS)}") from None
