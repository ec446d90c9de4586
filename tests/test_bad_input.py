"""Failure paths: bad inputs raise the documented error with a useful message; singular and
diverging plans end with a status and a message, never with NaN."""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

import gljmpa.models as models
import gljmpa.planner as planner
from gljmpa.planner import Status


def assert_no_nan(result: planner.PlanResult) -> None:
    """Every number in a PlanResult is finite (integration_error may be +inf, never NaN)."""
    arrays = {"lam": result.lam, "error": result.error,
              **{f"history.{f.name}": getattr(result.history, f.name)
                 for f in dataclasses.fields(result.history)},
              **{f"trajectory.{f.name}": getattr(result.trajectory, f.name)
                 for f in dataclasses.fields(result.trajectory)}}
    for name, value in arrays.items():
        assert np.all(np.isfinite(value)), f"{name} is not finite: {value}"
    for name in ("length", "energy", "gamma", "wall_time"):
        assert math.isfinite(getattr(result, name)), name
    assert not math.isnan(result.integration_error)


def assert_consistent_history(result: planner.PlanResult) -> None:
    h = result.history
    K = result.iterations
    for name in ("error_norm", "length", "energy", "sigma_min"):
        assert getattr(h, name).shape == (K + 1,), name
    assert h.step_norm.shape == (K,)
    assert h.error_norm[-1] == pytest.approx(np.linalg.norm(result.error), rel=1e-12)


# -- the problem description -------------------------------------------------------------------

@pytest.mark.parametrize("field, value, match", [
    ("x0", [0.0, 0.0], r"x0 must have shape \(3,\), got \(2,\)"),
    ("x0", [[0.0, 0.0, 0.3]], r"x0 must have shape \(3,\), got \(1, 3\)"),
    ("x0", [0.0, math.nan, 0.3], r"x0 must be finite"),
    ("x0", ["a", 0.0, 0.3], r"x0 must be a vector of 3 numbers"),
    ("y_d", [0.0, 0.6], r"target y_d must have shape \(3,\), got \(2,\)"),
    ("y_d", [0.0, 0.6, math.inf], r"target y_d must be finite"),
    ("lambda0", np.zeros(9), r"lambda0 \(s = m \* 5\) must have shape \(10,\), got \(9,\)"),
    ("lambda0", np.r_[math.nan, np.zeros(9)], r"lambda0 \(s = m \* 5\) must be finite"),
])
def test_planning_problem_rejects_bad_fields(paper_problem, field, value, match):
    kwargs = dict(system=paper_problem.system, x0=paper_problem.x0, y_d=paper_problem.y_d,
                  basis=paper_problem.basis, lambda0=paper_problem.lambda0)
    kwargs[field] = value
    with pytest.raises(ValueError, match=match):
        planner.PlanningProblem(**kwargs)


@pytest.mark.parametrize("harmonics, s", [(0, 2)])
def test_too_small_a_basis_is_rejected(harmonics, s):
    """s = m · (2 · harmonics + 1) coefficients cannot steer r = 3 outputs when s < 3: J is
    r × s, M = J W⁻¹ Jᵀ is singular for every λ. Rejected before any sweep (it used to run
    and report singular)."""
    from gljmpa.models import paper_problem

    with pytest.raises(ValueError, match=rf"the basis is too small: s = m \* 1 = {s} .*r = 3"):
        paper_problem(harmonics=harmonics)


def test_planning_problem_needs_a_system(paper_problem):
    with pytest.raises(TypeError, match="system must be a ControlAffineSystem, got str"):
        planner.PlanningProblem(system="SRC", x0=paper_problem.x0, y_d=paper_problem.y_d,
                                basis=paper_problem.basis)


@pytest.mark.parametrize("lambda0", [np.zeros(3), np.full(10, math.nan)])
def test_plan_rejects_a_bad_lambda0(paper_problem, lambda0):
    with pytest.raises(ValueError, match=r"lambda0 must be a finite vector of shape \(10,\)"):
        planner.plan(paper_problem, "JP", lambda0=lambda0)


@pytest.mark.parametrize("y_d", [(0.0, 2.0, 0.0), (0.0, 0.001, 0.0), (1.0, 0.0, 0.0)])
def test_unreachable_src_target(y_d):
    # the end effector of a 2-link arm reaches the annulus |l1 − l2| <= r <= l1 + l2, here
    # [0.019, 1.219] m for l1 = 0.619 m, l2 = 0.6 m
    with pytest.raises(ValueError, match=r"outside the arm's reach .*\[0\.019, 1\.219\]"):
        models.paper_problem(y_d=y_d)


def test_reachable_src_targets_are_accepted():
    for y_d in ((0.0, 0.6, 0.0), (2.0, 0.0, 1.2), (0.0, -0.02, 0.0)):
        assert models.paper_problem(y_d=y_d).y_d.tolist() == list(y_d)


# -- options ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(gamma=0.0), r"gamma must be > 0, got 0\.0"),
    (dict(gamma=-0.02), r"gamma must be > 0"),
    (dict(gamma=1.5), r"gamma must be <= 1"),
    (dict(gamma=math.nan), r"gamma must be a finite number"),
    (dict(gamma="0.1"), r"gamma must be a finite number"),
    (dict(tol=0.0), r"tol must be > 0"),
    (dict(tol=-1e-6), r"tol must be > 0"),
    (dict(integrator="euler"), r"integrator must be one of .*dop853.*, got 'euler'"),
    (dict(integrator="RK4 "), r"integrator must be one of"),
    (dict(max_iter=-1), r"max_iter must be an integer >= 0"),
    (dict(max_iter=2.5), r"max_iter must be an integer >= 0"),
    (dict(steps=0), r"steps must be an integer >= 1"),
    (dict(samples=1), r"samples must be an integer >= 2"),
    (dict(divergence=1.0), r"divergence must be > 1"),
    (dict(sweep_tol=1e-6, tol=1e-6), r"sweep_tol \(1e-06\) must be below tol \(1e-06\)"),
    (dict(singular_tol=0.0), r"singular_tol must be > 0"),
    # singular_tol is in the open interval (0, 1): 1.0 itself is rejected, and the message
    # must not claim that "<= 1.0" is allowed
    (dict(singular_tol=1.0), r"singular_tol must be < 1"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        planner.PlanOptions(**kwargs)


def test_good_option_edges():
    assert planner.PlanOptions(gamma=1.0).gamma == 1.0
    assert planner.PlanOptions(max_iter=0).max_iter == 0
    assert planner.PlanOptions(integrator="rk4").integrator == "rk4"


def test_unknown_option_is_an_error():
    with pytest.raises(TypeError, match="unexpected keyword argument 'gama'"):
        planner.PlanOptions(gama=0.1)
    with pytest.raises(TypeError, match="positional"):
        planner.PlanOptions(0.1)
    options = planner.PlanOptions()
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.gamma = 0.5


# -- singular Jacobians --------------------------------------------------------------------------

def test_glji_step_raises_on_singular_inputs():
    W = np.eye(3)
    with pytest.raises(planner.SingularStepError, match=r"sigma_min\(J\) = 0\b") as info:
        planner.glji_step(np.array([[1.0, 0, 0], [0, 0, 0]]), W, np.ones(2), 0.1, 1e-9)
    assert info.value.sigma_min == 0.0
    with pytest.raises(planner.SingularStepError, match="W is not positive definite"):
        planner.glji_step(np.eye(2, 3), np.diag([1.0, 0.0, -1.0]), np.ones(2), 0.1, 1e-9)
    # r > s: rank J < r whatever J is ("singular" alone would match any of the messages)
    with pytest.raises(planner.SingularStepError, match="J is 3 x 2, more outputs than"):
        planner.glji_step(np.ones((3, 2)), np.eye(2), np.ones(3), 0.1, 1e-9)
    # nearly singular: σ_min/σ_max = 1e-12 below singular_tol
    J = np.diag([1.0, 1e-12])
    with pytest.raises(planner.SingularStepError, match=r"1e-12 < 1e-09"):
        planner.glji_step(J, np.eye(2), np.ones(2), 0.1, 1e-9)


def test_rank_deficient_system_is_reported_singular(singular_system):
    # x1' = u1, x2' = 0, y = x: Z(T) has a zero second row, σ_min(J) = 0 exactly.
    T, lam0 = 2.0, np.array([0.3, 0.1, -0.2])
    basis = planner.FourierBasis(T=T, harmonics=1)
    problem = planner.PlanningProblem(system=singular_system, x0=[0.5, -1.0], y_d=[1.0, 0.0],
                                      basis=basis, lambda0=lam0)
    result = planner.plan(problem, "JP")
    assert result.status is Status.SINGULAR
    assert "iteration 0" in result.message and "sigma_min" in result.message
    assert result.iterations == 0
    np.testing.assert_array_equal(result.lam, lam0)
    # x1(T) = x1(0) + ∫ u1 dt = 0.5 + T λ[0] (sin, cos integrate to 0 over a period); x2 = −1
    np.testing.assert_allclose(result.error, [0.5 + T * 0.3 - 1.0, -1.0], atol=1e-12)
    assert result.history.sigma_min[0] == pytest.approx(0.0, abs=1e-15)
    assert_no_nan(result)
    assert_consistent_history(result)


def test_stretched_src_arm_is_reported_singular():
    # docs/conventions.md §7. With a3 = 0 there is no drift; with u2 ≡ 0 and θ2(0) = 0 the arm stays
    # stretched, θ2(T) = 0, where det ∂(x_e, y_e)/∂(θ1, θ2) = l1 l2 sin θ2 = 0: rank J <= 2 < 3.
    lam0 = np.array([0.0, 0.04, 0, 0, 0, 0, 0, 0, 0, 0])
    problem = models.paper_problem(a3=0.0, x0=(0.0, 0.0, 0.0), lambda0=lam0)
    result = planner.plan(problem, "GLJI_AB")
    assert result.status is Status.SINGULAR, result.message
    assert "iteration 0" in result.message and "sigma_min" in result.message
    assert result.trajectory.x[-1][2] == 0.0
    assert result.history.sigma_min[0] < 1e-12
    assert_no_nan(result)
    assert_consistent_history(result)


# -- diverging systems: x' = x² + u (finite escape time 1/x0 at u = 0) -------------------------

@numba.njit
def _riccati_f(x, p):
    return np.array([x[0] * x[0]])


@numba.njit
def _unit_g(x, p):
    return np.ones((1, 1))


@numba.njit
def _identity(x, p):
    return x.copy()


@pytest.fixture(scope="module")
def riccati():
    return planner.ControlAffineSystem(n=1, m=1, r=1, drift=_riccati_f, input_matrix=_unit_g,
                                       output=_identity, name="riccati x' = x^2 + u")


def _riccati_problem(system, x0, y_d):
    return planner.PlanningProblem(system=system, x0=[x0], y_d=[y_d],
                                   basis=planner.FourierBasis(T=1.0, harmonics=1))


def test_escape_before_T_at_lambda0_with_fixed_steps(riccati):
    problem = _riccati_problem(riccati, 2.0, 1.0)  # x(t) = 2/(1 − 2t) escapes at t = 0.5
    with pytest.raises(ValueError, match=r"sweep at lambda0 is not finite"):
        planner.plan(problem, "JP", planner.PlanOptions(steps=100))


def test_escape_before_T_at_lambda0_with_default_options(riccati):
    # Same failure with the default (automatic) step selection: the message must say that the
    # sweep is not finite, not blame the integration accuracy.
    problem = _riccati_problem(riccati, 2.0, 1.0)
    not_finite = r"the sweep (at lambda0 |at this λ )?is not finite"
    with pytest.raises(ValueError, match=not_finite) as info:
        planner.plan(problem, "JP")
    assert "accura" not in str(info.value)


@pytest.mark.parametrize("steps", [None, 200])
def test_divergence_during_the_iteration(riccati, steps):
    # From x0 = 0.9 (no escape before T = 1 at u = 0: x(1) = 0.9/(1 − 0.9) = 9) a full Newton
    # step towards y_d = 100 overshoots into a control whose solution escapes before T.
    problem = _riccati_problem(riccati, 0.9, 100.0)
    result = planner.plan(problem, "JP", planner.PlanOptions(gamma=1.0, steps=steps))
    assert result.status is Status.DIVERGED
    assert "iteration 1" in result.message
    # the result holds the last finite iterate, λ0 = 0, and its error x(1) − y_d = 9 − 100
    np.testing.assert_array_equal(result.lam, np.zeros(3))
    np.testing.assert_allclose(result.error, [9.0 - 100.0], rtol=1e-9)
    assert_no_nan(result)


def test_error_growth_beyond_the_divergence_factor(paper_problem):
    # On the paper's problem ‖e‖ grows by ~25 % at iteration 2 (the iterate passes close to a
    # singular configuration at θ = 1); a divergence factor of 1.1 declares that diverged.
    result = planner.plan(paper_problem, "JP", planner.PlanOptions(divergence=1.1))
    assert result.status is Status.DIVERGED
    e = result.history.error_norm
    assert e[-1] > 1.1 * e[0] and np.all(e[:-1] <= 1.1 * e[0])
    assert f"iteration {result.iterations}" in result.message and "exceeds" in result.message
    assert_no_nan(result)
    assert_consistent_history(result)
