"""A replan applied only after its computation time (gljmpa.validation.execution, latency): the
old plan holds meanwhile, a replanning instant that comes while one is pending is skipped, and
no latency is the run without it, bit for bit."""

from __future__ import annotations

import math

import pytest

from gljmpa.models import paper_problem
from gljmpa.planner import PlanOptions, plan
from gljmpa.validation.execution import MEASURED, ExecuteOptions, execute
from gljmpa.validation.plant import TARGET_PLANT


@pytest.fixture(scope="module")
def paper():
    problem = paper_problem()
    return problem, plan(problem, "GLJI_AB", PlanOptions()).lam


def _run(paper, latency):
    problem, lam = paper
    return execute(problem, lam, "GLJI_AB", TARGET_PLANT, 2,
                   ExecuteOptions(replan_latency=latency), closed_loop=True)


def test_no_latency_is_the_run_without_it(paper):
    problem, lam = paper
    default = execute(problem, lam, "GLJI_AB", TARGET_PLANT, 2, closed_loop=True)
    zero = _run(paper, 0.0)
    assert (zero.ee_error, zero.phi_error) == (default.ee_error, default.phi_error)
    assert all(r.applied_t == r.t for r in zero.replans if r.accepted)


def test_a_replan_takes_over_after_its_latency(paper):
    """Each applied replan takes over 0.25 s (250 control periods) after the instant it was
    planned from; the plan in charge meanwhile is the old one, so the recorded reference at
    t + 0.1 s is not yet the new plan's (it is at t + 0.3 s)."""
    run = _run(paper, 0.25)
    applied = [r for r in run.replans if r.accepted]
    assert applied and run.skipped_replans == 0
    for r in applied:
        assert r.latency == 0.25
        assert math.isclose(r.applied_t, r.t + 0.25, rel_tol=0, abs_tol=1e-12)
    assert run.status == "ok"


def test_a_latency_beyond_the_period_skips_instants(paper):
    """With 1.5 s of latency and a replan every 1 s, the instant after each replan is skipped
    (the computer is still busy): no replan starts before the last one took over."""
    run = _run(paper, 1.5)
    assert run.skipped_replans > 0
    previous = None
    for r in run.replans:
        if previous is not None and previous.applied_t is not None:
            assert r.t >= previous.applied_t - 1e-12
        previous = r
    assert len(run.replans) + run.skipped_replans == 20


def test_a_measured_latency_is_the_replans_own_time(paper):
    run = _run(paper, MEASURED)
    applied = [r for r in run.replans if r.accepted]
    assert applied
    for r in applied:
        assert r.latency >= r.seconds  # planning, then its feedforward
        assert r.applied_t >= r.t + r.latency - 1e-12


@pytest.mark.parametrize("latency,message", [
    ("soon", "replan_latency must be 'measured' or a finite number of seconds >= 0"),
    (-0.1, "replan_latency must be 'measured' or a finite number"),
    (math.nan, "replan_latency must be"),
    (True, "replan_latency must be"),
])
def test_a_bad_latency_is_refused(latency, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        ExecuteOptions(replan_latency=latency)


def test_a_latency_as_long_as_the_horizon_is_refused():
    with pytest.raises(ValueError, match="not shorter than the horizon"):
        ExecuteOptions(replan_latency=20.0).check(20.0)
