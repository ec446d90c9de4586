"""The null space of J in the metric of a Jacobian inverse: the projected gradient of an objective.

The inverse of (13), J# = W⁻¹ Jᵀ M⁻¹ with M = J W⁻¹ Jᵀ, is the W-weighted minimum-norm right
inverse of J; its projector onto the null space of J is P = I − J# J (P² = P, J P = 0, and P is
W-orthogonal: W P = Pᵀ W). The steepest descent of an objective F on the tangent space
{δλ : J δλ = 0} in the metric ‖δλ‖²_W = δλᵀ W δλ is along −g with

    g = P W⁻¹ ∇F = W⁻¹ (∇F − Jᵀ μ),    μ = M⁻¹ J W⁻¹ ∇F                     (descent)

μ being the Lagrange multipliers of e(λ) = 0 that W picks. g = 0 exactly at the first-order
(KKT) points of F on the solution set, and the first-order decrease of F along −g is
∇Fᵀ g = ‖g‖²_W. Computed as :mod:`gljmpa.planner.glji` computes (13): W = L Lᵀ and
J L⁻ᵀ = U Σ Vᵀ give P W⁻¹ = L⁻ᵀ (I − V Vᵀ) L⁻¹.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .glji import SingularStepError, backward_solve_transposed, forward_solve, sigma_min, whitened


@dataclass(frozen=True)
class ProjectedGradient:
    """The projected gradient at one λ.

    g : (s,) array        g = (I − J# J) W⁻¹ ∇F
    norm : float          ‖g‖₂, the first-order optimality measure on the solution set
    decrease : float      ∇Fᵀ g = ‖g‖²_W, the first-order decrease of F along −g
    lagrangian : (s,) array   ∇F − Jᵀ μ = W g
    """

    g: np.ndarray
    norm: float
    decrease: float
    lagrangian: np.ndarray


@numba.njit(cache=True, nogil=True)
def _projected(J, W, gradient):
    """(g, decrease, lagrangian, σ_min/σ_max of J L⁻ᵀ, ok): W = L Lᵀ, J L⁻ᵀ = U Σ Vᵀ,
    g = L⁻ᵀ (I − V Vᵀ) L⁻¹ ∇F; ok is False when W is not positive definite."""
    r = J.shape[0]
    L, K, ok = whitened(J, W)
    if not ok:
        empty = np.zeros(W.shape[0])
        return empty, 0.0, empty.copy(), 0.0, False
    sigma, Vt = np.linalg.svd(K, full_matrices=False)[1:]
    rcond = sigma[r - 1] / sigma[0] if sigma[0] > 0.0 else 0.0
    h = forward_solve(L, gradient)  # L⁻¹ ∇F
    h_null = h - Vt.T @ (Vt @ h)  # (I − V Vᵀ) L⁻¹ ∇F
    g = backward_solve_transposed(L, h_null)  # L⁻ᵀ (I − V Vᵀ) L⁻¹ ∇F
    return g, h_null @ h_null, L @ h_null, rcond, True


def projected_gradient(J: np.ndarray, W: np.ndarray, gradient: np.ndarray,
                       singular_tol: float) -> ProjectedGradient:
    """g = (I − J# J) W⁻¹ ∇F for Jacobian J (r × s), weight matrix W (s × s), ∇F (s,).

    Raises
    ------
    SingularStepError
        W is not positive definite, or σ_min/σ_max of J W^(-1/2) < ``singular_tol`` (the same
        test as the step (13)).
    """
    J = np.ascontiguousarray(J, dtype=float)
    if J.shape[0] > J.shape[1]:
        raise SingularStepError(f"M = J W^-1 J^T is singular: J is {J.shape[0]} x "
                                f"{J.shape[1]}, more outputs than parameters", sigma_min(J))
    g, decrease, lagrangian, rcond, ok = _projected(J, np.ascontiguousarray(W, dtype=float),
                                                    np.ascontiguousarray(gradient, dtype=float))
    if not ok:
        raise SingularStepError("W is not positive definite", sigma_min(J))
    if not rcond >= singular_tol:
        smin = sigma_min(J)
        raise SingularStepError(f"M = J W^-1 J^T is singular: sigma_min(J) = {smin:.3g}, "
                                f"sigma_min/sigma_max of J W^-1/2 = {rcond:.3g} < "
                                f"{singular_tol:g}", smin)
    return ProjectedGradient(g=g, norm=float(np.linalg.norm(g)), decrease=float(decrease),
                             lagrangian=lagrangian)
