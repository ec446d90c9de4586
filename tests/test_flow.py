"""The flow's limit (12), `method="flow"`.

References: on a linear system the path dλ/ds = −J# e0 has constant right-hand side, so its
end is λ0 − W⁻¹Jᵀ(JW⁻¹Jᵀ)⁻¹e0 in closed form (tests/test_linear_closed_form.py computes J and
W without the kernel); on the paper's problem the defining property e(λ(s)) = (1 − s) e0 of
the exact path, and the independence of the limit from the path tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_linear_closed_form import (  # noqa: F401
    C_MAT,
    LAMBDA0,
    Y_D,
    _problem,
    case,  # noqa: F401
    lti_system,
)

import gljmpa.planner as planner
from gljmpa.planner.flow import FlowOptions, plan_flow


def test_linear_path_is_exact(lti_system, case):  # noqa: F811
    weights, cf, J, W = case
    problem = _problem(lti_system, lambda0=LAMBDA0)
    e0 = C_MAT @ cf.x_T(LAMBDA0) - Y_D
    Winv_Jt = np.linalg.solve(W, J.T)
    expected = LAMBDA0 - Winv_Jt @ np.linalg.solve(J @ Winv_Jt, e0)
    result = plan_flow(problem, weights)
    assert result.status is planner.Status.CONVERGED, result.message
    assert result.method == "flow"
    np.testing.assert_allclose(result.lam, expected, rtol=0, atol=1e-9 * np.abs(expected).max())
    # The exact path: e(λ(s)) = (1 − s) e0 at every accepted point, to round-off.
    assert result.flow.max_defect <= 1e-10 * np.linalg.norm(e0)
    assert result.flow.s[0] == 0.0 and result.flow.s[-1] == pytest.approx(1.0)
    assert result.flow.polish_iterations == 0  # nothing left to polish on a linear system


@pytest.fixture(scope="module")
def paper_flows(paper_problem):
    return {rtol: plan_flow(paper_problem, "GLJI_AB", flow=FlowOptions(rtol=rtol))
            for rtol in (1e-6, 1e-9)}


def test_paper_flow_converges_and_reaches_the_target(paper_flows, paper_problem):
    for result in paper_flows.values():
        assert result.status is planner.Status.CONVERGED, result.message
        assert result.error_norm <= 1e-10
        np.testing.assert_allclose(result.trajectory.y[-1], paper_problem.y_d, atol=1e-9)


def test_defect_stays_below_the_tolerance(paper_flows, paper_problem):
    # e(λ(s)) − (1 − s) e0 is the path's integration error, seen through J: bounded by the
    # path tolerance times a modest factor (relative to ‖e0‖, the scale of e along the path).
    e0 = paper_flows[1e-6].history.error_norm[0]
    for rtol, result in paper_flows.items():
        assert result.flow.max_defect <= 100 * rtol * max(1.0, e0), (rtol, result.flow)
        assert np.all(np.diff(result.flow.s) > 0)


def test_two_tolerances_give_the_same_limit(paper_flows):
    coarse, fine = paper_flows[1e-6], paper_flows[1e-9]
    # Both end on the same solution of k(x(T)) = y_d: the path's limit, to the accuracy of
    # the coarse path (the Newton polish only removes the residual along the same branch).
    np.testing.assert_allclose(coarse.lam, fine.lam, rtol=0, atol=1e-4 * np.abs(fine.lam).max())
    assert coarse.length == pytest.approx(fine.length, rel=1e-5)


def test_flow_limit_differs_from_the_euler_iterate(paper_flows, paper_problem):
    # docs/conventions.md §6: with γ = 0.02 the Euler iteration lands elsewhere than the limit.
    euler = planner.plan(paper_problem, "GLJI_AB")
    fine = paper_flows[1e-9]
    assert np.linalg.norm(euler.lam - fine.lam) > 1e-2 * np.linalg.norm(fine.lam)


@pytest.mark.parametrize("kwargs, message", [
    (dict(rtol=0), "rtol must be in"),
    (dict(rtol=0.5), "rtol must be in"),
    (dict(polish_tol=-1), "polish_tol must be in"),
    (dict(max_polish=0), "max_polish must be an integer >= 1"),
])
def test_bad_flow_options(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FlowOptions(**kwargs)


def test_flow_on_a_singular_system_reports_singular(singular_system):
    problem = planner.PlanningProblem(system=singular_system, x0=[0.0, 0.0], y_d=[1.0, 1.0],
                                      basis=planner.FourierBasis(T=1.0, harmonics=1))
    result = plan_flow(problem, "JP")
    assert result.status is planner.Status.SINGULAR
    assert "sigma_min" in result.message
    for array in (result.lam, result.error, result.history.error_norm):
        assert np.all(np.isfinite(array))


# -- the same statuses and caps as the Euler iteration --------------------------------------------


def test_flow_honours_max_steps(paper_problem):
    """The paper's GLJI3 path needs N = 256 steps part of the way (for the flow's 1e-12
    sweep accuracy, 128 at λ0): a cap of 128 stops it as inaccurate, naming where, as Euler
    does. (Before: the cap was ignored and the path refined to 256.)"""
    result = plan_flow(paper_problem, "GLJI3", planner.PlanOptions(max_steps=128))
    assert result.status is planner.Status.INACCURATE, result.message
    assert "max_steps = 128" in result.message and "at s = " in result.message
    assert result.steps == 128
    for array in (result.lam, result.error, result.history.error_norm):
        assert np.all(np.isfinite(array))


def test_a_refinement_that_cannot_reach_its_target_stops_the_plan(paper_problem):
    """refine_steps' SweepAccuracyError becomes the status inaccurate (it used to escape from
    plan_flow as an exception): an unreachable target with N <= 200 < 256 steps."""
    from gljmpa.planner.grid import SweepGrid
    from gljmpa.planner.result import PlanStop

    grid = SweepGrid(paper_problem, planner.named_weights("JP"),
                     planner.PlanOptions(max_steps=200), paper_problem.lambda0)
    ev = grid.evaluate(paper_problem.lambda0, "at lambda0")
    grid.tol = 1e-30  # no step count reaches this
    with pytest.raises(PlanStop) as stop:
        grid.refine(ev, 1.0, "at s = 0.5")
    assert stop.value.status is planner.Status.INACCURATE
    assert "at s = 0.5" in stop.value.detail and "N <= 200" in stop.value.detail


def test_a_spent_path_budget_has_its_own_status(paper_problem):
    result = plan_flow(paper_problem, "JP", flow=FlowOptions(max_path_sweeps=20))
    assert result.status is planner.Status.PATH_BUDGET
    assert result.message.startswith("stopped: the flow's path spent its sweep budget")
    assert "more than 20 sweeps before s = 1" in result.message
    assert "iteration cap" not in result.message
    assert result.gamma is None and result.to_dict()["gamma"] is None
