"""A replan's fine check keeps the whole plan's spacing (planner.constrained.check_steps).

Expected values by hand: SPOT's plan checks 2000 steps on [0, 40 s], 20 ms apart; a replan
from t = 10 s checks [10, 40 s] at the same 20 ms, 1500 steps, and one from t = 39.5 s the
floor of 256 steps (MIN_SAMPLES), not 2000 on its half second."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def spot():
    from gljmpa.models.mjcf_example import mjcf_problem
    from gljmpa.models.robot_constraints import constrained_problem
    from gljmpa.planner import PlanOptions, plan

    problem = constrained_problem(mjcf_problem("spot"), "auto",
                                  example={"rate": 0.5235987755982988, "clearance": 0.01})
    result = plan(problem, "JP", PlanOptions(gamma=0.5))
    assert result.constraints["instants"] == 2001
    return problem, result.lam


@pytest.mark.parametrize(("start", "steps"), [(0.0, 2000), (10.0, 1500), (39.5, 256)])
def test_a_replan_is_checked_at_the_plans_spacing(spot, start, steps):
    from gljmpa.planner import PlanOptions, plan
    from gljmpa.planner.constrained import check_steps
    from gljmpa.planner.sweep import run_sweep
    from gljmpa.planner.tableau import get_tableau
    from gljmpa.validation.replanning import tail_problem

    problem, lam = spot
    assert problem.T == 40.0
    sw = run_sweep(problem, None, lam, steps=8000, tableau=get_tableau("dop853"),
                   sensitivities=False, record=True)
    x = sw.xs[int(round(start / problem.T * 8000))]
    tail = tail_problem(problem.system, problem, start, x, lam)
    assert check_steps(tail) == steps
    result = plan(tail, "JP", PlanOptions(gamma=1.0, max_iter=5))
    assert result.constraints is not None
    assert result.constraints["instants"] == steps + 1
    # from the plan's own state the tail is the plan: every margin as the plan's check found
    assert result.constraints["admissible"]
    assert np.isfinite(result.error_norm)
