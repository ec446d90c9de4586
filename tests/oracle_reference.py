"""The README's published figures, recomputed on the slow, independent oracle path.

``python tests/oracle_reference.py [euler|flow ...]`` prints the values that
``tests/test_reference_values.py`` pins. Nothing here uses the compiled sweep kernel, the
planner's step (13), its step-count control or its flow integrator:

* every sweep is :func:`gljmpa.planner.oracle.oracle_sweep`, scipy's adaptive DOP853 at
  rtol 1e-12 on the augmented system (x, Z, W, ℓ), with P(t) and (Q, S, R) from their
  definitions;
* the step (13) is formed with numpy's dense solver, λ ← λ − γ W⁻¹Jᵀ (J W⁻¹Jᵀ)⁻¹ e;
* the flow's limit integrates dλ/ds = −J#(λ) e0 on [0, 1] with scipy's DOP853 (rtol 1e-10,
  tighter than the planner's 1e-8), then Newton steps (γ = 1) to ‖e‖ ≤ 1e-12;
* the physics prediction integrates system (17) twice with scipy (rtol 1e-13): with the paper's
  point-mass links and with the 1e-9 kg m² link inertias the MJCF must give them
  (docs/conventions.md §4). MuJoCo replays the plan on the latter robot, so its base angle at T
  should differ from the planner's by the difference of the two.

The problem (x0, y_d, T, a3, λ0, γ) is the paper's, Sec. V. Each run takes minutes.
"""

from __future__ import annotations

import json
import sys

import numpy as np
from scipy.integrate import solve_ivp

from gljmpa.models import SRCParameters, paper_problem
from gljmpa.models.src_mjcf import TINY_INERTIA
from gljmpa.planner.oracle import oracle_sweep
from gljmpa.planner.weights import TABLE_I, named_weights

GAMMA, TOL = 0.02, 1e-6


def error_and_jacobian(problem, weights, lam):
    x_T, Z_T, W, length, _ = oracle_sweep(problem, weights, lam)
    system = problem.system
    return system.k(x_T) - problem.y_d, system.C(x_T) @ Z_T, W, length


def inverse_times(J, W, e):
    """W⁻¹Jᵀ (J W⁻¹Jᵀ)⁻¹ e with dense solves."""
    Winv_Jt = np.linalg.solve(W, J.T)
    return Winv_Jt @ np.linalg.solve(J @ Winv_Jt, e)


def euler(name: str) -> dict:
    """Iteration (13) with γ = 0.02 until ‖e‖ ≤ 1e-6: iterations, the final length, and the
    base-angle shift the MJCF's link inertias make at that plan (:func:`phi_shift`)."""
    problem = paper_problem()
    weights = named_weights(name)
    lam = problem.lambda0.copy()
    for iteration in range(5000):
        e, J, W, length = error_and_jacobian(problem, weights, lam)
        if np.linalg.norm(e) <= TOL:
            return {"iterations": iteration, "length": length, "error": float(np.linalg.norm(e)),
                    "phi_shift": phi_shift(lam)}
        lam = lam - GAMMA * inverse_times(J, W, e)
    raise RuntimeError(f"{name}: no convergence")


def flow(name: str) -> dict:
    """The end of dλ/ds = −J# e0, polished: its length."""
    problem = paper_problem()
    weights = named_weights(name)
    lam0 = problem.lambda0.copy()
    e0, *_ = error_and_jacobian(problem, weights, lam0)

    def rhs(s, lam):
        _, J, W, _ = error_and_jacobian(problem, weights, lam)
        return -inverse_times(J, W, e0)

    sol = solve_ivp(rhs, (0.0, 1.0), lam0, method="DOP853", rtol=1e-10,
                    atol=1e-10 * max(1.0, np.linalg.norm(lam0)))
    assert sol.success, sol.message
    lam = sol.y[:, -1]
    for _ in range(20):
        e, J, W, length = error_and_jacobian(problem, weights, lam)
        if np.linalg.norm(e) <= 1e-12:
            return {"length": length, "error": float(np.linalg.norm(e))}
        lam = lam - inverse_times(J, W, e)
    raise RuntimeError(f"{name}: the Newton polish did not converge")


def phi_shift(lam: np.ndarray) -> float:
    """The MuJoCo-vs-planner base-angle difference at T that the MJCF's 1e-9 kg m² link
    inertias alone account for, at the plan λ.

    The replay drives the arm along the planned θ(t) of the point-mass model (17); the base
    then turns by the angular momentum law (16) of the robot *with* the link inertias,
    φ̃' = (a3 − G̃ θ1' − H̃ θ2') / F̃ (F̃, G̃, H̃ with B + I1, C + I2). Both φ and φ̃ are integrated
    along the plan, written out here and integrated by scipy.
    """
    problem = paper_problem()
    basis = problem.basis
    a3 = 0.02
    point = SRCParameters()
    inertial = SRCParameters(I1=TINY_INERTIA, I2=TINY_INERTIA)

    def fgh(p, theta2):
        c2 = np.cos(theta2)
        G = p.B + p.C + 2 * p.D * c2
        return p.I + G, G, p.C + p.D * c2

    def rhs(t, y):
        F, G, H = fgh(point, y[2])
        N = F * F + G * G + H * H
        u = basis.P(t, 2) @ lam
        rates = [F * a3 / N - (G * u[0] + H * u[1]) / F, G * a3 / N + u[0], H * a3 / N + u[1]]
        Fi, Gi, Hi = fgh(inertial, y[2])
        return [*rates, (a3 - Gi * rates[1] - Hi * rates[2]) / Fi]

    x0 = problem.x0
    sol = solve_ivp(rhs, (0.0, problem.T), [*x0, x0[0]], method="DOP853", rtol=1e-13,
                    atol=1e-15)
    assert sol.success, sol.message
    return float(abs(sol.y[3, -1] - sol.y[0, -1]))


if __name__ == "__main__":
    kinds = sys.argv[1:] or ["euler", "flow"]
    table = {kind: {name: {"euler": euler, "flow": flow}[kind](name)
                    for name in TABLE_I} for kind in kinds}
    json.dump(table, sys.stdout, indent=2)
    sys.stdout.write("\n")
