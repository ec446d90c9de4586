"""The sweep: x, Z, W and the trajectory length integrated together in one pass (NOTES.md).

At fixed λ, from t = 0 to T::

    x' = f(x) + g(x) P λ                          x(0) = x0          (1), (11)
    Z' = A(t) Z + B(t) P                          Z(0) = 0  (n × s)   (4), Z_λ of Sec. III
    W' = [Z; P]ᵀ [[Q, S], [Sᵀ, R]] [Z; P]         W(0) = 0  (s × s)   W_λ of Sec. III
    ℓ' = ‖x'‖                                     ℓ(0) = 0            length l_θ of Fig. 5
    E' = ‖u‖²                                     E(0) = 0            control energy

with A = ∂(f + g u)/∂x and B = g(x) (eq. (3)). The kernel is compiled by numba and calls the
system's compiled functions directly; a fixed-step explicit Runge–Kutta scheme (a tableau of
:mod:`planner.tableau`) advances all of it. W, ℓ, E are quadratures, so they use the scheme's
weights b at its stages.

Notation (shapes; time-major for sampled trajectories)::

    n, m, r   state, control, output dimensions       x : (n,)   u : (m,)   y : (r,)
    nb        basis functions per input (p + 1)        s = m · nb
    λ : (s,)  input-major, λ[i·nb + k] ↔ (u_i, φ_k)
    Z : (n, s)   W : (s, s)   xs : (N + 1, n)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .tableau import Tableau
from .weights import LagrangianWeights, WeightKind


# Not cache=True: the kernel takes compiled functions as arguments, whose numba types are not
# stable across processes, so disk-cache entries never match and only accumulate.
@numba.njit
def _sweep_kernel(f, g, dfgu, p, basis, basis_params, nb, lam, x0, T, N, a, b, c,
                  wkind, omega, wupdate, with_sens, record, xs, eps):
    n = x0.size
    s = lam.size
    m = s // nb
    stages = b.size
    h = T / N
    x = x0.copy()
    Z = np.zeros((n, s))
    W = np.zeros((s, s))
    length = 0.0
    energy = 0.0
    smooth = 0.0  # ∫ √(‖x'‖² + ε²) dt
    kinetic = 0.0  # ∫ ‖x'‖² dt
    smooth_grad = np.zeros(s)
    kinetic_grad = np.zeros(s)
    kx = np.zeros((stages, n))
    kZ = np.zeros((stages, n, s))
    xi = np.empty(n)
    Zi = np.empty((n, s))
    Zdot = np.empty((n, s))
    phi = np.empty(nb)
    u = np.empty(m)
    nm = n + m
    Om = np.zeros((nm, nm))
    OY = np.empty((nm, s))
    adm = np.array([np.inf, 0.0, np.inf, 0.0, np.inf, 0.0, 0.0])
    if wkind == 0:
        Om[:, :] = omega
    if record:
        xs[0, :] = x
    for step in range(N):
        t = step * h
        for i in range(stages):
            ti = t + c[i] * h
            # stage state x_i = x + h Σ_j a_ij k_j (and the same for Z)
            for q in range(n):
                acc = x[q]
                for j in range(i):
                    acc += h * a[i, j] * kx[j, q]
                xi[q] = acc
            if with_sens:
                for q in range(n):
                    for col in range(s):
                        acc = Z[q, col]
                        for j in range(i):
                            acc += h * a[i, j] * kZ[j, q, col]
                        Zi[q, col] = acc
            # u = P(t_i) λ  (11)
            basis(ti, basis_params, phi)
            usq = 0.0
            for k in range(m):
                acc = 0.0
                for l in range(nb):
                    acc += phi[l] * lam[k * nb + l]
                u[k] = acc
                usq += acc * acc
            fx = f(xi, p)
            gx = g(xi, p)
            speed_sq = 0.0
            for q in range(n):
                acc = fx[q]
                for k in range(m):
                    acc += gx[q, k] * u[k]
                kx[i, q] = acc
                speed_sq += acc * acc
            wb = h * b[i]
            length += wb * math.sqrt(speed_sq)
            smooth_speed = math.sqrt(speed_sq + eps * eps)
            smooth += wb * smooth_speed
            kinetic += wb * speed_sq
            energy += wb * usq
            if not with_sens:
                continue
            # Z' = A Z + B P  (4)
            A = dfgu(xi, u, p)
            for q in range(n):
                for col in range(s):
                    acc = 0.0
                    for j in range(n):
                        acc += A[q, j] * Zi[j, col]
                    Zdot[q, col] = acc
                for k in range(m):
                    for l in range(nb):
                        Zdot[q, k * nb + l] += gx[q, k] * phi[l]
            kZ[i, :, :] = Zdot
            # ∂x'/∂λ = A Z + B P = Z': gradients of ∫√(‖x'‖² + ε²) and ∫‖x'‖² at this stage
            inv = wb / smooth_speed if smooth_speed > 0.0 else 0.0
            for col in range(s):
                acc = 0.0
                for q in range(n):
                    acc += kx[i, q] * Zdot[q, col]
                smooth_grad[col] += inv * acc
                kinetic_grad[col] += 2.0 * wb * acc
            if wkind == 1:
                # GLJI(AB): [Z; P]ᵀ [A B]ᵀ[A B] [Z; P] = Z'ᵀ Z'
                for r1 in range(s):
                    for r2 in range(r1, s):
                        acc = 0.0
                        for q in range(n):
                            acc += Zdot[q, r1] * Zdot[q, r2]
                        W[r1, r2] += wb * acc
                continue
            if wkind == 2:
                wupdate(ti, xi, u, A, gx, Om, adm)  # Ω(t, x, u, A, B), admissibility tracked
            # Ω Y with Y = [Z; P]:  (Ω Y)[:, k·nb + l] = Ω[:, :n] Z[:, k·nb + l] + Ω[:, n + k] φ_l
            for q in range(nm):
                for k in range(m):
                    for l in range(nb):
                        col = k * nb + l
                        acc = Om[q, n + k] * phi[l]
                        for j in range(n):
                            acc += Om[q, j] * Zi[j, col]
                        OY[q, col] = acc
            # W' = Yᵀ Ω Y (upper triangle)
            for k1 in range(m):
                for l1 in range(nb):
                    r1 = k1 * nb + l1
                    for r2 in range(r1, s):
                        acc = phi[l1] * OY[n + k1, r2]
                        for q in range(n):
                            acc += Zi[q, r1] * OY[q, r2]
                        W[r1, r2] += wb * acc
        for q in range(n):
            acc = 0.0
            for i in range(stages):
                acc += b[i] * kx[i, q]
            x[q] += h * acc
        if with_sens:
            for q in range(n):
                for col in range(s):
                    acc = 0.0
                    for i in range(stages):
                        acc += b[i] * kZ[i, q, col]
                    Z[q, col] += h * acc
        if record:
            xs[step + 1, :] = x
    for r1 in range(s):
        for r2 in range(r1):
            W[r1, r2] = W[r2, r1]
    return x, Z, W, length, energy, adm, smooth, smooth_grad, kinetic, kinetic_grad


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


def run_sweep(problem, weights: LagrangianWeights, lam: np.ndarray, *, steps: int,
              tableau: Tableau, sensitivities: bool = True, record: bool = False,
              smoothing: float = 0.0) -> SweepResult:
    """Integrate the sweep for ``problem`` (a :class:`~planner.problem.PlanningProblem`) at λ.

    ``smoothing`` is the ε of the smoothed length ∫ √(‖x'‖² + ε²) dt (≥ 0).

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
    omega = (weights.omega if weights.kind == WeightKind.CONSTANT
             else np.zeros((system.n + system.m,) * 2))
    if not (math.isfinite(smoothing) and smoothing >= 0.0):
        raise ValueError(f"smoothing must be finite and >= 0, got {smoothing!r}")
    (x_T, Z_T, W, length, energy, adm, smooth, smooth_grad, kinetic,
     kinetic_grad) = _sweep_kernel(
        system.drift, system.input_matrix, system.state_jacobian, system.params,
        basis.kernel, basis.kernel_params, basis.size, lam, problem.x0, problem.T,
        int(steps), tableau.a, tableau.b, tableau.c, int(weights.kind), omega,
        weights.update, sensitivities, record, xs, float(smoothing))
    if sensitivities and weights.kind == WeightKind.FUNCTION:
        _raise_if_inadmissible(weights, adm)
    return SweepResult(x_T=x_T, Z_T=Z_T, W=W, length=float(length), energy=float(energy),
                       steps=int(steps), xs=xs if record else None,
                       smooth_length=float(smooth), length_grad=smooth_grad,
                       kinetic=float(kinetic), kinetic_grad=kinetic_grad)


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
