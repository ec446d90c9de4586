"""A linear system x' = A x + B u, y = C x, with its sizes and A, B, C read from the parameter
vector (n, m, r, A, B, C row-major), for the tests that hold the planner to closed forms. One
set of compiled functions serves every case (and one sweep kernel per weight kind and size)."""

from __future__ import annotations

import numba
import numpy as np

import gljmpa.planner as planner


@numba.njit
def _blocks(p):
    n, m, r = int(p[0]), int(p[1]), int(p[2])
    a, b = 3 + n * n, 3 + n * n + n * m
    A = p[3:a].copy().reshape((n, n))
    B = p[a:b].copy().reshape((n, m))
    C = p[b:b + r * n].copy().reshape((r, n))
    return A, B, C


@numba.njit
def lin_drift(x, p):
    A, _, _ = _blocks(p)
    return A @ x


@numba.njit
def lin_input(x, p):
    _, B, _ = _blocks(p)
    return B


@numba.njit
def lin_output(x, p):
    _, _, C = _blocks(p)
    return C @ x


@numba.njit
def lin_state_jacobian(x, u, p):
    A, _, _ = _blocks(p)
    return A


@numba.njit
def lin_output_jacobian(x, p):
    _, _, C = _blocks(p)
    return C


def linear_system(A, B, C, *, name="linear") -> planner.ControlAffineSystem:
    """x' = A x + B u, y = C x."""
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    (n, m), r = B.shape, C.shape[0]
    return planner.ControlAffineSystem(
        n=n, m=m, r=r, drift=lin_drift, input_matrix=lin_input, output=lin_output,
        state_jacobian=lin_state_jacobian, output_jacobian=lin_output_jacobian,
        params=np.concatenate([[n, m, r], A.ravel(), B.ravel(), C.ravel()]), name=name)


def linear_problem(A, B, C, x0, y_d, T, *, name="linear", lambda0=None, harmonics=2):
    """The planning problem of x' = A x + B u, y = C x with the Fourier basis."""
    system = linear_system(A, B, C, name=name)
    return planner.PlanningProblem(system=system, x0=x0, y_d=y_d,
                                   basis=planner.FourierBasis(T=T, harmonics=harmonics),
                                   lambda0=lambda0, name=name)
