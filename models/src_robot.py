"""The SRC space robot's reduced model, system (17) of the paper, with analytic Jacobians.

State x = (φ, θ1, θ2): base orientation and arm joint angles. Controls u = (u1, u2). Output
y = k(x) = (φ, x_e, y_e): base orientation and the end effector in the base frame. With
``F = I + B + C + 2D cos θ2``, ``G = B + C + 2D cos θ2``, ``H = C + D cos θ2`` and
``N = F² + G² + H²`` (eq. (16)–(17))::

    φ'  = F a3 / N − (G/F) u1 − (H/F) u2
    θ1' = G a3 / N + u1                                                         (17)
    θ2' = H a3 / N + u2

Along every trajectory F φ' + G θ1' + H θ2' = a3 (the angular momentum about the centre of mass,
docs/conventions.md §5).

The compiled functions take the parameter vector ``p = (I, B, C, D, a3, l1, l2)``; the system
itself is built by :class:`gljmpa.models.src_model.SRCModel`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .src_params import SRCParameters

STATE_LABELS = ("phi", "theta1", "theta2")
INPUT_LABELS = ("u1", "u2")
OUTPUT_LABELS = ("phi", "x_e", "y_e")


@numba.njit(cache=True, _nrt=False)  # no reference count on p at each call
def _FGH(theta2, p):
    I, B, C, D = p[0], p[1], p[2], p[3]
    c2 = math.cos(theta2)
    G = B + C + 2.0 * D * c2
    return I + G, G, C + D * c2


@numba.njit(cache=True)
def drift(x, p):
    """f(x) = a3 (F, G, H) / N, (3,)."""
    F, G, H = _FGH(x[2], p)
    k = p[4] / (F * F + G * G + H * H)
    return np.array([F * k, G * k, H * k])


@numba.njit(cache=True)
def input_matrix(x, p):
    """g(x), (3, 2)."""
    F, G, H = _FGH(x[2], p)
    out = np.zeros((3, 2))
    out[0, 0] = -G / F
    out[0, 1] = -H / F
    out[1, 0] = 1.0
    out[2, 1] = 1.0
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _theta2_column(F, G, H, N, theta2, u, p):
    """The θ2 column of A = ∂(f + g u)/∂x, the only non-zero one (eq. (3)), from F, G, H and
    N = F² + G² + H²."""
    D, a3 = p[3], p[4]
    s2 = math.sin(theta2)
    dF = -2.0 * D * s2  # dF/dθ2 = dG/dθ2
    dH = -D * s2
    dN = 2.0 * (F * dF + G * dF + H * dH)
    # d/dθ2 of a3 (F, G, H)/N, then of −(G u1 + H u2)/F, with dG = dF
    num = G * u[0] + H * u[1]
    dnum = dF * u[0] + dH * u[1]
    return (a3 * (dF * N - F * dN) / (N * N) - (dnum * F - num * dF) / (F * F),
            a3 * (dF * N - G * dN) / (N * N), a3 * (dH * N - H * dN) / (N * N))


@numba.njit(cache=True)
def state_jacobian(x, u, p):
    """A = ∂(f + g u)/∂x, (3, 3): only the θ2 column is non-zero (eq. (3))."""
    F, G, H = _FGH(x[2], p)
    out = np.zeros((3, 3))
    out[0, 2], out[1, 2], out[2, 2] = _theta2_column(F, G, H, F * F + G * G + H * H, x[2], u, p)
    return out


@numba.njit(cache=True, nogil=True, inline="always")  # inlined: no refcounting per call
def stage(x, u, p, fx, gx, Ax):
    """f(x), g(x) and A(x, u) into the buffers in one pass (F, G, H once): the sweep's fused
    stage. The same operations, in the same order, as drift, input_matrix, state_jacobian."""
    F, G, H = _FGH(x[2], p)
    N = F * F + G * G + H * H
    k = p[4] / N
    fx[0], fx[1], fx[2] = F * k, G * k, H * k
    gx[0, 0], gx[0, 1] = -G / F, -H / F
    gx[1, 0], gx[1, 1], gx[2, 0], gx[2, 1] = 1.0, 0.0, 0.0, 1.0
    for i in range(3):  # loops, not Ax[:, :] = 0: a slice is a view, refcounted atomically
        for j in range(3):
            Ax[i, j] = 0.0
    Ax[0, 2], Ax[1, 2], Ax[2, 2] = _theta2_column(F, G, H, N, x[2], u, p)


@numba.njit(cache=True)
def output(x, p):
    """k(x) = (φ, l1 c1 + l2 c12, l1 s1 + l2 s12), (3,)."""
    l1, l2 = p[5], p[6]
    t12 = x[1] + x[2]
    return np.array([x[0], l1 * math.cos(x[1]) + l2 * math.cos(t12),
                     l1 * math.sin(x[1]) + l2 * math.sin(t12)])


@numba.njit(cache=True)
def output_jacobian(x, p):
    """C = ∂k/∂x, (3, 3)."""
    l1, l2 = p[5], p[6]
    t12 = x[1] + x[2]
    s1, c1 = math.sin(x[1]), math.cos(x[1])
    s12, c12 = math.sin(t12), math.cos(t12)
    out = np.zeros((3, 3))
    out[0, 0] = 1.0
    out[1, 1] = -l1 * s1 - l2 * s12
    out[1, 2] = -l2 * s12
    out[2, 1] = l1 * c1 + l2 * c12
    out[2, 2] = l2 * c12
    return out


def FGHN(theta2, params: SRCParameters) -> tuple[float, float, float, float]:
    """F(θ2), G(θ2), H(θ2), N(θ2) of eqs. (16)–(17); θ2 scalar or array."""
    c2 = np.cos(theta2)
    G = params.B + params.C + 2.0 * params.D * c2
    F = params.I + G
    H = params.C + params.D * c2
    return F, G, H, F**2 + G**2 + H**2


def angular_momentum(x: np.ndarray, xdot: np.ndarray, params: SRCParameters) -> np.ndarray:
    """F φ' + G θ1' + H θ2' (eq. (16)) for states and velocities (…, 3)."""
    x, xdot = np.asarray(x, dtype=float), np.asarray(xdot, dtype=float)
    F, G, H, _ = FGHN(x[..., 2], params)
    return F * xdot[..., 0] + G * xdot[..., 1] + H * xdot[..., 2]


def reach_check(params: SRCParameters):
    """A ``target_check`` rejecting end-effector targets outside the reach annulus."""
    inner, outer = params.reach

    def check(y_d: np.ndarray) -> None:
        radius = math.hypot(y_d[1], y_d[2])
        if not inner <= radius <= outer:
            raise ValueError(
                f"target end effector ({y_d[1]:g}, {y_d[2]:g}) is at distance {radius:.6g} m from "
                f"the joint θ1, outside the arm's reach [|l1 - l2|, l1 + l2] = "
                f"[{inner:.6g}, {outer:.6g}] m")

    return check
