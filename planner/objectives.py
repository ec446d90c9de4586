"""What a plan may minimise on its solution set {λ : e(λ) = 0}, with exact gradients.

    "length"   ℓ_ε(λ) = ∫ √(‖x'‖² + ε²) dt     ∂ℓ_ε/∂λ = ∫ (x'/√(‖x'‖² + ε²))ᵀ (A Z + B P) dt
    "energy"   E(λ)   = ∫ ‖u‖² dt = λᵀ G λ     ∂E/∂λ = 2 G λ
    "kinetic"  K(λ)   = ∫ ‖x'‖² dt             ∂K/∂λ = 2 ∫ x'ᵀ (A Z + B P) dt

The length ∫‖x'‖ dt is not differentiable where x' = 0; it is minimised smoothed, with
ε = :data:`SMOOTHING_FACTOR` × (the mean speed at the problem's λ0), and reported unsmoothed.
The length and kinetic gradients come out of the sweep itself (Z's stages are the derivatives of
x's stages), so they are exact for the integrated values; G is the basis' exact Gram matrix.
Both the optimizer (:mod:`gljmpa.planner.optimal`) and the null-space descent
(:mod:`gljmpa.planner.descent`) use these definitions, so that their minima are the same ones.
"""

from __future__ import annotations

import numpy as np

from .names import OBJECTIVES
from .steps import N_MAX, choose_steps
from .sweep import SweepResult, run_sweep

#: Relative smoothing of the length: ε = SMOOTHING_FACTOR · (mean speed at λ0).
SMOOTHING_FACTOR = 1e-4


def check_objective(objective) -> str:
    """``objective`` if it names one of :data:`OBJECTIVES`; a ValueError naming them otherwise."""
    if not isinstance(objective, str) or objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of "
                         f"{', '.join(OBJECTIVES)}")
    return objective


def gram_matrix(problem) -> np.ndarray:
    """G = blockdiag(∫ P_bᵀ P_b dt, …) (m blocks), (s, s): ∫_0^T ‖u‖² dt = λᵀ G λ."""
    return np.kron(np.eye(problem.system.m), problem.basis.gram())


def length_smoothing(problem, length_at_lambda0: float) -> float:
    """ε of the smoothed length: SMOOTHING_FACTOR × (mean speed ℓ(λ0)/T), or × 1 when the
    trajectory of λ0 does not move."""
    mean_speed = length_at_lambda0 / problem.T
    return SMOOTHING_FACTOR * (mean_speed if mean_speed > 0 else 1.0)


def lambda0_sweep(problem, tableau, *, steps: int | None, sweep_tol: float,
                  max_steps: int = N_MAX) -> tuple[int, SweepResult, int]:
    """(N, the sweep, sweeps used): the sweep without weights at the problem's λ0, whose length
    sets ε (:func:`length_smoothing`), with N chosen for ``sweep_tol`` unless ``steps`` is
    given. The optimizer and the descent both take ε from it, so that they minimise the same
    smoothed length."""
    sweeps = 0
    if steps is None:
        steps, _, sweeps = choose_steps(problem, None, problem.lambda0, tableau, sweep_tol,
                                        max_steps)
    return steps, run_sweep(problem, None, problem.lambda0, steps=steps, tableau=tableau), \
        sweeps + 1


def objective_and_gradient(objective: str, lam: np.ndarray, sw: SweepResult,
                           gram: np.ndarray) -> tuple[float, np.ndarray]:
    """(J(λ), ∂J/∂λ) of ``objective`` from a sweep at λ run with ``gradients=True`` (and the
    smoothing ε for the length)."""
    if objective == "length":
        # ℓ_ε = ∫ √(‖x'‖² + ε²) dt,  ∂ℓ_ε/∂λ = ∫ (x'/√(‖x'‖² + ε²))ᵀ (A Z + B P) dt
        return sw.smooth_length, sw.length_grad
    if objective == "kinetic":
        # K = ∫ ‖x'‖² dt,  ∂K/∂λ = 2 ∫ x'ᵀ (A Z + B P) dt
        return sw.kinetic, sw.kinetic_grad
    # E = ∫ ‖P λ‖² dt = λᵀ G λ exactly,  ∂E/∂λ = 2 G λ
    g_lam = gram @ lam
    return float(lam @ g_lam), 2.0 * g_lam


def reported_value(objective: str, lam: np.ndarray, sw: SweepResult, gram: np.ndarray) -> float:
    """The objective as reported: the true (unsmoothed) length ∫‖x'‖ dt, E = λᵀ G λ, or K."""
    if objective == "length":
        return float(sw.length)
    if objective == "kinetic":
        return float(sw.kinetic)
    return float(lam @ gram @ lam)
