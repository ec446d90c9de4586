"""Constraints: MuJoCo's collision filter, distances and their exact gradients, and plans that
keep a joint range (issue 25).

Expected values come from MuJoCo's own collision pipeline and distance query, and from central
differences of the quantities themselves (a second computation of each gradient)."""

from __future__ import annotations

import dataclasses
import json
import math

import mujoco
import numpy as np
import pytest

from gljmpa.app.cli import main
from gljmpa.models.limits import collision_pairs, limits_of, with_overrides
from gljmpa.models.mjcf_example import mjcf_problem, model_path
from gljmpa.models.paper import paper_problem
from gljmpa.models.robot_constraints import constraints_of, robot_limits
from gljmpa.planner.constraints import FAR, evaluate_constraints
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau
from gljmpa.validation.base_state import qpos_of_states


def run_cli(argv, capsys):
    """(exit code, stdout, stderr) of ``gljmpa ARGV`` in this process."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("name", ["ssrms", "spot"])
def test_collision_pairs_are_the_pairs_mujocos_pipeline_tests(name):
    """Every geom given a 100 m margin touches every other: the contacts MuJoCo's own
    collision pipeline then makes are exactly the pairs its filter lets through, with an
    <exclude> added and parent-child pairs left out."""
    spec = mujoco.MjSpec.from_file(str(model_path(name)))
    spec.option.disableflags = 0
    for geom in spec.geoms:
        geom.contype, geom.conaffinity, geom.margin = 1, 1, 100.0
    bodies = [b.name for b in spec.bodies if b.name not in ("world", "")]
    spec.add_exclude(bodyname1=bodies[0], bodyname2=bodies[2])
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    contacts = {tuple(sorted((int(c.geom1), int(c.geom2)))) for c in d.contact[:d.ncon]}
    assert set(collision_pairs(m)) == contacts
    assert contacts  # the check is not empty


def test_a_model_with_contacts_disabled_has_no_pairs():
    robot = paper_problem().system.model
    assert collision_pairs(robot.mujoco_model(target=np.zeros(3))) == ()


def _ssrms_constraints(clearance=0.05):
    problem = mjcf_problem("ssrms")
    limits = robot_limits(problem, clearance=clearance, rate=0.2)
    return problem, constraints_of(problem, limits)


@pytest.fixture(scope="module")
def ssrms_case():
    problem, constraints = _ssrms_constraints()
    rng = np.random.default_rng(1)
    lam = problem.lambda0 + 0.05 * rng.standard_normal(problem.s)
    return problem, constraints, lam


def _values(problem, constraints, lam, steps=96, gradients=True):
    sw = run_sweep(problem, None, lam, steps=steps, tableau=get_tableau("dop853"),
                   record=True, record_sensitivities=gradients)
    return evaluate_constraints(constraints, problem, lam, sw.xs, sw.Zs if gradients else None)


def test_distances_are_mujocos_own_at_the_posed_states(ssrms_case):
    """The distance of every pair near enough equals mj_geomDistance on the full model posed
    from the state (base position irrelevant for the robot's own pairs)."""
    problem, constraints, lam = ssrms_case
    sw = run_sweep(problem, None, lam, steps=32, tableau=get_tableau("dop853"), record=True)
    dist, _, near = constraints.distance.distances(sw.xs, None, 1.0)
    # a check's every distance (the band FAR) comes from the model's distance sensors
    assert constraints.distance.sensors is not None
    every, _, _ = constraints.distance.distances(sw.xs, None, FAR)
    robot = problem.system.model
    m = robot.mujoco_model(target=problem.y_d)
    d = mujoco.MjData(m)
    pairs = limits_of(robot, m).pairs
    fromto = np.zeros(6)
    checked = 0
    for k in range(0, 33, 4):
        d.qpos[:] = qpos_of_states(m, robot, sw.xs[k])[0]
        mujoco.mj_kinematics(m, d)
        for p, (g1, g2) in enumerate(pairs):
            assert every[k, p] == pytest.approx(
                mujoco.mj_geomDistance(m, d, g1, g2, FAR, fromto), abs=1e-12)
            if near[k, p]:
                expected = mujoco.mj_geomDistance(m, d, g1, g2, 1.0, fromto)
                assert dist[k, p] == pytest.approx(expected, abs=1e-12)
                checked += 1
    assert checked > 0


@pytest.mark.parametrize("case", ["ssrms", "spot"])
def test_the_penalty_gradient_is_its_central_difference(case, ssrms_case):
    """∂V/∂λ of (P) from the sweep's Z and the witness points' Jacobians (D) against central
    differences of V itself: the relative error of a directional derivative with step h is
    O(h²) truncation plus O(ε V / h) round-off, below 1e-5 for h = 1e-6 on these magnitudes."""
    if case == "ssrms":
        problem, constraints, lam = ssrms_case
        lam = lam * 6.0  # a motion large enough to bring pairs within the clearance
    else:
        problem = mjcf_problem("spot")
        constraints = constraints_of(problem, robot_limits(problem, clearance=0.01, rate=0.05))
        lam = problem.lambda0 * 40.0
    here = _values(problem, constraints, lam)
    assert here.penalty > 0 and np.any(here.gradient != 0)
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(3):
        direction = rng.standard_normal(lam.size)
        fd = (_values(problem, constraints, lam + h * direction, gradients=False).penalty
              - _values(problem, constraints, lam - h * direction, gradients=False).penalty
              ) / (2 * h)
        assert here.gradient @ direction == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_residual_rows_sum_to_the_penalty(ssrms_case):
    problem, constraints, lam = ssrms_case
    lam = lam * 6.0
    sw = run_sweep(problem, None, lam, steps=96, tableau=get_tableau("dop853"), record=True,
                   record_sensitivities=True)
    v = evaluate_constraints(constraints, problem, lam, sw.xs, sw.Zs, rows=True)
    assert float(v.residual @ v.residual) == pytest.approx(v.penalty, rel=1e-12)
    # ∇V = 2 Rᵀ r
    np.testing.assert_allclose(2.0 * v.residual_jacobian.T @ v.residual, v.gradient,
                               rtol=1e-10, atol=1e-12 * np.abs(v.gradient).max())


def test_recorded_sensitivities_are_the_states_central_differences():
    problem = paper_problem()
    lam = problem.lambda0 + 0.01
    tableau = get_tableau("dop853")
    sw = run_sweep(problem, None, lam, steps=64, tableau=tableau, record=True,
                   record_sensitivities=True)
    np.testing.assert_array_equal(sw.Zs[-1], sw.Z_T)
    h = 1e-6
    for j in (0, 4):
        step = np.zeros(lam.size)
        step[j] = h
        plus = run_sweep(problem, None, lam + step, steps=64, tableau=tableau, record=True).xs
        minus = run_sweep(problem, None, lam - step, steps=64, tableau=tableau, record=True).xs
        np.testing.assert_allclose(sw.Zs[:, :, j], (plus - minus) / (2 * h), atol=1e-8)


def test_bad_limits_are_refused_naming_them():
    problem = paper_problem()
    robot = problem.system.model
    m = robot.mujoco_model(target=problem.y_d)
    limits = limits_of(robot, m)
    for kwargs, words in (({"joint_range": {"theta2": (1.0, 0.5)}}, "empty"),
                          ({"joint_range": {"elbow": (0.0, 1.0)}}, "no arm joint 'elbow'"),
                          ({"joint_range": {"theta2": (math.nan, 1.0)}}, "finite"),
                          ({"rate": -1.0}, "> 0"), ({"clearance": -0.1}, "clearance"),
                          ({"torque": {"theta1": 0.0}}, "> 0")):
        with pytest.raises(ValueError, match=words):
            with_overrides(limits, robot, m, **kwargs)


@pytest.mark.parametrize("argv, words", [
    (["--joint-range", "theta2=170:-170"], "empty"),
    (["--joint-range", "theta2"], "NAME=LO:HI"),
    (["--constraints", "auto", "--joint-range", "nosuch=0:10"], "no arm joint 'nosuch'"),
    (["--clearance", "-1"], ">= 0"),
    (["--joint-range", "theta2=30:60"], "x0 is outside the joint range of theta2"),
    (["--model", "ssrms", "--clearance", "0.5"], "closer than the clearance 0.5 m"),
    (["--constraints", "none", "--joint-range", "theta2=-170:170"],
     "need --constraints auto"),
    (["--constraints", "none", "--torque-limit", "1"], "need --constraints auto"),
    (["--torque-limit", "-1"], "> 0"),
    (["--model", "spot", "--torque-limit", "bogus=1"], "no arm joint 'bogus'"),
    (["--model", "spot", "--torque-limit", "1", "--torque-limit", "theta1=2"],
     "either once for every joint or per joint"),
])
def test_bad_constraint_options_exit_2_naming_them(argv, words, tmp_path, capsys):
    code, out, err = run_cli(["plan", *argv, "--inverse", "JP", "--out", str(tmp_path / "o")],
                             capsys)
    assert code == 2, err
    assert words in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def _theta2_range(summary_result, problem) -> tuple[float, float]:
    """θ2 over 4001 instants of the plan's λ, integrated here without any constraint code."""
    lam = np.array(summary_result["lambda"])
    sw = run_sweep(problem, None, lam, steps=4000, tableau=get_tableau("dop853"),
                   sensitivities=False, record=True)
    return float(sw.xs[:, 2].min()), float(sw.xs[:, 2].max())


def test_the_paper_problem_keeps_a_joint_range_of_170_degrees(tmp_path, capsys):
    """The paper's problem with θ2 in [-170°, 170°]: GLJI(AB) and JP converge with θ2 inside
    on a 4001-instant grid, where the unconstrained plans fold link 2 past 170° (θ2 up to
    3.3 rad, 0.4 rad beyond: far more than any round-off)."""
    out = tmp_path / "c"
    code, text, err = run_cli(["plan", "--joint-range",
                               "theta2=-170:170", "--inverse", "GLJI_AB,JP", "--no-figures",
                               "--out", str(out)], capsys)
    assert code == 0, err
    assert "constraints all met on 2001 instants" in text
    summary = json.loads((out / "summary.json").read_text())
    problem = paper_problem()
    limit = math.radians(170.0)
    for result in summary["results"]:
        assert result["status"] == "converged" and result["error"] <= 1e-6
        lo, hi = _theta2_range(result, problem)
        assert -limit <= lo and hi <= limit
        c = result["constraints"]
        assert c["admissible"] and c["violations"] == [] and c["joint_margin"] >= 0.0
        assert c["mode"] == "auto"
        assert c["limits"]["joint_range"]["theta2"] == pytest.approx([-limit, limit])
    plain = tmp_path / "p"
    code, _, err = run_cli(["plan", "--inverse", "GLJI_AB", "--no-figures", "--out",
                            str(plain)], capsys)
    assert code == 0, err
    result = json.loads((plain / "summary.json").read_text())["results"][0]
    assert "constraints" not in result
    assert _theta2_range(result, problem)[1] > limit + 0.2


def test_a_constrained_plan_file_carries_its_limits(tmp_path):
    """The plan file's problem rebuilds with the same constraints (simulate audits them)."""
    from gljmpa.models.robot import problem_from_dict

    problem = paper_problem()
    limits = robot_limits(problem, joint_range={"theta2": (-2.9, 2.9)})
    constraints = dataclasses.replace(constraints_of(problem, limits),
                                      source={"mode": "auto", "limits": limits.to_dict()})
    data = json.loads(json.dumps(dataclasses.replace(problem, constraints=constraints).to_dict()))
    again = problem_from_dict(data)
    assert again.constraints is not None
    np.testing.assert_array_equal(again.constraints.state_hi, [2.9])
    np.testing.assert_array_equal(again.constraints.state_index, [2])
    assert "constraints" not in problem.to_dict()


def test_a_target_outside_the_joint_range_is_infeasible_naming_the_joint(tmp_path, capsys):
    """θ2 in [10°, 30°] holds x0 (22.5°) but no configuration that reaches the paper's target
    (the two-link arm's θ2 at T is fixed by |r_e| up to its sign, and neither lies inside):
    the plan ends 'infeasible' (exit 1) naming theta2, instead of a violating plan."""
    code, text, err = run_cli(["plan", "--joint-range", "theta2=10:30", "--inverse",
                               "GLJI_AB", "--no-figures", "--out", str(tmp_path / "o")], capsys)
    assert code == 1
    result = json.loads((tmp_path / "o" / "summary.json").read_text())["results"][0]
    assert result["status"] == "infeasible"
    assert "the joint range theta2 cannot be met" in result["message"]
    assert not result["constraints"]["admissible"]


def test_the_constraints_first_step_restores_its_rows_and_keeps_the_task():
    """(N') on random data, against its closed form: the short rows' residuals fall by the
    factor 1 − γ and the output moves by (13)'s J Δλ = −γ e, each up to its Levenberg damping
    (the bound μ/(σ_min² + μ) of a damped least-squares solve); without rows the step is
    (13)'s own."""
    from types import SimpleNamespace

    from gljmpa.planner.constrained import DAMPING, prioritized_step
    from gljmpa.planner.glji import glji_step

    rng = np.random.default_rng(7)
    s, m, q, gamma = 14, 3, 5, 0.5
    J = rng.normal(size=(m, s))
    B = rng.normal(size=(s, s))
    W = B @ B.T + s * np.eye(s)
    main = glji_step(J, W, rng.normal(size=m), gamma, 1e-12).delta
    R, r = rng.normal(size=(q, s)), rng.uniform(0.1, 1.0, q)
    none = SimpleNamespace(residual=np.zeros(0), residual_jacobian=np.zeros((0, s)))
    assert prioritized_step(J, W, main, none, gamma) is main
    step = prioritized_step(J, W, main, SimpleNamespace(residual=r, residual_jacobian=R),
                            gamma)
    Linv_T = np.linalg.inv(np.linalg.cholesky(W)).T
    sv = np.linalg.svd(R @ Linv_T, compute_uv=False)
    mu = DAMPING * sv[0] ** 2
    assert np.linalg.norm(R @ step + gamma * r) <= gamma * np.linalg.norm(r) * mu / (
        sv[-1] ** 2 + mu) * (1 + 1e-9)
    # the task within the rows' null space (q + m ≤ s: it is reachable there)
    N = np.linalg.svd(R @ Linv_T)[2][q:].T
    A = J @ Linv_T @ N
    sa = np.linalg.svd(A, compute_uv=False)
    nu = DAMPING * np.linalg.norm(J @ Linv_T, 2) ** 2
    restoring = step - Linv_T @ N @ (N.T @ np.linalg.cholesky(W).T @ step)  # ξ_c's part
    wanted = J @ main - J @ restoring
    assert np.linalg.norm(J @ step - J @ main) <= np.linalg.norm(wanted) * nu / (
        sa[-1] ** 2 + nu) * (1 + 1e-9) + 1e-12


def test_the_optimizer_imposes_the_joint_range(tmp_path, capsys):
    """`gljmpa optimal --joint-range theta2=-170:170` on the paper's problem: the shortest plan
    from λ0 without the range folds θ2 to 3.2 rad (past 170° = 2.967 rad); with it, the kept
    optimum stays inside, checked on the states of a fresh 2000-step sweep, and still reaches
    the target."""
    from gljmpa.app.bench_constraints import cli_problem, fine_states
    from gljmpa.planner.optimal import OptimalOptions, optimize

    limit = math.radians(170.0)
    free, options, _ = cli_problem(["--constraints", "none"])
    unlimited = optimize(free, "length", OptimalOptions()).branches[0]
    assert np.abs(fine_states(free, unlimited.lam, options)[:, 2]).max() > limit + 0.1
    code, text, _ = run_cli(["optimal", "--joint-range", "theta2=-170:170", "--json",
                             "--quiet", "--random-starts", "0", "--no-plans", "--lifts", "0"],
                            capsys)
    assert code == 0
    data = json.loads(text)
    assert data["constraints"]["imposed"]
    best = data["branches"][0]
    lam = np.asarray(best["lambda"], dtype=float)
    limited, _, _ = cli_problem(["--joint-range", "theta2=-170:170"])
    xs = fine_states(limited, lam, options)
    assert np.abs(xs[:, 2]).max() <= limit
    e = limited.system.k(xs[-1]) - limited.y_d
    assert np.linalg.norm(e) <= OptimalOptions().constraint_tol * 10
