"""The GLJI step of the parametric GLJMPA, eq. (13).

    M = J W⁻¹ Jᵀ,    Δλ = −γ W⁻¹ Jᵀ M⁻¹ e                                         (13)

Computed stably: with W = L Lᵀ (Cholesky) and K = J L⁻ᵀ = U Σ Vᵀ (thin SVD), M = K Kᵀ and
W⁻¹ Jᵀ M⁻¹ e = L⁻ᵀ V Σ⁻¹ Uᵀ e — the W-weighted minimum-norm solution of J μ = e.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np


class SingularStepError(Exception):
    """M = J W⁻¹ Jᵀ (or W itself) is singular or too ill-conditioned to invert."""

    def __init__(self, message: str, sigma_min: float):
        super().__init__(message)
        self.sigma_min = sigma_min


@dataclass(frozen=True)
class GLJIStep:
    """One step of (13).

    Attributes
    ----------
    delta : (s,) array   Δλ = −γ W⁻¹ Jᵀ M⁻¹ e
    rcond : float        σ_min/σ_max of K = J W^(-1/2); cond(M) = rcond⁻²
    """

    delta: np.ndarray
    rcond: float


@numba.njit(cache=True, nogil=True)
def _singular_values(J):
    return np.linalg.svd(np.ascontiguousarray(J), full_matrices=False)[1]


def sigma_min(J: np.ndarray) -> float:
    """Smallest singular value of J (r × s); 0 when r > s (J cannot have full row rank)."""
    if J.shape[0] > J.shape[1]:
        return 0.0
    return float(_singular_values(np.asarray(J, dtype=float))[-1])


@numba.njit(cache=True, nogil=True)
def forward_solve(L, b):
    """L⁻¹ b for lower-triangular L (forward substitution, summed in order)."""
    s = b.size
    x = np.empty(s)
    for i in range(s):
        acc = b[i]
        for q in range(i):
            acc -= L[i, q] * x[q]
        x[i] = acc / L[i, i]
    return x


@numba.njit(cache=True, nogil=True)
def backward_solve_transposed(L, y):
    """L⁻ᵀ y for lower-triangular L (back substitution, summed in order)."""
    s = y.size
    x = np.zeros(s)
    for i in range(s - 1, -1, -1):
        acc = y[i]
        for q in range(i + 1, s):
            acc -= L[q, i] * x[q]
        x[i] = acc / L[i, i]
    return x


@numba.njit(cache=True, nogil=True)
def whitened(J, W):
    """(L, K, ok): the Cholesky factor W = L Lᵀ and K = J L⁻ᵀ; ok is False when W is not
    positive definite (then L and K are meaningless)."""
    s = W.shape[0]
    r = J.shape[0]
    L = np.zeros((s, s))
    K = np.empty((r, s))
    for j in range(s):  # Cholesky W = L Lᵀ
        d = W[j, j]
        for q in range(j):
            d -= L[j, q] * L[j, q]
        if not d > 0.0:
            return L, K, False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, s):
            acc = W[i, j]
            for q in range(j):
                acc -= L[i, q] * L[j, q]
            L[i, j] = acc / L[j, j]
    for row in range(r):  # K = J L⁻ᵀ, i.e. Kᵀ = L⁻¹ Jᵀ (forward substitution per row of J)
        K[row, :] = forward_solve(L, J[row])
    return L, K, True


@numba.njit(cache=True, nogil=True)
def glji_direction(J, W, e):
    """W⁻¹ Jᵀ M⁻¹ e = L⁻ᵀ V Σ⁻¹ Uᵀ e with W = L Lᵀ and J L⁻ᵀ = U Σ Vᵀ (13); r ≤ s.

    Returns (direction (s,), σ_min/σ_max of J L⁻ᵀ, ok); ok is False when W is not positive
    definite (then the other values are meaningless).
    """
    s = W.shape[0]
    r = J.shape[0]
    direction = np.zeros(s)
    L, K, ok = whitened(J, W)
    if not ok:
        return direction, 0.0, False
    U, sigma, Vt = np.linalg.svd(K, full_matrices=False)
    rcond = sigma[r - 1] / sigma[0] if sigma[0] > 0.0 else 0.0
    if not rcond > 0.0:
        return direction, rcond, True
    y = Vt.T @ ((U.T @ e) / sigma)  # V Σ⁻¹ Uᵀ e, (s,)
    return backward_solve_transposed(L, y), rcond, True  # L⁻ᵀ y


def glji_step(J: np.ndarray, W: np.ndarray, e: np.ndarray, gamma: float,
              singular_tol: float) -> GLJIStep:
    """Δλ of (13) for Jacobian J (r × s), weight matrix W (s × s), error e (r,).

    Raises
    ------
    SingularStepError
        W is not positive definite, or σ_min/σ_max of J W^(-1/2) < ``singular_tol``.
    """
    J = np.ascontiguousarray(J, dtype=float)
    if J.shape[0] > J.shape[1]:
        smin = sigma_min(J)
        raise SingularStepError(
            f"M = J W^-1 J^T is singular: J is {J.shape[0]} x {J.shape[1]}, more outputs than "
            f"parameters (sigma_min(J) = {smin:.3g})", smin)
    direction, rcond, ok = glji_direction(J, np.ascontiguousarray(W, dtype=float),
                                          np.ascontiguousarray(e, dtype=float))
    if not ok:
        raise SingularStepError("W is not positive definite", sigma_min(J))
    if not rcond >= singular_tol:
        smin = sigma_min(J)
        raise SingularStepError(
            f"M = J W^-1 J^T is singular: sigma_min(J) = {smin:.3g}, "
            f"sigma_min/sigma_max of J W^-1/2 = {rcond:.3g} < {singular_tol:g}", smin)
    return GLJIStep(delta=-gamma * direction, rcond=float(rcond))
