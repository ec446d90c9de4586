"""The straight-line warm start (planner.warm_start), against closed forms.

- x' = c + u (g = I, constant drift c): u* = Δ/T − c exactly, a constant, so λ has only the
  constant coefficients (Δ/T − c)/scale_0, and the trajectory of λ reaches x_end;
- x' = c + [I_2; 0] u (3 states, 2 inputs): least squares drops the third row, u* is the first
  two components of Δ/T − c;
- x' = (1 + x²) u (state-dependent g, no drift): u*(t) = (Δ/T) / (1 + x_line(t)²), whose
  Fourier coefficients are computed here by adaptive quadrature (scipy quad) and the
  orthogonality of the basis functions on [0, T].
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.integrate import quad

import gljmpa.planner as planner
from gljmpa.planner.warm_start import straight_line_lambda

T = 2.5
X0 = np.array([0.3, -0.2, 1.0])
X_END = np.array([1.1, 0.4, -0.5])
DRIFT = np.array([0.2, -0.1, 0.05])


@numba.njit
def constant_drift(x, p):
    return p[:3].copy()


@numba.njit
def identity_input(x, p):
    return np.eye(3)


@numba.njit
def two_inputs(x, p):
    out = np.zeros((3, 2))
    out[0, 0] = 1.0
    out[1, 1] = 1.0
    return out


@numba.njit
def identity_output(x, p):
    return x.copy()


@numba.njit
def zero_state_jacobian(x, u, p):
    return np.zeros((3, 3))


@numba.njit
def identity_output_jacobian(x, p):
    return np.eye(3)


def linear_problem(input_matrix, m, *, orthonormal=False, harmonics=2):
    system = planner.ControlAffineSystem(
        n=3, m=m, r=3, drift=constant_drift, input_matrix=input_matrix, output=identity_output,
        state_jacobian=zero_state_jacobian, output_jacobian=identity_output_jacobian,
        params=DRIFT, name="x' = c + g u")
    return planner.PlanningProblem(system=system, x0=X0, y_d=X_END,
                                   basis=planner.FourierBasis(T=T, harmonics=harmonics,
                                                              orthonormal=orthonormal))


@pytest.mark.parametrize("orthonormal", [False, True])
def test_constant_drift_identity_input(orthonormal):
    problem = linear_problem(identity_input, 3, orthonormal=orthonormal)
    lam = straight_line_lambda(problem, X_END)
    nb = problem.basis.size
    u_star = (X_END - X0) / T - DRIFT  # closed form
    expected = np.zeros((3, nb))
    expected[:, 0] = u_star / problem.basis.scale[0]
    np.testing.assert_allclose(lam, expected.reshape(-1), rtol=0, atol=1e-14)
    # u(t) = P(t) λ = u* at every t, and x(T) = x0 + ∫ (c + u) dt = x_end
    t = np.linspace(0, T, 17)
    np.testing.assert_allclose(problem.basis.controls(lam, t, 3), np.tile(u_star, (17, 1)),
                               atol=1e-14)
    integral = np.array([quad(lambda s, i=i: problem.basis.controls(lam, [s], 3)[0, i], 0, T,
                              epsabs=1e-14)[0] for i in range(3)])
    np.testing.assert_allclose(X0 + T * DRIFT + integral, X_END, atol=1e-12)


def test_underactuated_least_squares():
    problem = linear_problem(two_inputs, 2)
    lam = straight_line_lambda(problem, X_END).reshape(2, -1)
    u_star = ((X_END - X0) / T - DRIFT)[:2]  # the third row cannot be followed
    np.testing.assert_allclose(lam[:, 0], u_star, atol=1e-14)
    np.testing.assert_allclose(lam[:, 1:], 0.0, atol=1e-14)


@numba.njit
def scalar_drift(x, p):
    return np.zeros(1)


@numba.njit
def scalar_input(x, p):
    out = np.empty((1, 1))
    out[0, 0] = 1.0 + x[0] * x[0]
    return out


@numba.njit
def scalar_output(x, p):
    return x.copy()


def test_state_dependent_input_matches_fourier_coefficients():
    x0, x_end, horizon = -0.4, 1.3, 3.0
    system = planner.ControlAffineSystem(n=1, m=1, r=1, drift=scalar_drift,
                                         input_matrix=scalar_input, output=scalar_output,
                                         name="x' = (1 + x²) u")
    basis = planner.FourierBasis(T=horizon, harmonics=3)
    problem = planner.PlanningProblem(system=system, x0=[x0], y_d=[x_end], basis=basis)
    lam = straight_line_lambda(problem, [x_end])

    def u_star(t):
        x_line = x0 + t / horizon * (x_end - x0)
        return (x_end - x0) / horizon / (1.0 + x_line**2)

    # the listed basis is orthogonal on [0, T]: λ_k = ∫ u* φ_k dt / ∫ φ_k² dt
    omega = 2 * math.pi / horizon
    functions = [lambda t: 1.0]
    for j in range(1, 4):
        functions += [lambda t, j=j: math.sin(j * omega * t),
                      lambda t, j=j: math.cos(j * omega * t)]
    expected = [quad(lambda t, f=f: u_star(t) * f(t), 0, horizon, epsabs=1e-15, limit=200)[0]
                / quad(lambda t, f=f: f(t) ** 2, 0, horizon, epsabs=1e-15)[0]
                for f in functions]
    np.testing.assert_allclose(lam, expected, rtol=0, atol=1e-13)
    # fewer nodes: still the same projection, to quadrature accuracy
    np.testing.assert_allclose(straight_line_lambda(problem, [x_end], nodes=24), expected,
                               atol=1e-10)


@pytest.mark.parametrize("x_end, match", [
    ([1.0, 2.0], r"x_end must have shape \(3,\), got \(2,\)"),
    ([[1.0, 2.0, 3.0]], r"x_end must have shape \(3,\), got \(1, 3\)"),
    ([1.0, math.nan, 0.0], r"x_end must be finite"),
    ([1.0, math.inf, 0.0], r"x_end must be finite"),
    (["a", "b", "c"], r"x_end must be a vector of 3 numbers"),
])
def test_bad_x_end(x_end, match):
    problem = linear_problem(identity_input, 3)
    with pytest.raises(ValueError, match=match):
        straight_line_lambda(problem, x_end)


@pytest.mark.parametrize("nodes", [0, -3, 2.5, True])
def test_bad_nodes(nodes):
    problem = linear_problem(identity_input, 3)
    with pytest.raises(ValueError, match="nodes must be an integer >= 1"):
        straight_line_lambda(problem, X_END, nodes=nodes)
