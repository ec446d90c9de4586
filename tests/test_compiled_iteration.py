"""The compiled iteration (13) against the Python loop it replaces: the same iterates, step
counts, statuses and sweeps, iterate by iterate (two implementations of one algorithm)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import gljmpa.models as models
from gljmpa.planner import TABLE_I, PlanOptions, plan
from gljmpa.planner.steps import choose_steps
from gljmpa.planner.tableau import get_tableau
from gljmpa.planner.weights import named_weights


def _both(problem, inverse, **options):
    compiled = plan(problem, inverse, PlanOptions(loop="compiled", **options))
    python = plan(problem, inverse, PlanOptions(loop="python", **options))
    return compiled, python


def _same(compiled, python, rtol=1e-12):
    assert compiled.status == python.status, (compiled.message, python.message)
    assert compiled.iterations == python.iterations
    assert compiled.sweeps == python.sweeps
    assert compiled.steps == python.steps
    for field in dataclasses.fields(python.history):
        a, b = getattr(compiled.history, field.name), getattr(python.history, field.name)
        assert a.shape == b.shape, field.name
        np.testing.assert_allclose(a, b, rtol=rtol, atol=1e-15, err_msg=field.name)
    np.testing.assert_allclose(compiled.lam, python.lam, rtol=rtol, atol=1e-14)


@pytest.mark.parametrize("inverse", TABLE_I)
def test_the_paper_experiment_is_the_same_iterate_by_iterate(inverse):
    compiled, python = _both(models.paper_problem(), inverse)
    assert python.converged
    _same(compiled, python)


@pytest.mark.parametrize("options", [
    {"max_iter": 7},                      # stops at the cap, mid-chunk
    {"max_iter": 0},                      # λ0 only
    {"gamma": 1.0, "tol": 1e-9},          # Newton-like steps, a finer tolerance
    {"steps": 16},                        # a fixed, coarse grid: no step control
    {"integrator": "rk4"},
])
def test_stops_and_step_control_agree(options):
    compiled, python = _both(models.paper_problem(), "GLJI_AB", **options)
    _same(compiled, python)


def test_a_far_target_with_a_fast_motion_refines_the_grid_the_same_way():
    # T = 4 s to the paper's target: the sweep needs more steps as λ grows.
    problem = models.paper_problem(T=4.0)
    at_start, _, _ = choose_steps(problem, named_weights("JP", 3, 2), problem.lambda0,
                                  get_tableau("dop853"), PlanOptions().sweep_tol)
    compiled, python = _both(problem, "JP", gamma=0.2)
    assert python.converged and python.steps >= 4 * at_start  # refined at least twice
    _same(compiled, python, rtol=1e-10)


def test_progress_sees_every_iterate_in_order():
    seen = []
    result = plan(models.paper_problem(), "LJI", PlanOptions(max_iter=60),
                  progress=lambda k, e: seen.append((k, e)))
    assert [k for k, _ in seen] == list(range(result.history.error_norm.size))
    np.testing.assert_array_equal([e for _, e in seen], result.history.error_norm)
