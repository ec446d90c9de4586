"""A driftless system: the kinematic unicycle x' = cos θ u1, y' = sin θ u1, θ' = u2.

Built with ``drift=None`` and without Jacobians (both by central differences), so this file
also exercises the numeric-Jacobian path of the sweep. The plans are replayed with scipy's
adaptive solver on the unicycle's equations written out here, independently of the planner.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import gljmpa.planner as planner

T = 1.0
X0 = np.zeros(3)
# u1 = 1 (drive forward), u2 = sin ωt: a regular control (at λ = 0 the unicycle's Jacobian
# has rank 2 — sideways motion is second order — so λ0 = 0 would be a singular start).
LAMBDA0 = np.array([1.0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0])
OPTIONS = planner.PlanOptions(gamma=0.25, max_iter=400)


@numba.njit
def unicycle_g(x, p):
    out = np.zeros((3, 2))
    out[0, 0] = math.cos(x[2])
    out[1, 0] = math.sin(x[2])
    out[2, 1] = 1.0
    return out


@numba.njit
def full_state(x, p):
    return x.copy()


@numba.njit
def position(x, p):
    return x[:2].copy()


@pytest.fixture(scope="module")
def unicycle():
    return planner.ControlAffineSystem(n=3, m=2, r=3, drift=None, input_matrix=unicycle_g,
                                       output=full_state, name="unicycle")


@pytest.fixture(scope="module")
def unicycle_position(unicycle):
    # Same compiled drift and state Jacobian as `unicycle` (so the sweep kernel is shared),
    # output: the position only.
    return planner.ControlAffineSystem(n=3, m=2, r=2, drift=unicycle.drift,
                                       input_matrix=unicycle.input_matrix, output=position,
                                       state_jacobian=unicycle.state_jacobian,
                                       name="unicycle, position output")


def _problem(system, y_d):
    basis = planner.FourierBasis(T=T, harmonics=2)
    return planner.PlanningProblem(system=system, x0=X0, y_d=y_d, basis=basis,
                                   lambda0=LAMBDA0, name="unicycle")


def _replay(problem, lam):
    """x(T) of the unicycle under u = P(t) λ, by scipy (not the planner's sweep)."""

    def rhs(t, x):
        u = problem.basis.controls(lam, [t], 2)[0]
        return [math.cos(x[2]) * u[0], math.sin(x[2]) * u[0], u[1]]

    sol = solve_ivp(rhs, (0.0, T), X0, method="DOP853", rtol=1e-12, atol=1e-14)
    return sol.y[:, -1]


def test_numeric_jacobians(unicycle, rng):
    assert unicycle.jacobians_analytic == (False, False)
    for _ in range(10):
        x = rng.normal(size=3)
        u = rng.normal(size=2)
        s, c = math.sin(x[2]), math.cos(x[2])
        A = np.array([[0, 0, -s * u[0]], [0, 0, c * u[0]], [0, 0, 0]])
        np.testing.assert_allclose(unicycle.A(x, u), A, rtol=0, atol=1e-9)
        np.testing.assert_allclose(unicycle.C(x), np.eye(3), rtol=0, atol=1e-10)


def test_zero_control_is_a_singular_start(unicycle):
    # At u = 0, A = 0 and Z(T) = g(x0) ∫ P dt: no first-order sideways motion, rank J = 2.
    problem = _problem(unicycle, [0.5, 0.2, 0.3])
    result = planner.plan(problem, "JP", OPTIONS, lambda0=np.zeros(10))
    assert result.status is planner.Status.SINGULAR
    assert "iteration 0" in result.message


@pytest.mark.parametrize("inverse", ["JP", "GLJI_AB"])
def test_full_state_target(unicycle, inverse):
    y_d = np.array([0.6, 0.4, math.pi / 2])
    problem = _problem(unicycle, y_d)
    result = planner.plan(problem, inverse, OPTIONS)
    assert result.status is planner.Status.CONVERGED, result.message
    assert result.error_norm <= OPTIONS.tol
    np.testing.assert_allclose(result.trajectory.y[-1], y_d, rtol=0, atol=OPTIONS.tol)
    np.testing.assert_allclose(_replay(problem, result.lam), y_d, rtol=0, atol=2 * OPTIONS.tol)
    assert result.integration_error <= 10 * OPTIONS.sweep_tol
    assert result.history.error_norm.shape == (result.iterations + 1,)
    assert result.history.step_norm.shape == (result.iterations,)
    np.testing.assert_array_equal(result.trajectory.x[0], X0)
    # a curve is no shorter than its chord
    assert result.length >= np.linalg.norm(result.trajectory.x[-1] - X0)


def test_position_target(unicycle_position):
    y_d = np.array([0.3, -0.5])
    problem = _problem(unicycle_position, y_d)
    result = planner.plan(problem, "JP", OPTIONS)
    assert result.status is planner.Status.CONVERGED, result.message
    np.testing.assert_allclose(result.trajectory.y[-1], y_d, rtol=0, atol=OPTIONS.tol)
    np.testing.assert_allclose(_replay(problem, result.lam)[:2], y_d, rtol=0,
                               atol=2 * OPTIONS.tol)
    assert result.integration_error <= 10 * OPTIONS.sweep_tol
