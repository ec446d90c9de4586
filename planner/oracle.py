"""A slow, obviously-correct sweep: the equations of docs/conventions.md by scipy's DOP853.

The test suite's oracle for the compiled kernel, and the reference of
``gljmpa bench``. It shares no code with the kernel: the weights (Q, S, R) are evaluated from
their definitions with numpy and P(t) is an explicit block-diagonal matrix.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .weights import LagrangianWeights, WeightKind


def weight_blocks(weights: LagrangianWeights, t, x, u, A, B):
    if weights.kind == WeightKind.CONSTANT:
        return weights.Q, weights.S, weights.R
    if weights.kind == WeightKind.AB:
        return A.T @ A, A.T @ B, B.T @ B
    return weights.function(t, x, u, A, B)


def oracle_sweep(problem, weights: LagrangianWeights, lam, rtol=1e-12, atol=1e-14):
    """x(T), Z(T), W, length, energy by solve_ivp(DOP853) on the augmented system."""
    system, basis = problem.system, problem.basis
    n, m, s = system.n, system.m, problem.s
    lam = np.asarray(lam, dtype=float)

    def rhs(t, y):
        x = y[:n]
        Z = y[n:n + n * s].reshape(n, s)
        P = basis.P(t, m)
        u = P @ lam
        xdot = system.f(x) + system.g(x) @ u
        A = system.A(x, u)
        B = system.g(x)
        Zdot = A @ Z + B @ P
        Q, S, R = weight_blocks(weights, t, x, u, A, B)
        Y = np.vstack([Z, P])
        Omega = np.block([[Q, S], [S.T, R]])
        Wdot = Y.T @ Omega @ Y
        return np.concatenate([xdot, Zdot.ravel(), Wdot.ravel(), [np.linalg.norm(xdot)],
                               [u @ u]])

    y0 = np.concatenate([problem.x0, np.zeros(n * s + s * s + 2)])
    sol = solve_ivp(rhs, (0.0, problem.T), y0, method="DOP853", rtol=rtol, atol=atol)
    assert sol.success, sol.message
    yT = sol.y[:, -1]
    x_T = yT[:n]
    Z_T = yT[n:n + n * s].reshape(n, s)
    W = yT[n + n * s:n + n * s + s * s].reshape(s, s)
    return x_T, Z_T, W, yT[-2], yT[-1]
