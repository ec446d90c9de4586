"""A step count that cannot reach the requested sweep accuracy is said, never silent."""

from __future__ import annotations

import warnings

import pytest

import gljmpa.planner as planner


def test_too_few_fixed_steps_warn(paper_problem):
    # 4 DOP853 steps over 20 s: the step-doubling estimate is far above 10 × sweep_tol.
    with pytest.warns(RuntimeWarning, match=r"exceeds 1e-09 \(10 × sweep_tol\) with steps = 4 "
                                            r"\(fixed\)"):
        planner.plan(paper_problem, "GLJI_AB", planner.PlanOptions(steps=4, max_iter=2))


def test_automatic_steps_do_not_warn(paper_problem):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        result = planner.plan(paper_problem, "GLJI_AB", planner.PlanOptions(max_iter=2))
    assert result.integration_error <= 10 * planner.PlanOptions().sweep_tol


def test_step_cap_stops_as_inaccurate(paper_problem):
    # Without a cap JP's sweep needs more than 64 steps somewhere along its path ...
    free = planner.plan(paper_problem, "JP", planner.PlanOptions(tol=1e-3))
    assert free.steps > 64
    # ... so with max_steps = 64 the iteration stops there, with the last accurate iterate.
    capped = planner.plan(paper_problem, "JP", planner.PlanOptions(tol=1e-3, max_steps=64))
    assert capped.status is planner.Status.INACCURATE
    assert "max_steps = 64" in capped.message
    assert capped.steps == 64 and 0 < capped.iterations < free.iterations
    assert capped.integration_error <= 10 * planner.PlanOptions().sweep_tol


def test_round_off_floor_stops_refinement_with_a_warning(paper_problem, monkeypatch):
    import gljmpa.planner.steps as steps_module

    # An estimate that stops shrinking (as round-off does) from 2^8 steps on.
    monkeypatch.setattr(steps_module, "richardson_error",
                        lambda coarse, fine, order: max(3e-10, 2.0 ** -coarse.steps))
    weights = planner.named_weights("JP")
    tableau = planner.tableau.get_tableau("dop853")
    with pytest.warns(RuntimeWarning, match="stagnates at 3e-10"):
        n, estimate, sweeps = steps_module.refine_steps(
            paper_problem, weights, paper_problem.lambda0, tableau, 1e-10, 8)
    assert n == 2**5  # the first N whose estimate reached the floor (2^-32 < 3e-10)
    assert estimate == 3e-10
    assert sweeps < 10  # stopped near 2^8, not doubled on to N_MAX = 2^16
