"""The null-space descent (PlanOptions(objective=...)) against closed forms, the optimizer and
the geometry of the SRC robot's inverse kinematics.

References, none computed by the descent:

* a linear system x' = A x + B u, y = C x: x(T) = e^{AT} x0 + Z λ is affine in λ, with
  Z = ∫_0^T e^{A(T−t)} B P(t) dt computed here by Gauss–Legendre quadrature of
  ``basis.evaluate`` (for A = 0, Z = B ∫P dt = B (T, 0, …, 0) per input, in closed form); the
  least-energy λ with C x(T) = y_d is λ* = G⁻¹Jᵀ(JG⁻¹Jᵀ)⁻¹(y_d − C e^{AT} x0), J = C Z,
  G = blockdiag(diag(T, T/2, …)) the Gram matrix of the listed Fourier basis;
* the integrator x' = u, y = x: the shortest path is the straight segment, of length
  ‖y_d − x0‖ (∫‖x'‖ ≥ ‖∫x'‖, the triangle inequality), and ∫‖x'‖² ≥ ‖Δ‖²/T
  (Cauchy–Schwarz), with equality for the constant velocity Δ/T, which the basis contains;
* scipy's adaptive DOP853 on the state and its speed, for the length of the final plans;
* the paper's problem: scipy's SLSQP (planner.optimal.optimize) from the plain plan, and the
  straight-line distances to the inverse-kinematics end states of models.src_ik.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import types
import warnings

import numpy as np
import pytest
import scipy.linalg
from linear_system import linear_problem
from scipy.integrate import solve_ivp

import gljmpa.planner as planner
from gljmpa.app.plan_command import search_lines, search_table, with_branch
from gljmpa.models import paper_problem as make_paper_problem
from gljmpa.models.end_branch import check_end_branch, end_branch_starts
from gljmpa.models.mjcf_example import model_path
from gljmpa.models.mjcf_robot import MJCFRobot
from gljmpa.models.src_ik import branch_of, ik_solutions, nearest_lift
from gljmpa.planner import PlanOptions, Status, plan, plan_flow
from gljmpa.planner.multistart import Start, Tried, plan_best
from gljmpa.planner.optimal import ObjectiveFunctions, optimize
from gljmpa.planner.tableau import DOP853

T_LIN = 2.0
ZERO = np.zeros((2, 2))
EYE = np.eye(2)
B_LIN = np.array([[0.0, 0.4], [1.0, 0.3]])
C_LIN = np.array([[1.0, 0.5], [0.0, 1.0]])
A_LIN = np.array([[-0.3, 1.0], [-1.0, -0.2]])
X0_LIN = np.array([0.5, -0.2])
Y_LIN = np.array([1.0, -0.5])
LAMBDA0 = np.random.default_rng(5).normal(scale=0.3, size=10)


def listed_gram(T, m=2):
    """∫ P_bᵀ P_b dt of (1, sin ωt, cos ωt, sin 2ωt, cos 2ωt) over whole periods, m blocks."""
    return np.kron(np.eye(m), np.diag([T, T / 2, T / 2, T / 2, T / 2]))


def end_point_map(problem, A, B, nodes=48):
    """Z = ∫_0^T e^{A(T−t)} B P(t) dt (n, s) by Gauss–Legendre quadrature (the integrand is
    analytic: 48 nodes integrate it to round-off), and e^{AT}."""
    T = problem.T
    xi, wi = np.polynomial.legendre.leggauss(nodes)
    t, w = 0.5 * T * (xi + 1.0), 0.5 * T * wi
    phi = problem.basis.evaluate(t)  # (nodes, nb)
    Z = np.zeros((2, 10))
    for tk, wk, pk in zip(t, w, phi, strict=True):
        Z += wk * scipy.linalg.expm(A * (T - tk)) @ B @ np.kron(EYE, pk[None, :])
    return Z, scipy.linalg.expm(A * T)


def least_energy(problem, A, B, C):
    """λ* = G⁻¹Jᵀ(JG⁻¹Jᵀ)⁻¹ d, d = y_d − C e^{AT} x0, its energy dᵀ(JG⁻¹Jᵀ)⁻¹d, and J, d."""
    Z, eAT = end_point_map(problem, A, B)
    J = C @ Z
    d = problem.y_d - C @ eAT @ problem.x0
    Ginv = np.linalg.inv(listed_gram(problem.T))
    lam = Ginv @ J.T @ np.linalg.inv(J @ Ginv @ J.T) @ d
    return lam, float(d @ np.linalg.solve(J @ Ginv @ J.T, d)), J, d


def scipy_length(problem, lam):
    """x(T) and ∫‖x'‖ dt of u = P(t) λ by scipy's adaptive DOP853 (not the planner's sweep)."""
    system, basis, n = problem.system, problem.basis, problem.system.n

    def rhs(t, z):
        u = basis.P(t, system.m) @ lam
        xdot = system.f(z[:n]) + system.g(z[:n]) @ u
        return [*xdot, math.sqrt(xdot @ xdot)]

    sol = solve_ivp(rhs, (0.0, problem.T), [*problem.x0, 0.0], method="DOP853", rtol=1e-12,
                    atol=1e-13)
    assert sol.success, sol.message
    return sol.y[:n, -1], float(sol.y[n, -1])


def _random_admissible(seed):
    """Constant Q, S, R with R > 0 and Q − S R⁻¹ Sᵀ ≥ 0 by construction."""
    rng = np.random.default_rng(seed)
    L_r = rng.normal(size=(2, 2))
    R = L_r @ L_r.T + 0.5 * EYE
    S = rng.normal(scale=0.7, size=(2, 2))
    L_q = rng.normal(scale=0.5, size=(2, 2))
    Q = S @ np.linalg.solve(R, S.T) + L_q @ L_q.T
    return 0.5 * (Q + Q.T), S, R


def _inverse(name):
    if name == "constant QSR":
        return planner.constant_weights(*_random_admissible(11), name="constant QSR")
    return name


def euler(problem, inverse, options=None):
    """(13) by the Python loop, the compiled loop's reference (the same iterates): it spares
    this module compiling the whole iteration for the linear system (~10 s on a cold cache)."""
    options = options or PlanOptions()
    return plan(problem, inverse, dataclasses.replace(options, loop="python"))


METHODS = {"euler": euler, "flow": plan_flow}


# -- (a) least energy on a linear system: λ* in closed form -------------------------------------

def test_reference_self_check():
    # the quadrature of the end-point map against its closed forms: for A = 0, Z = B ∫P dt,
    # and ∫P_b dt = (T, 0, 0, 0, 0) over whole periods; the Gram matrix by the same quadrature
    problem = linear_problem(ZERO, B_LIN, C_LIN, X0_LIN, Y_LIN, T_LIN, lambda0=LAMBDA0)
    Z, eAT = end_point_map(problem, ZERO, B_LIN)
    np.testing.assert_allclose(Z, B_LIN @ np.kron(EYE, [[T_LIN, 0, 0, 0, 0]]), rtol=0,
                               atol=1e-14)
    np.testing.assert_array_equal(eAT, EYE)
    xi, wi = np.polynomial.legendre.leggauss(48)
    phi = problem.basis.evaluate(0.5 * T_LIN * (xi + 1.0))
    np.testing.assert_allclose(phi.T @ (0.5 * T_LIN * wi[:, None] * phi),
                               listed_gram(T_LIN, 1), rtol=0, atol=1e-13)
    # with drift, Z against the variation-of-constants ODE Z' = A Z + B P solved by scipy
    Zd, _ = end_point_map(problem, A_LIN, B_LIN)
    sol = solve_ivp(lambda t, z: (A_LIN @ z.reshape(2, 10)
                                  + B_LIN @ problem.basis.P(t, 2)).ravel(),
                    (0.0, T_LIN), np.zeros(20), method="DOP853", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Zd, sol.y[:, -1].reshape(2, 10), rtol=0, atol=1e-10)


@pytest.mark.parametrize("drift", ["x' = B u", "x' = A x + B u"])
@pytest.mark.parametrize("inverse", ["JP", "GLJI_AB", "constant QSR"])
@pytest.mark.parametrize("method", list(METHODS))
def test_least_energy_on_a_linear_system(drift, inverse, method):
    A = ZERO if drift == "x' = B u" else A_LIN
    problem = linear_problem(A, B_LIN, C_LIN, X0_LIN, Y_LIN, T_LIN, lambda0=LAMBDA0)
    lam_star, energy_star, J, d = least_energy(problem, A, B_LIN, C_LIN)
    options = PlanOptions(objective="energy")
    result = METHODS[method](problem, _inverse(inverse), options)

    assert result.status is Status.CONVERGED, result.message
    assert result.error_norm <= options.tol
    assert result.projected_gradient <= options.objective_tol
    assert result.objective == "energy" and result.descent.objective == "energy"
    assert result.descent.smoothing == 0.0 and result.descent.status is Status.CONVERGED
    # the plain plan from λ0 ≠ 0 is not the least-energy solution: the descent moved
    assert result.descent.start_value > energy_star * 1.01
    assert result.descent.iterations >= 1
    # λ against the closed form; its own end-point error, affine in λ, from the closed form too
    np.testing.assert_allclose(J @ result.lam - d, result.error, rtol=0, atol=1e-9)
    # λ* to within what the end-point tolerance allows: λ*(d + e) − λ*(d) = K e, K the
    # G-weighted minimum-norm inverse of J, plus what ‖g‖ <= objective_tol leaves
    G = listed_gram(T_LIN)
    Ginv = np.linalg.inv(G)
    K = Ginv @ J.T @ np.linalg.inv(J @ Ginv @ J.T)
    assert np.linalg.norm(result.lam - lam_star) <= np.linalg.norm(K, 2) * options.tol + 1e-6
    np.testing.assert_allclose(result.lam, lam_star, rtol=0, atol=1e-5 * np.abs(lam_star).max())
    assert result.objective_value == pytest.approx(result.lam @ G @ result.lam, rel=1e-12)
    assert result.objective_value == pytest.approx(energy_star, rel=1e-5)
    assert result.energy == pytest.approx(result.objective_value, rel=1e-9)
    # no solution of J λ = d + e (the plan's own target) has less energy, to first order in ‖g‖
    lam_e = K @ (d + result.error)
    np.testing.assert_allclose(result.lam, lam_e, rtol=0, atol=1e-6)


# -- (b) the shortest path of the integrator x' = u is the straight line ------------------------

X0_INT = np.array([0.1, -0.2])
Y_INT = np.array([0.7, 0.6])  # ‖y_d − x0‖ = 1
# a start whose plain plan is curved: u = (0.3 + 0.4 sin ωt, −0.2 + 0.5 cos 2ωt) + noise
LAMBDA0_INT = np.array([0.3, 0.4, 0.0, 0.0, 0.0, -0.2, 0.0, 0.0, 0.0, 0.5]) + \
    np.random.default_rng(8).normal(scale=0.1, size=10)


@pytest.fixture(scope="module")
def integrator():
    return linear_problem(ZERO, EYE, EYE, X0_INT, Y_INT, T_LIN, lambda0=LAMBDA0_INT,
                          name="integrator x' = u")


def _distance_to_line(x, a, b):
    """Distance of the points x (N, 2) from the straight line through a and b."""
    d = (b - a) / np.linalg.norm(b - a)
    rel = x - a
    return np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)


def _flow_polished_to_1e8(problem, inverse, options=None):
    # the flow's default polish (1e-10) asks the sweep for 1e-12, which x' = u only reaches
    # with thousands of steps (its error estimate is round-off there); 1e-8 keeps it quick
    return plan_flow(problem, inverse, options, planner.FlowOptions(polish_tol=1e-8))


@pytest.mark.parametrize("method, inverse", [("euler", "JP"), ("euler", "constant QSR"),
                                             ("flow", "constant QSR")])
def test_shortest_path_of_the_integrator_is_the_straight_line(integrator, inverse, method):
    solve = {"euler": euler, "flow": _flow_polished_to_1e8}[method]
    distance = float(np.linalg.norm(Y_INT - X0_INT))
    plain = solve(integrator, _inverse(inverse))
    result = solve(integrator, _inverse(inverse), PlanOptions(objective="length"))
    assert result.status is Status.CONVERGED, result.message
    assert result.error_norm <= 1e-6 and result.projected_gradient <= 1e-6
    assert plain.length > 1.05 * distance  # the plain plan is not the straight line

    # x' = u: x(T) = x0 + T · (the constant coefficients), exactly
    x_T = X0_INT + T_LIN * result.lam[[0, 5]]
    np.testing.assert_allclose(result.trajectory.x[-1], x_T, rtol=0, atol=1e-12)
    chord = float(np.linalg.norm(x_T - X0_INT))
    # the length is that of the straight segment to the plan's own end, and within its
    # end-point error of ‖y_d − x0‖ (the smoothing ε moves the minimum by O(ε²) only)
    assert result.objective_value >= chord * (1 - 1e-12)
    assert result.objective_value <= chord * (1 + 1e-7)
    assert abs(result.objective_value - distance) <= result.error_norm + 1e-7 * distance
    assert result.objective_value == pytest.approx(distance, rel=2e-6)
    assert result.length == pytest.approx(result.objective_value, rel=1e-12)
    # the length again, by scipy's adaptive integration
    x_scipy, length_scipy = scipy_length(integrator, result.lam)
    np.testing.assert_allclose(x_scipy, x_T, rtol=0, atol=1e-10)
    assert length_scipy == pytest.approx(result.objective_value, rel=1e-9)
    # the trajectory stays on the line through x0 and y_d, and runs along it forwards
    x = result.trajectory.x
    assert _distance_to_line(x, X0_INT, Y_INT).max() <= 1e-5 * distance
    along = (x - X0_INT) @ (Y_INT - X0_INT) / distance
    assert np.all(np.diff(along) > 0)
    # the smoothing: 1e-4 × the mean speed at λ0 (the length of λ0's trajectory over T); the
    # descent integrates that length with the plain plan's step count, which need not be
    # accurate for λ0's trajectory (6e-5 relative off with "constant QSR"), hence rel=1e-3
    lam0_length = scipy_length(integrator, LAMBDA0_INT)[1]
    assert result.descent.smoothing == pytest.approx(1e-4 * lam0_length / T_LIN, rel=1e-3)


def test_explicit_smoothing_is_used(integrator):
    distance = float(np.linalg.norm(Y_INT - X0_INT))
    result = euler(integrator, "JP", PlanOptions(objective="length", smoothing=1e-3))
    assert result.converged, result.message
    assert result.descent.smoothing == 1e-3
    # the smoothed length is least on the straight line at constant speed, whose true length
    # is the distance to the plan's end
    assert abs(result.objective_value - distance) <= result.error_norm + 1e-7 * distance


# -- (c) the least kinetic energy of the integrator: constant velocity --------------------------

@pytest.mark.parametrize("inverse", ["JP", "constant QSR"])
def test_least_kinetic_energy_is_the_constant_velocity(integrator, inverse):
    delta = Y_INT - X0_INT
    result = euler(integrator, _inverse(inverse), PlanOptions(objective="kinetic"))
    assert result.status is Status.CONVERGED, result.message
    assert result.projected_gradient <= 1e-6 and result.error_norm <= 1e-6
    assert result.descent.smoothing == 0.0
    x_T = X0_INT + T_LIN * result.lam[[0, 5]]
    # ∫‖x'‖² dt ≥ ‖x(T) − x0‖² / T, equal for constant velocity: reached
    bound = float(np.linalg.norm(x_T - X0_INT) ** 2 / T_LIN)
    assert result.objective_value >= bound * (1 - 1e-10)
    assert result.objective_value == pytest.approx(bound, rel=1e-9)
    assert result.objective_value == pytest.approx(delta @ delta / T_LIN, rel=1e-5)
    # x' = u: the kinetic energy is the control energy λᵀGλ
    assert result.objective_value == pytest.approx(
        result.lam @ listed_gram(T_LIN) @ result.lam, rel=1e-9)
    # the velocity is constant, (x(T) − x0)/T, up to what ‖g‖ <= 1e-6 leaves in the harmonics
    # (K exceeds the bound by ∫‖u − ū‖² dt only, second order: hence rel=1e-9 above)
    u = integrator.basis.controls(result.lam, np.linspace(0.0, T_LIN, 41), 2)
    np.testing.assert_allclose(u, np.tile((x_T - X0_INT) / T_LIN, (41, 1)), rtol=0, atol=1e-5)
    np.testing.assert_allclose(u, np.tile(delta / T_LIN, (41, 1)), rtol=0, atol=1e-5)


# -- the paper's problem ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper():
    return make_paper_problem()


@pytest.fixture(scope="module")
def plain_ab(paper):
    return plan(paper, "GLJI_AB")


@pytest.fixture(scope="module")
def shortest_ab(paper):
    return plan(paper, "GLJI_AB", PlanOptions(objective="length"))


def _first_order_gap(problem, result, outcome, smoothing):
    """How far the true lengths of a plan and an optimizer's outcome near the same local
    minimum may differ: to first order in Δλ = λ_opt − λ_plan, Δℓ_ε = gᵀΔλ = rᵀΔλ + μᵀJΔλ
    with g = ∇ℓ_ε = Jᵀμ + r at the plan (μ by least squares; g and J = ∂e/∂λ from the
    optimizer's sweep, which test_optimal checks against central differences) and JΔλ = Δe,
    so |Δℓ_ε| ≤ ‖r‖‖Δλ‖ + ‖μ‖(‖e_plan‖ + ‖e_opt‖); the true lengths lie 0 to εT below ℓ_ε at
    either point (‖x'‖ ≤ √(‖x'‖² + ε²) ≤ ‖x'‖ + ε), which adds εT. Both end within their
    tolerances of y_d, and neither is exactly stationary: this is the slack that leaves."""
    fns = ObjectiveFunctions(problem, "length", steps=outcome.steps, tableau=DOP853,
                             smoothing=smoothing)
    at_plan = fns.evaluate(result.lam)
    mu = np.linalg.lstsq(at_plan.jacobian.T, at_plan.gradient, rcond=None)[0]
    r = at_plan.gradient - at_plan.jacobian.T @ mu
    return float(np.linalg.norm(r) * np.linalg.norm(outcome.lam - result.lam)
                 + np.linalg.norm(mu) * (result.error_norm + outcome.constraint_violation)
                 + smoothing * problem.T)


def test_paper_descent_reaches_the_optimizers_local_minimum(paper, plain_ab, shortest_ab):
    # SLSQP from the plain solution reaches 15.181377 also from λ perturbed by 1e-9 and 1e-7
    # relative (checked when this test was written): not an outcome round-off decides
    assert plain_ab.converged
    reference = optimize(paper, "length", starts={"plain": plain_ab.lam})
    (from_plain,) = [o for o in reference.starts if o.label == "plain"]
    assert from_plain.converged, from_plain.message
    result = shortest_ab
    assert result.status is Status.CONVERGED, result.message
    assert result.objective == "length"
    gap = _first_order_gap(paper, result, from_plain, reference.smoothing)
    assert abs(result.objective_value - from_plain.value) <= gap
    assert result.objective_value < plain_ab.length - 1.0  # a real improvement
    assert result.error_norm <= 1e-6 and result.projected_gradient <= 1e-6
    # both end in the same branch, and the length is that of the trajectory, by scipy
    assert branch_of(result.trajectory.x[-1]) == branch_of(from_plain.x_T)
    x_T, length = scipy_length(paper, result.lam)
    assert np.linalg.norm(paper.system.k(x_T) - paper.y_d) <= 1e-6
    assert length == pytest.approx(result.objective_value, rel=1e-8)
    assert result.length == result.objective_value


def test_paper_descent_history_and_info(plain_ab, shortest_ab):
    result, history = shortest_ab, shortest_ab.history
    start = history.descent_start
    assert start == plain_ab.iterations
    assert plain_ab.history.descent_start is None
    assert plain_ab.history.projected_gradient.size == 0
    # the log continues the plain plan's, which it repeats up to the plain solution
    np.testing.assert_array_equal(history.error_norm[:start + 1], plain_ab.history.error_norm)
    np.testing.assert_array_equal(history.length[:start + 1], plain_ab.history.length)
    # one projected gradient per descent iterate, the plain solution first
    assert history.projected_gradient.size == len(history.error_norm) - start
    assert np.all(np.isfinite(history.projected_gradient))
    assert len(history.error_norm) == result.iterations + 1
    assert len(history.step_norm) == result.iterations
    assert result.iterations == start + result.descent.iterations
    # every accepted descent step is feasible and shorter than the plain plan
    assert np.all(history.error_norm[start:] <= 1e-6)
    assert np.all(history.length[start + 1:] < plain_ab.length)
    assert history.projected_gradient[-1] == pytest.approx(result.projected_gradient, rel=1e-6)
    info = result.descent
    assert info.status is Status.CONVERGED
    assert info.start_value == pytest.approx(plain_ab.length, rel=1e-9)
    assert info.start_projected_gradient == history.projected_gradient[0]
    assert info.start_projected_gradient > 1e-3
    assert info.smoothing > 0.0 and info.iterations >= 1
    assert info.sweeps >= info.iterations + info.corrections
    assert "descent" in result.message
    # the JSON summary
    summary = json.loads(json.dumps(result.to_dict()))
    assert summary["objective"] == "length" and summary["branch"] is None
    assert summary["objective_value"] == result.objective_value
    assert summary["projected_gradient"] == result.projected_gradient
    assert summary["descent"]["status"] == "converged"
    assert plain_ab.to_dict()["objective"] is None
    assert plain_ab.to_dict()["objective_value"] is None


def test_progress_reports_the_descent_steps(paper):
    calls = []
    result = plan(paper, "JP", PlanOptions(objective="length", max_descent=5),
                  progress=lambda it, err: calls.append((it, err)))
    start = result.history.descent_start
    descent = [c for c in calls if c[0] > start]
    assert [it for it, _ in descent] == list(range(start + 1, result.iterations + 1))
    np.testing.assert_array_equal([err for _, err in descent],
                                  result.history.error_norm[start + 1:])


def test_length_does_not_depend_on_the_scaling_of_the_basis():
    # JP's metric is the Gram matrix, which transforms with the basis: the descent is the same
    # in either basis up to round-off. With tol = 1e-6 the end point may move within the
    # tolerance, and the length with it by ‖μ‖ tol ~ 1e-5; tol = 1e-8 pins it
    listed = make_paper_problem()
    orthonormal = make_paper_problem(orthonormal=True)
    # the orthonormal λ0 is the listed one divided by the basis' scale: the same u(t)
    t = np.linspace(0.0, listed.T, 17)
    np.testing.assert_allclose(orthonormal.basis.controls(orthonormal.lambda0, t, 2),
                               listed.basis.controls(listed.lambda0, t, 2), rtol=0, atol=1e-15)
    options = PlanOptions(objective="length", tol=1e-8)
    a, b = plan(listed, "JP", options), plan(orthonormal, "JP", options)
    assert a.converged and b.converged, (a.message, b.message)
    assert b.objective_value == pytest.approx(a.objective_value, rel=1e-6)
    # the same trajectory, up to the directions in which the length is nearly flat
    np.testing.assert_allclose(b.trajectory.x, a.trajectory.x, rtol=0, atol=1e-4)


def test_max_descent_one_stalls_at_a_feasible_shorter_plan(paper, plain_ab):
    options = PlanOptions(objective="length", max_descent=1)
    result = plan(paper, "GLJI_AB", options)
    assert result.status is Status.STALLED
    assert not result.converged
    assert result.descent.status is Status.STALLED
    assert result.descent.iterations == 1
    assert result.error_norm <= options.tol
    assert result.objective_value <= plain_ab.length
    assert result.projected_gradient > options.objective_tol
    assert "max_descent = 1" in result.message and "projected gradient" in result.message
    assert "max_descent = 1" in result.descent.detail
    assert result.to_dict()["status"] == "stalled"


def test_no_descent_without_an_objective_or_convergence(paper, plain_ab):
    assert plain_ab.objective is None and plain_ab.descent is None
    assert plain_ab.objective_value is None and plain_ab.projected_gradient is None
    # an unconverged plain plan is returned as it is, without a descent
    short = plan(paper, "GLJI_AB", PlanOptions(objective="length", max_iter=5))
    assert short.status is Status.MAX_ITER
    assert short.descent is None and short.iterations == 5


def test_identical_runs_are_bit_identical(paper, shortest_ab):
    again = plan(paper, "GLJI_AB", PlanOptions(objective="length"))
    np.testing.assert_array_equal(again.lam, shortest_ab.lam)
    assert again.objective_value == shortest_ab.objective_value
    np.testing.assert_array_equal(again.history.projected_gradient,
                                  shortest_ab.history.projected_gradient)


# -- bad options --------------------------------------------------------------------------------

@pytest.mark.parametrize("name, value", [
    ("objective", "bogus"), ("objective", "Length"), ("objective", 3),
    ("eta", -1.0), ("eta", math.nan), ("eta", 0.0), ("eta", math.inf), ("eta", True),
    ("objective_tol", 0.0), ("objective_tol", -1.0), ("objective_tol", math.nan),
    ("objective_tol", math.inf),
    ("max_descent", 0), ("max_descent", -3), ("max_descent", 2.5), ("max_descent", True),
    ("smoothing", -1.0), ("smoothing", math.nan), ("smoothing", math.inf), ("smoothing", "0"),
])
def test_bad_descent_options_are_named(name, value):
    with pytest.raises(ValueError, match=name):
        PlanOptions(**{name: value})


def test_good_descent_options():
    options = PlanOptions(objective="kinetic", eta=0.5, objective_tol=1e-8, max_descent=1,
                          smoothing=0.0)
    assert (options.objective, options.eta, options.objective_tol, options.max_descent,
            options.smoothing) == ("kinetic", 0.5, 1e-8, 1, 0.0)
    default = PlanOptions()
    assert default.objective is None and default.eta == 1 and default.objective_tol == 1e-6
    assert default.max_descent == 500 and default.smoothing is None


# -- what a branch search counts: a synthetic branch rule on a linear system ---------------------
#    x' = u (n = m = 2), y = x1 (r = 1). x2(T) = T λ[5] (the constant coefficient of u2) is
#    free, and JP's correction λ ← λ − γ J#e changes λ[0] alone (J = (T, 0, …, 0) over whole
#    periods), so the plain plan from λ0 ends with x2(T) = T λ0[5] exactly: the sign of λ0[5],
#    not the branch the start is said to aim at, decides the "branch" (the sign of x2(T)) its
#    plan ends in. With u constant the length is T √(u1² + u2²), u1 = (y_d − x0_1)/T, to
#    within ‖e‖ <= tol (u1 is off by at most ‖e‖/T, which moves the length by at most ‖e‖).

Y_SIDE = np.array([0.6])


def _side(x):
    return "up" if x[1] > 0 else "down"


@pytest.fixture(scope="module")
def sides():
    return linear_problem(ZERO, EYE, [[1.0, 0.0]], np.zeros(2), Y_SIDE, T_LIN,
                          name="x' = u, y = x1")


def _side_start(label, aim, u2, bound):
    lam = np.zeros(10)
    lam[5] = u2
    return Start(label=label, lambda0=lam, bound=bound, aim=aim)


def _side_length(u2):
    return T_LIN * math.hypot(Y_SIDE[0] / T_LIN, u2)


def _python_loop(problem, inverse, options, lambda0):
    return plan(problem, inverse, dataclasses.replace(options, loop="python"), lambda0=lambda0)


def test_search_counts_only_the_plans_that_end_in_the_target(sides):
    # a start aimed at "up" whose plan ends "down" is the shortest, and its length is below
    # the bound of the start that does end "up": counted, or pruning against it, it would win
    starts = [_side_start("up", "up", 0.2, 0.65), _side_start("up, ends down", "up", -0.05, 0.0),
              _side_start("up, far", "up", 0.5, 0.7)]
    assert _side_length(-0.05) < 0.65 < _side_length(0.2) and 0.7 < _side_length(0.2)
    options = PlanOptions()
    result, tried = plan_best(_python_loop, sides, "JP", options, starts, workers=1,
                              branch_of=_side, target="up")
    assert result.status is Status.CONVERGED, result.message
    assert result.start == "up" and result.branch == _side(result.trajectory.x[-1]) == "up"
    assert result.length == pytest.approx(_side_length(0.2), abs=options.tol)
    by_label = {t.label: t for t in tried}
    stray = by_label["up, ends down"]
    assert (stray.status, stray.aim, stray.branch, stray.counted) == ("converged", "up", "down",
                                                                      False)
    assert stray.score == pytest.approx(_side_length(-0.05), abs=options.tol)
    assert stray.score < result.length  # shorter, and not the answer: it ends elsewhere
    for label in ("up", "up, far"):  # planned: the stray's score prunes nothing
        assert by_label[label].counted and by_label[label].branch == "up"
    assert by_label["up, far"].score == pytest.approx(_side_length(0.5), abs=options.tol)
    entry = dataclasses.replace(result, tried=tuple(tried)).to_dict()
    assert {(d["label"], d["aim"], d["branch"], d["counted"]) for d in entry["starts"]} == {
        ("up", "up", "up", True), ("up, ends down", "up", "down", False),
        ("up, far", "up", "up", True)}
    json.dumps(entry, allow_nan=False)
    # without a target (--end-branch auto) every converged plan counts: the stray wins
    anywhere, _ = plan_best(_python_loop, sides, "JP", options, starts, workers=1,
                            branch_of=_side)
    assert anywhere.start == "up, ends down" and anywhere.branch == "down" and anywhere.converged
    # what the plan command prints of the search says where each start ended
    text = search_lines("JP", result, tried, "up")
    assert "start 'up, ends down' (aimed at up): converged, ended in down" in text
    assert "not counted for up" in text and "best in up from 'up', ends in up" in text
    table = search_table([dataclasses.replace(result, tried=tuple(tried))])
    (row,) = [line for line in table.splitlines() if "up, ends down" in line]
    assert row.split()[4:6] == ["up", "converged"] and row.split()[6] == "down"


def test_search_without_a_plan_in_the_target_says_so(sides):
    starts = [_side_start("up, ends down", "up", -0.05, 0.0),
              _side_start("up, ends down too", "up", -0.3, 0.0)]
    result, tried = plan_best(_python_loop, sides, "JP", PlanOptions(), starts, workers=1,
                              branch_of=_side, target="up")
    assert result.status is Status.OTHER_BRANCH and not result.converged
    assert result.branch == "down" and result.start == "up, ends down"
    assert "asked for up, x(T) is in down" in result.message
    assert "no start's plan ended there" in result.message
    assert result.to_dict()["status"] == "other_branch"
    assert all(t.status == "converged" and not t.counted for t in tried)
    # one start (--windings 0): the same status when its plan ends elsewhere
    robot = types.SimpleNamespace(system=types.SimpleNamespace(
        model=types.SimpleNamespace(branch_of=_side)))
    plain = _python_loop(sides, "JP", PlanOptions(), starts[0].lambda0)
    single = with_branch(robot, plain, "up, ends down", "up")
    assert single.status is Status.OTHER_BRANCH and single.branch == "down"
    assert with_branch(robot, plain, "up, ends down", "down").status is Status.CONVERGED
    assert with_branch(robot, plain, "up, ends down", None).status is Status.CONVERGED
    with pytest.raises(ValueError, match="target branch needs branch_of"):
        plan_best(_python_loop, sides, "JP", PlanOptions(), starts, target="up")


def test_a_diverged_starts_score_is_null_in_the_json():
    record = Tried("far", 3.0, "diverged", math.nan, None, "up").to_dict()
    assert record["score"] is None and record["status"] == "diverged"
    json.dumps(record, allow_nan=False)
    assert Tried("near", 1.0, "converged", 2.5, "up", "up", True).to_dict()["score"] == 2.5


# -- end branches and branch and bound ----------------------------------------------------------

def _label(branch, k1, k2):
    return branch if (k1, k2) == (0, 0) else f"{branch} {k1:+d},{k2:+d}"


def _sin_theta2_branch(x):
    """The branch by the elbow's side: elbow-up ⟺ sin θ2 < 0 (models.src_ik's convention)."""
    return "elbow-up" if math.sin(x[2]) < 0 else "elbow-down"


def test_auto_starts_bound_the_length_by_the_straight_line(paper):
    starts = end_branch_starts(paper, "auto", "length")
    assert len(starts) == 18
    expected = {}
    for branch, x_ik in ik_solutions(paper.y_d).items():
        # the IK solution reaches y_d, and its nearest lift differs from it by whole turns
        np.testing.assert_allclose(paper.system.k(x_ik), paper.y_d, atol=1e-12)
        lifted = nearest_lift(paper.x0, x_ik)
        turns = (lifted - x_ik) / (2 * math.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)
        assert np.all(np.abs(lifted[1:] - paper.x0[1:]) <= math.pi + 1e-12)
        for k1, k2 in itertools.product((-1, 0, 1), repeat=2):
            x_end = lifted + 2 * math.pi * np.array([0.0, k1, k2])
            np.testing.assert_allclose(paper.system.k(x_end), paper.y_d, atol=1e-12)
            expected[_label(branch, k1, k2)] = float(np.linalg.norm(x_end - paper.x0))
    assert sorted(s.label for s in starts) == sorted(expected)
    for s in starts:
        assert s.bound == pytest.approx(expected[s.label], rel=1e-12), s.label
        assert s.lambda0.shape == (paper.s,) and np.all(np.isfinite(s.lambda0))
    # the kinetic bound is ‖x_end − x0‖²/T (Cauchy–Schwarz), the energy has none
    kinetic = {s.label: s.bound for s in end_branch_starts(paper, "auto", "kinetic")}
    for label, distance in expected.items():
        assert kinetic[label] == pytest.approx(distance**2 / paper.T, rel=1e-12)
    assert all(s.bound == 0.0 for s in end_branch_starts(paper, "auto", "energy"))


def test_branch_and_bound_returns_the_best_converged_plan(paper):
    starts = end_branch_starts(paper, "auto", "length")
    # two threads, whatever the machine: which starts the bound prunes depends on the batches
    result, tried = plan_best(plan, paper, "GLJI_AB", PlanOptions(objective="length"), starts,
                              workers=2, branch_of=branch_of)
    assert result.status is Status.CONVERGED, result.message
    assert result.error_norm <= 1e-6 and result.projected_gradient <= 1e-6
    assert sorted(t.label for t in tried) == sorted(s.label for s in starts)
    bounds = {s.label: s.bound for s in starts}
    planned = [t for t in tried if t.status != "pruned"]
    pruned = [t for t in tried if t.status == "pruned"]
    assert planned and pruned  # the bound saved some of the 18 plans
    for t in tried:
        assert t.bound == bounds[t.label]
    # the straight line to the nearest lift of a branch bounds every plan that ends in it
    # (any end state in a branch is one of its lifts); a plan may end at another lift than
    # its start aimed at, so its own start's bound need not hold. x(T) is within ‖e‖ <= tol
    # of y_d, i.e. within ~tol/σ_min(C) of an end state: 1e-5 (σ_min(C) = 0.44 at both IK
    # solutions of y_d) is far below the gap to any length here
    nearest = {b: min(s.bound for s in starts if s.aim == b) for b in ("elbow-up", "elbow-down")}
    for t in planned:
        assert t.score is not None and t.branch in ("elbow-up", "elbow-down")
        assert t.aim == t.label.split(" ")[0] and t.counted == (t.status == "converged")
        if t.counted:  # auto: every converged plan counts, whichever branch it ends in
            assert result.objective_value <= t.score
            assert t.score >= nearest[t.branch] - 1e-5
    for t in pruned:
        assert t.score is None and t.bound >= result.objective_value and not t.counted
    # the plan comes from a start that was planned, and ends in the branch it reports
    assert result.start in {t.label for t in planned}
    (chosen,) = [t for t in tried if t.label == result.start]
    assert chosen.score == result.objective_value and chosen.branch == result.branch
    x_end = result.trajectory.x[-1]
    assert result.branch == _sin_theta2_branch(x_end) == branch_of(x_end)
    assert result.to_dict()["branch"] == result.branch
    # no plan beats the straight line to the nearest end state of its branch
    assert result.objective_value >= nearest[result.branch] - 1e-5
    # the sweeps are those of the whole search
    assert result.sweeps >= result.descent.sweeps


def test_branch_starts_are_its_windings_nearest_lift_first(paper):
    x_ik = ik_solutions(paper.y_d)["elbow-up"]
    lifted = nearest_lift(paper.x0, x_ik)
    for windings in (1, 2):
        starts = end_branch_starts(paper, "elbow-up", "length", windings)
        assert len(starts) == (2 * windings + 1) ** 2  # each of θ1, θ2 wound by -k..k turns
        assert starts[0].label == "elbow-up"
        expected = {_label("elbow-up", k1, k2): float(np.linalg.norm(
                        lifted + 2 * math.pi * np.array([0.0, k1, k2]) - paper.x0))
                    for k1, k2 in itertools.product(range(-windings, windings + 1), repeat=2)}
        assert {s.label: s.bound for s in starts} == pytest.approx(expected, rel=1e-12)
    (alone,) = end_branch_starts(paper, "elbow-up", "length", 0)
    assert alone.label == "elbow-up"
    # windings is a whole number of turns, 0 to MAX_WINDINGS
    for bad in (-1, 4, 1.5, True, "1"):
        with pytest.raises(ValueError, match="windings must be a whole number of turns"):
            end_branch_starts(paper, "elbow-up", "length", bad)


def test_branch_search_keeps_the_shortest_plan_that_ends_in_the_branch(paper):
    """Over the windings of elbow-down, only the plans that end in elbow-down count, wherever
    the others went; the best of them is a local minimum of the length by SLSQP (an independent
    solver) started at it, and shorter than the plan from the nearest lift: on the paper's
    problem a turn of the elbow shortens the motion.

    Which branch a start far from its end state reaches can turn on the last bits of the
    arithmetic (the optimizer from 'elbow-down -1,+0' ends elbow-down on one CPU, elbow-up on
    another), so no such outcome is asserted. What is asserted holds whatever they reach: the
    kept plan ends in elbow-down and is no longer than any other that does; the nearest lift
    (the smallest bound, always planned) and the '+0,+1' winding end in elbow-down, outcomes
    that stay the same when λ0 is perturbed by 1e-9 and by 1e-7 relative (checked when this
    test was written), 10⁷ times more than the round-off that differs between CPUs."""
    starts = end_branch_starts(paper, "elbow-down", "length")
    found, tried = plan_best(plan, paper, "GLJI_AB", PlanOptions(objective="length"), starts,
                             workers=2, branch_of=branch_of, target="elbow-down")
    assert found.status is Status.CONVERGED, found.message
    assert found.branch == branch_of(found.trajectory.x[-1]) == "elbow-down"
    assert found.error_norm <= 1e-6 and found.projected_gradient <= 1e-6
    assert sorted(t.label for t in tried) == sorted(s.label for s in starts)
    for t in tried:  # every start aimed at elbow-down; it counts only if its plan ended there
        assert t.aim == "elbow-down"
        assert t.counted == (t.status == "converged" and t.branch == "elbow-down"), t
        if t.counted:
            assert found.objective_value <= t.score
    (chosen,) = [t for t in tried if t.label == found.start]
    assert chosen.counted and chosen.score == found.objective_value
    by_label = {t.label: t for t in tried}
    nearest, wound = by_label["elbow-down"], by_label["elbow-down +0,+1"]
    assert nearest.counted and wound.counted
    assert found.objective_value <= wound.score < 0.9 * nearest.score

    # SLSQP started at the kept plan stays at its minimum (‖Δλ‖ ~ 1e-7)
    reference = optimize(paper, "length", starts={"plan": found.lam}, random_starts=0,
                         branch_of=branch_of)
    (polished,) = [o for o in reference.starts if o.label == "plan"]
    assert polished.converged and polished.branch == "elbow-down", polished.message
    tolerance = _first_order_gap(paper, found, polished, reference.smoothing)
    assert abs(polished.length - found.length) <= tolerance

    # the optimizer from the same nine starts counts each where it ended, never where it aimed
    with warnings.catch_warnings():  # far windings refine the optimizer's sweep to round-off
        warnings.simplefilter("ignore", RuntimeWarning)
        searched = optimize(paper, "length", starts={s.label: s.lambda0 for s in starts},
                            aims={s.label: s.aim for s in starts}, random_starts=0,
                            branch_of=branch_of)
    aimed = [o for o in searched.starts if o.aim == "elbow-down"]
    assert len(aimed) == 9
    ended_down = [o for o in searched.starts if o.converged and o.branch == "elbow-down"]
    assert ended_down  # the nearest lift's, at least (its outcome is stable, as above)
    down = searched.branch("elbow-down")
    assert branch_of(down.x_T) == "elbow-down" and down.starts == len(ended_down)
    assert all(down.value <= o.value for o in ended_down)
    assert down.aimed == 9
    assert down.strayed == sum(o.converged and o.branch != "elbow-down" for o in aimed)
    assert {o.label for o in searched.strays} == {o.label for o in aimed if o.strayed}


def test_elbow_down_start_ends_elbow_down(paper):
    # one start, the nearest lift's straight line (2.0 from x0): its plan ends in elbow-down
    # also from λ0 perturbed by 1e-9 and 1e-7 relative (checked when this test was written),
    # so not by the grace of round-off; the far windings' are not asserted anywhere
    starts = end_branch_starts(paper, "elbow-down", windings=0)
    assert [s.label for s in starts] == ["elbow-down"]
    (start,) = starts
    x_end = nearest_lift(paper.x0, ik_solutions(paper.y_d)["elbow-down"])
    assert start.bound == pytest.approx(np.linalg.norm(x_end - paper.x0), rel=1e-12)
    result = plan(paper, "GLJI_AB", PlanOptions(objective="length"), lambda0=start.lambda0)
    assert result.status is Status.CONVERGED, result.message
    x_T = result.trajectory.x[-1]
    assert branch_of(x_T) == _sin_theta2_branch(x_T) == "elbow-down"
    assert result.objective_value >= start.bound


def test_check_end_branch_refuses_robots_without_branches_and_unknown_names(paper, integrator):
    # the shipped SSRMS-type arm, an MJCF robot: its IK branches are not known (the robot
    # only; a problem of it would compile its kinematics, ~25 s on a cold cache)
    ssrms = MJCFRobot.from_file(model_path("ssrms"), ee_site="ee")
    assert ssrms.branches == ()
    for choice in ("auto", "nearest", "elbow-up"):
        with pytest.raises(ValueError, match="no known inverse-kinematics branches"):
            check_end_branch(ssrms, choice)
    # nor are those of a system without a robot model
    with pytest.raises(ValueError, match="no known inverse-kinematics branches"):
        end_branch_starts(integrator, "auto", "length")
    for choice in ("bogus", "Elbow-up", "singular", ""):
        with pytest.raises(ValueError, match=f"no branch '{choice}'"):
            check_end_branch(paper.system.model, choice)
    for choice in ("elbow-up", "elbow-down", "nearest", "auto"):
        check_end_branch(paper.system.model, choice)  # accepted
    with pytest.raises(ValueError, match="no branch 'bogus'"):
        end_branch_starts(paper, "bogus")


def test_nearest_start_is_the_closest_end_state(paper):
    (start,) = end_branch_starts(paper, "nearest", "length")
    distances = {b: np.linalg.norm(nearest_lift(paper.x0, x) - paper.x0)
                 for b, x in ik_solutions(paper.y_d).items()}
    assert start.label == min(distances, key=distances.get)
    assert start.bound == pytest.approx(min(distances.values()), rel=1e-12)
