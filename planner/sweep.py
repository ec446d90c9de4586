"""The sweep: x, Z, W and the trajectory length integrated together in one pass.

At fixed λ, from t = 0 to T::

    x' = f(x) + g(x) P λ                          x(0) = x0          (1), (11)
    Z' = A(t) Z + B(t) P                          Z(0) = 0  (n × s)   (4), Z_λ of Sec. III
    W' = [Z; P]ᵀ [[Q, S], [Sᵀ, R]] [Z; P]         W(0) = 0  (s × s)   W_λ of Sec. III
    ℓ' = ‖x'‖                                     ℓ(0) = 0            length l_θ of Fig. 5
    E' = ‖u‖²                                     E(0) = 0            control energy

with A = ∂(f + g u)/∂x and B = g(x) (eq. (3)). The kernel (:mod:`gljmpa.planner.kernel_template`,
instantiated per system and cached on disk by :mod:`gljmpa.planner.kernels`) is compiled by
numba and calls the system's compiled functions directly; a fixed-step explicit Runge–Kutta
scheme (a tableau of :mod:`gljmpa.planner.tableau`) advances all of it. W, ℓ, E are
quadratures, so they use the scheme's weights b at its stages. Without weights (``None``) W is
skipped: the optimizer, the reference motion of a replay and the trajectory need none.

Notation (shapes; time-major for sampled trajectories)::

    n, m, r   state, control, output dimensions       x : (n,)   u : (m,)   y : (r,)
    nb        basis functions per input (p + 1)        s = m · nb
    λ : (s,)  input-major, λ[i·nb + k] ↔ (u_i, φ_k)
    Z : (n, s)   W : (s, s)   xs : (N + 1, n)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .kernels import kernels_for
from .tableau import Tableau
from .weights import LagrangianWeights, WeightKind


@dataclass(frozen=True)
class SweepResult:
    """End values of one sweep at fixed λ.

    Attributes
    ----------
    x_T : (n,) array       state x(T)
    Z_T : (n, s) array     sensitivity Z(T) = ∂x(T)/∂λ (zeros when not computed)
    W : (s, s) array       weight matrix W_λ (zeros when not computed)
    length : float         trajectory length ∫‖x'‖ dt
    energy : float         control energy ∫‖u‖² dt
    steps : int            number of fixed steps N
    xs : (N + 1, n) array or None   states at t_k = k T / N when recorded
    Zs : (N + 1, n, s) array or None   sensitivities Z(t_k) when recorded too
    smooth_length : float  ∫ √(‖x'‖² + ε²) dt, the length smoothed near zero speed (ε ≥ 0)
    length_grad : (s,) array   ∂ smooth_length/∂λ = ∫ (x'/√(‖x'‖² + ε²))ᵀ (A Z + B P) dt
    kinetic : float        ∫ ‖x'‖² dt
    kinetic_grad : (s,) array  ∂ kinetic/∂λ = 2 ∫ x'ᵀ (A Z + B P) dt

    The gradients are those of the discrete sweep (Z's stages are the derivatives of x's
    stages), so they are exact for the integrated values; zeros when sensitivities are off.
    """

    x_T: np.ndarray
    Z_T: np.ndarray
    W: np.ndarray
    length: float
    energy: float
    steps: int
    xs: np.ndarray | None = None
    smooth_length: float = math.nan
    length_grad: np.ndarray | None = None
    kinetic: float = math.nan
    kinetic_grad: np.ndarray | None = None
    Zs: np.ndarray | None = None


def zero_blocks(omega: np.ndarray, n: int) -> tuple[bool, bool]:
    """Whether the Q and the S block of a constant Ω are zero (the sweep skips them)."""
    return bool(not np.any(omega[:n, :n])), bool(not np.any(omega[:n, n:]))


def run_sweep(problem, weights: LagrangianWeights | None, lam: np.ndarray, *, steps: int,
              tableau: Tableau, sensitivities: bool = True, record: bool = False,
              smoothing: float = 0.0, gradients: bool = False,
              record_sensitivities: bool = False) -> SweepResult:
    """Integrate the sweep for ``problem`` (a :class:`~gljmpa.planner.problem.PlanningProblem`)
    at λ.

    ``weights`` None skips W (returned as zeros). ``smoothing`` is the ε of the smoothed length
    ∫ √(‖x'‖² + ε²) dt (≥ 0); ``gradients`` computes ``length_grad`` and ``kinetic_grad``
    (zeros otherwise; the optimizer needs them, the iteration does not). ``record`` keeps
    x(t_k), and with ``record_sensitivities`` Z(t_k) too (the constraints' samples).

    Raises
    ------
    ValueError
        State- or time-dependent weights are inadmissible somewhere on [0, T] (the message
        names the condition, the eigenvalue and the time).
    """
    system = problem.system
    basis = problem.basis
    lam = np.array(lam, dtype=float)  # a writable copy: read-only arrays are another numba type
    xs = np.empty((steps + 1 if record else 1, system.n))
    keep_z = record and record_sensitivities and sensitivities
    Zs = np.empty((steps + 1 if keep_z else 0, system.n, system.m * basis.size))
    kind = WeightKind.NONE if weights is None else weights.kind
    omega = (weights.omega if kind == WeightKind.CONSTANT
             else np.zeros((system.n + system.m,) * 2))
    alpha = 1.0 if weights is None else float(weights.alpha)
    if not (math.isfinite(smoothing) and smoothing >= 0.0):
        raise ValueError(f"smoothing must be finite and >= 0, got {smoothing!r}")
    (x_T, Z_T, W, length, energy, adm, smooth, smooth_grad, kinetic,
     kinetic_grad) = kernels_for(system, basis, weights).sweep_recorded(
        system.params, basis.kernel_params, lam, problem.x0, problem.T, int(steps),
        tableau.a, tableau.b, tableau.c, int(kind), omega, alpha, sensitivities, record, xs,
        Zs, float(smoothing), bool(gradients), *zero_blocks(omega, system.n),
        np.empty((0, basis.size)))
    if sensitivities and kind == WeightKind.FUNCTION:
        _raise_if_inadmissible(weights, adm)
    return SweepResult(x_T=x_T, Z_T=Z_T, W=W, length=float(length), energy=float(energy),
                       steps=int(steps), xs=xs if record else None,
                       smooth_length=float(smooth), length_grad=smooth_grad,
                       kinetic=float(kinetic), kinetic_grad=kinetic_grad,
                       Zs=Zs if keep_z else None)


def _raise_if_inadmissible(weights: LagrangianWeights, adm: np.ndarray) -> None:
    from .weights import ADMISSIBILITY_RTOL

    slack = ADMISSIBILITY_RTOL
    name = weights.name
    if adm[6] > slack:
        raise ValueError(f"inadmissible weights {name!r} along the sweep: Q or R is not symmetric "
                         f"(max asymmetry {adm[6]:.3g})")
    if adm[0] < -slack:
        raise ValueError(f"inadmissible weights {name!r} along the sweep: Q >= 0 fails, smallest "
                         f"eigenvalue of Q is {adm[0]:.6g} at t = {adm[1]:.6g}")
    if adm[2] <= slack:
        raise ValueError(f"inadmissible weights {name!r} along the sweep: R > 0 fails, smallest "
                         f"eigenvalue of R is {adm[2]:.6g} at t = {adm[3]:.6g}")
    if adm[4] < -slack:
        raise ValueError(f"inadmissible weights {name!r} along the sweep: Q - S R^-1 S^T >= 0 "
                         f"fails, smallest eigenvalue is {adm[4]:.6g} at t = {adm[5]:.6g}")
