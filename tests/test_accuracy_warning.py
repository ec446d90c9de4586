"""A step count that cannot reach the requested sweep accuracy is said, never silent."""

from __future__ import annotations

import warnings

import pytest

import planner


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
