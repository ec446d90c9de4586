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

import numpy as np
from scipy.linalg import solve_triangular

from .glji import SingularStepError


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


def projected_gradient(J: np.ndarray, W: np.ndarray, gradient: np.ndarray,
                       singular_tol: float) -> ProjectedGradient:
    """g = (I − J# J) W⁻¹ ∇F for Jacobian J (r × s), weight matrix W (s × s), ∇F (s,).

    Raises
    ------
    SingularStepError
        W is not positive definite, or σ_min/σ_max of J W^(-1/2) < ``singular_tol`` (the same
        test as the step (13)).
    """
    try:
        L = np.linalg.cholesky(W)
    except np.linalg.LinAlgError:
        raise SingularStepError("W is not positive definite", 0.0) from None
    K = solve_triangular(L, J.T, lower=True).T  # K = J L⁻ᵀ
    _, sigma, Vt = np.linalg.svd(K, full_matrices=False)
    rcond = sigma[-1] / sigma[0] if sigma[0] > 0 else 0.0
    if J.shape[0] > J.shape[1] or not rcond >= singular_tol:
        raise SingularStepError(f"M = J W^-1 J^T is singular: sigma_min/sigma_max of J W^-1/2 = "
                                f"{rcond:.3g} < {singular_tol:g}", float(sigma[-1]))
    h = solve_triangular(L, gradient, lower=True)  # L⁻¹ ∇F
    h_null = h - Vt.T @ (Vt @ h)  # (I − V Vᵀ) L⁻¹ ∇F
    g = solve_triangular(L.T, h_null, lower=False)  # L⁻ᵀ (I − V Vᵀ) L⁻¹ ∇F = P W⁻¹ ∇F
    return ProjectedGradient(g=g, norm=float(np.linalg.norm(g)),
                             decrease=float(h_null @ h_null), lagrangian=L @ h_null)
