"""A warm start λ0 from a straight line in the state space, for any control-affine system (1).

Given an end state x_end (e.g. an inverse-kinematics solution), the straight line
``x_line(t) = x0 + (t/T)(x_end − x0)`` has velocity Δ/T, Δ = x_end − x0. The control that best
produces that velocity at each instant, with the drift subtracted, is the least-squares solution

    u*(t) = g(x_line(t))⁺ (Δ/T − f(x_line(t)))

(exact when Δ/T − f lies in the range of g; the minimum-norm least-squares one otherwise).
λ0 is the L² projection of u* on the control basis (11)::

    λ0 = argmin_λ ∫_0^T ‖P(t) λ − u*(t)‖² dt
       ⟺  (∫ P_bᵀ P_b dt) Λ_i = ∫ P_bᵀ u*_i dt      for each input i

with Λ_i the coefficients of u_i (λ input-major, λ[i·nb + k], see :mod:`gljmpa.planner.sweep`). The
Gram matrix is the basis' exact one; the right-hand side is integrated by Gauss–Legendre
quadrature on [0, T].

The line is followed only as far as the system allows it: with drift, or fewer inputs than
states, the trajectory of λ0 does not end at x_end. It is a starting point for (13).
"""

from __future__ import annotations

import numpy as np

from .checks import finite_vector
from .problem import PlanningProblem


def straight_line_lambda(problem: PlanningProblem, x_end, *, nodes: int = 64) -> np.ndarray:
    """The λ whose control u = P(t) λ best follows the straight line from x0 to ``x_end``.

    Parameters
    ----------
    problem : PlanningProblem
        Supplies the system (f, g), x0, the basis and T.
    x_end : (n,) array_like
        End state of the line.
    nodes : int
        Gauss–Legendre nodes on [0, T] for ∫ P_bᵀ u* dt (≥ 1; 64 integrate the paper's
        5-function basis against a smooth u* to round-off).

    Returns
    -------
    (s,) array
        λ, input-major (s = m · nb).

    Raises
    ------
    ValueError
        ``x_end`` has the wrong shape or is not finite; ``nodes`` is not a positive integer;
        f or g is not finite on the line.
    """
    system, basis = problem.system, problem.basis
    n, m = system.n, system.m
    x_end = finite_vector(x_end, n, "x_end")
    if isinstance(nodes, bool) or not isinstance(nodes, int | np.integer) or nodes < 1:
        raise ValueError(f"nodes must be an integer >= 1, got {nodes!r}")

    T = problem.T
    xi, wi = np.polynomial.legendre.leggauss(int(nodes))
    t = 0.5 * T * (xi + 1.0)  # nodes mapped from [−1, 1] to [0, T]
    w = 0.5 * T * wi
    delta = x_end - problem.x0
    u_star = np.empty((t.size, m))
    for k, tk in enumerate(t):
        x_line = problem.x0 + (tk / T) * delta
        fx, gx = system.f(x_line), system.g(x_line)
        if not (np.all(np.isfinite(fx)) and np.all(np.isfinite(gx))):
            raise ValueError(f"f or g is not finite on the straight line at t = {tk:.6g}, "
                             f"x = {x_line.tolist()}")
        # u* = g⁺ (Δ/T − f): minimum-norm least squares
        u_star[k] = np.linalg.lstsq(gx, delta / T - fx, rcond=None)[0]
    phi = basis.evaluate(t)  # (nodes, nb), time-major
    rhs = phi.T @ (w[:, None] * u_star)  # ∫ P_bᵀ u*_i dt, (nb, m)
    coeffs = np.linalg.solve(basis.gram(), rhs)  # Λ, (nb, m)
    return np.ascontiguousarray(coeffs.T).reshape(m * basis.size)
