"""`gljmpa bench --rows constraints`: the row's machinery on a reduced case (SPOT, 2 targets)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gljmpa.app import bench_constraints as bc
from gljmpa.planner import plan, strict_json


@pytest.fixture(scope="module")
def spot():
    return bc.spot_figures(targets=2)


def test_the_independent_clearance_is_the_planners_on_the_same_instants():
    # the planner's fine check and the row's MuJoCo loop pose the same 2001 states of a
    # 2000-step sweep: one geometry, so one smallest distance (round-off of the same calls)
    problem, options, _ = bc.cli_problem(["--model", "spot", "--constraints", "auto"])
    result = plan(problem, "GLJI_AB", options)
    assert result.converged and result.constraints["admissible"]
    found = bc.trajectory_clearance(problem, bc.fine_states(problem, result.lam, options))
    assert found["instants"] == 2001 and found["pairs"] == 3
    assert found["min_clearance"] == pytest.approx(result.constraints["min_clearance"],
                                                   abs=1e-9)
    assert found["min_clearance"] >= problem.constraints.clearance


def test_the_clearance_at_x0_is_the_examples_measured_one():
    # spot_robot.example.toml: at x0 the closest pair is link 1 and link 3, 0.2645 m apart
    problem, _, _ = bc.cli_problem(["--model", "spot"])
    found = bc.trajectory_clearance(problem, np.asarray(problem.x0)[None, :])
    assert found["pair"] == "link1/link3"
    assert found["min_clearance"] == pytest.approx(0.2645, abs=5e-5)


def test_the_random_targets_are_outputs_of_states_inside_the_joint_box():
    problem, _, _ = bc.cli_problem(["--model", "spot", "--constraints", "auto"])
    targets, _ = bc.spot_targets(problem, 3, seed=0)
    again, _ = bc.spot_targets(problem, 3, seed=0)
    assert all(np.array_equal(a, b) for a, b in zip(targets, again, strict=True))  # seeded
    rng = np.random.default_rng(0)
    bound = math.pi / 2 - bc.SPOT_MARGIN
    x = np.concatenate([[problem.y_d[0]], rng.uniform(-bound, bound, 3)])
    np.testing.assert_array_equal(targets[0], problem.system.k(x))


def test_the_reachable_targets_are_ends_of_motions_that_keep_every_limit():
    """Each target is y(T) of a drawn motion that, checked apart from the planner's constraint
    code (MuJoCo's distance on 2001 instants, the joint box, |u| on the same instants), keeps
    every limit: an admissible motion to it exists."""
    problem, options, _ = bc.cli_problem(["--model", "spot", "--constraints", "auto"])
    c = problem.constraints
    targets, redraws = bc.reachable_targets(problem, options, 2, seed=0)
    again, _ = bc.reachable_targets(problem, options, 2, seed=0)
    assert all(np.array_equal(a, b) for a, b in zip(targets, again, strict=True))  # seeded
    rng = np.random.default_rng(0)  # the draw, repeated: the first motion accepted
    m, size = problem.system.m, problem.basis.size
    t = np.linspace(0.0, problem.T, 2001)
    basis = problem.basis.evaluate(t)
    rate = float(np.min(c.input_limit))
    for _ in range(redraws + 1):  # the first target is one of the first redraws + 1 draws
        d = rng.normal(size=m * size)
        lam = d * rng.uniform(0.2, 0.9) * rate / np.abs(basis @ d.reshape(m, size).T).max()
        xs = bc.fine_states(problem, lam, options)
        if np.allclose(problem.system.k(xs[-1]), targets[0], rtol=0, atol=0):
            break
    else:
        pytest.fail("no drawn motion ends at the first target")
    u = basis @ lam.reshape(m, size).T
    assert np.abs(u).max() <= 0.9 * rate * (1 + 1e-12)
    assert np.all(np.abs(xs[:, 1:]) < math.pi / 2)
    assert bc.trajectory_clearance(problem, xs)["min_clearance"] >= c.clearance


def test_spot_rows_report_held_plans_and_the_unconstrained_violations(spot):
    assert spot["targets"] == 2 and spot["seed"] == 0
    for inverse in bc.SPOT_INVERSES:
        row = spot["per_inverse"][inverse]
        assert [c["target"] for c in row["cases"]] == ["example", "random 0", "random 1",
                                                       "box 0", "box 1"]
        for case in row["cases"]:
            if case["status"] == "converged":  # a converged constrained plan held them
                assert case["admissible"] and not case["violations"]
                assert case["held"] == (case["error"] <= bc.CONVERGED_TOL)
            else:
                assert not case["held"]
        for key, cases in (("random", row["cases"][1:3]), ("box", row["cases"][3:])):
            assert row[f"{key}_held"] == sum(c["held"] for c in cases)
            assert row[f"{key}_plain_violating"] == sum(bool(c["plain_violations"])
                                                        for c in cases)
        # the example's unconstrained plans leave θ1's range (spot_robot.example.toml)
        assert any("theta1" in v for v in row["example_plain_violations"])


def test_a_missed_figure_is_said_in_words_and_the_json_is_strict(spot):
    missing = {**spot, "per_inverse": {
        k: {**v, "random_held": 0, "example_held": False} for k, v in
        spot["per_inverse"].items()}}
    out = {"ssrms": {"per_inverse": {}, "clearance": 0.05, "joint_range_degrees": {}},
           "sweep_cost": {"per_steps": {"64": {"ratio": 4.0}}}, "spot": missing,
           "src": {"table": {}, "end_branch": {}}}
    misses = bc._misses(out)
    assert any("sweep cost at N = 64: 4.00x" in m for m in misses)
    assert any("SPOT GLJI_AB: 0/2 reachable random targets held" in m for m in misses)
    assert any("SPOT JP: the example ends" in m for m in misses)
    text = strict_json.dumps(spot, default=str)
    assert json.loads(text)["targets"] == 2
