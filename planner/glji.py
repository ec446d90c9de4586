"""The GLJI step of the parametric GLJMPA, eq. (13).

    M = J W⁻¹ Jᵀ,    Δλ = −γ W⁻¹ Jᵀ M⁻¹ e                                         (13)

Computed stably: with W = L Lᵀ (Cholesky) and K = J L⁻ᵀ = U Σ Vᵀ (thin SVD), M = K Kᵀ and
W⁻¹ Jᵀ M⁻¹ e = L⁻ᵀ V Σ⁻¹ Uᵀ e — the W-weighted minimum-norm solution of J μ = e.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg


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


def sigma_min(J: np.ndarray) -> float:
    """Smallest singular value of J (r × s); 0 when r > s (J cannot have full row rank)."""
    if J.shape[0] > J.shape[1]:
        return 0.0
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def glji_step(J: np.ndarray, W: np.ndarray, e: np.ndarray, gamma: float,
              singular_tol: float) -> GLJIStep:
    """Δλ of (13) for Jacobian J (r × s), weight matrix W (s × s), error e (r,).

    Raises
    ------
    SingularStepError
        W is not positive definite, or σ_min/σ_max of J W^(-1/2) < ``singular_tol``.
    """
    try:
        L = scipy.linalg.cholesky(W, lower=True)
    except np.linalg.LinAlgError:
        raise SingularStepError("W is not positive definite", sigma_min(J)) from None
    Kt = scipy.linalg.solve_triangular(L, J.T, lower=True)  # Kᵀ = L⁻¹ Jᵀ, (s, r)
    U, sigma, Vt = np.linalg.svd(Kt.T, full_matrices=False)  # K = U Σ Vᵀ
    rcond = float(sigma[-1] / sigma[0]) if sigma[0] > 0 else 0.0
    if J.shape[0] > J.shape[1] or not rcond >= singular_tol:
        smin = sigma_min(J)
        raise SingularStepError(
            f"M = J W^-1 J^T is singular: sigma_min(J) = {smin:.3g}, "
            f"sigma_min/sigma_max of J W^-1/2 = {rcond:.3g} < {singular_tol:g}", smin)
    direction = scipy.linalg.solve_triangular(L.T, Vt.T @ ((U.T @ e) / sigma), lower=False)
    return GLJIStep(delta=-gamma * direction, rcond=rcond)
