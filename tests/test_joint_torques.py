"""Joint torques along a plan, planned within their limits (issue 25).

Expected values: MuJoCo's own inverse dynamics (mass matrix, bias forces and the momentum rows
of :func:`gljmpa.validation.feedforward.arm_torques`, a second computation of the same
torques), the compiled reduced model's drift (a second computation of f), central differences
of the torques themselves for their gradients, and MuJoCo's inverse dynamics along the planned
motion for the limit held."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gljmpa.models.joint_torques import Dual, JointTorques
from gljmpa.models.mjcf_example import mjcf_problem
from gljmpa.models.robot_constraints import constraints_of, robot_limits
from gljmpa.planner import plan
from gljmpa.planner.constraints import margins
from gljmpa.planner.options import PlanOptions
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau
from gljmpa.validation.feedforward import arm_torques
from gljmpa.validation.planned_torque import max_torque_ratio
from gljmpa.validation.reference import reference_motion

#: SPOT's example is at rest; the momentum it is given here (kg m²/s, about a tenth of what
#: its arm's motions carry) makes the drift move its joints.
SPOT_MOMENTUM = (0.003,)


def _problem(name, moving):
    """The shipped robot's example problem, with zero momentum or (``moving``) with its
    example's momentum (SPOT: :data:`SPOT_MOMENTUM`)."""
    problem = mjcf_problem(name)
    robot = problem.system.model
    if moving and not np.any(robot.angular_momentum_vector):
        robot = dataclasses.replace(robot, momentum=SPOT_MOMENTUM)
    elif not moving and np.any(robot.angular_momentum_vector):
        robot = dataclasses.replace(robot, momentum=None)
    else:
        return problem
    return robot.problem(x0=problem.x0, y_d=problem.y_d, T=problem.T)


ROBOTS = [(name, moving) for name in ("spot", "ssrms", "src") for moving in (False, True)]


def _along_a_motion(problem, seed):
    """(the robot's JointTorques, states x, controls u and u' on 201 instants of a plan near
    λ0, MuJoCo's inverse dynamics along them: the expected torques)."""
    robot = problem.system.model
    lam = problem.lambda0 + 0.05 * np.random.default_rng(seed).standard_normal(problem.s)
    ref = reference_motion(problem, lam, problem.T / 200)
    expected = arm_torques(robot.mujoco_model(target=problem.y_d), robot, ref, np.zeros(3),
                           robot.angular_momentum_vector)
    m = problem.system.m
    u = problem.basis.controls(lam, ref.t, m)
    udot = problem.basis.control_rates(lam, ref.t, m)
    return (JointTorques(robot, robot.mujoco_model(target=problem.y_d)), ref.x, u, udot,
            expected)


@pytest.mark.parametrize(("name", "moving"), ROBOTS)
def test_the_torques_are_mujocos_inverse_dynamics(name, moving):
    problem = _problem(name, moving)
    assert bool(np.any(problem.system.model.angular_momentum_vector)) == moving
    torques, x, u, udot, expected = _along_a_motion(problem, seed=3)
    found = torques.along(Dual(x), Dual(u), Dual(udot))
    # two O(ε)-accurate computations of the same dynamics: round-off of the largest torque
    np.testing.assert_allclose(found.v, expected, rtol=0, atol=1e-10 * np.abs(expected).max())


@pytest.mark.parametrize("name", ["spot", "ssrms", "src"])
def test_the_compiled_torques_at_rest_are_mujocos_inverse_dynamics(name):
    """Without gradients a robot at rest runs on the compiled kernel (rnea_kernel): the same
    torques as MuJoCo's inverse dynamics, to the round-off of the largest."""
    torques, x, u, udot, expected = _along_a_motion(_problem(name, moving=False), seed=7)
    assert torques.at_rest
    found, gradient = torques.torques(x, None, u, None, udot, None)
    assert gradient is None
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-10 * np.abs(expected).max())


@pytest.mark.parametrize("name", ["spot", "ssrms", "src"])
def test_the_drift_is_the_reduced_models(name):
    """f = Aᵀ (A Aᵀ)⁻¹ a_b from the composite inertias equals the compiled reduced model's
    drift (the momentum map summed over bodies): two computations, round-off apart."""
    problem = _problem(name, moving=True)
    robot = problem.system.model
    torques = JointTorques(robot, robot.mujoco_model(target=problem.y_d))
    lam = problem.lambda0 + 0.05 * np.random.default_rng(6).standard_normal(problem.s)
    x = reference_motion(problem, lam, problem.T / 50).x
    expected = np.array([problem.system.f(xk) for xk in x])
    found = torques._drift(Dual(x)).v
    o, r = torques.orientation, torques.rotations
    scale = np.abs(expected).max()
    assert scale > 0
    np.testing.assert_allclose(found[:, r:], expected[:, o:], rtol=0, atol=1e-10 * scale)
    if not robot.spatial:  # planar: φ' itself (spatial: q' = E(q) ω)
        np.testing.assert_allclose(found[:, 0], expected[:, 0], rtol=0, atol=1e-10 * scale)


def _torque_rows(problem, constraints, lam, gradients=True):
    sw = run_sweep(problem, None, lam, steps=64, tableau=get_tableau("dop853"), record=True,
                   record_sensitivities=gradients)
    found = {kind: (mu, dmu) for kind, mu, dmu in
             margins(constraints, problem, lam, sw.xs, sw.Zs if gradients else None)}
    return found["torque"]


@pytest.mark.parametrize(("name", "moving"), ROBOTS)
def test_the_torque_margins_gradient_is_its_central_difference(name, moving):
    """∂μ/∂λ of the torque rows (forward-mode through the RNEA; with momentum through the
    drift and its complex-step time derivative) against central differences of μ: error O(h²)
    truncation + O(ε/h) round-off, below 1e-6 of the largest for h = 1e-6. (Leaving out the
    drift's second derivatives errs by 2e-3 of the largest on the SRC, 6e-2 on SSRMS.)"""
    problem = _problem(name, moving)
    robot = problem.system.model
    torque = {ref: 1.0 for ref in robot.arm_joints}
    constraints = constraints_of(problem, robot_limits(problem, torque=torque))
    assert constraints.torque is not None
    lam = problem.lambda0 + 0.05 * np.random.default_rng(4).standard_normal(problem.s)
    mu, dmu = _torque_rows(problem, constraints, lam)
    h = 1e-6
    for direction in np.random.default_rng(5).standard_normal((2, lam.size)):
        plus, _ = _torque_rows(problem, constraints, lam + h * direction, gradients=False)
        minus, _ = _torque_rows(problem, constraints, lam - h * direction, gradients=False)
        fd = (plus - minus) / (2 * h)
        # away from τ = 0, where μ's side changes (its kink)
        smooth = np.abs(1.0 - mu) > 1e-3
        analytic = np.einsum("kas,s->ka", dmu, direction)
        scale = np.abs(fd).max()
        np.testing.assert_allclose(analytic[smooth], fd[smooth], rtol=0, atol=1e-6 * scale)


def test_a_torque_limited_plan_keeps_the_limit_mujoco_measures():
    """SPOT's example with joint 3 limited to 3e-5 N m: the unconstrained plan needs about
    twice that; the constrained plan keeps it, by MuJoCo's inverse dynamics on 2001 instants."""
    problem = mjcf_problem("spot")
    limit = 3e-5
    limits = robot_limits(problem, rate=0.5235987755982988, clearance=0.01,
                          torque={"theta1": 0.02, "theta2": 0.02, "theta3": limit})
    _assert_the_limit_is_planned(problem, limits)


def _assert_the_limit_is_planned(problem, limits):
    """The unconstrained plan (GLJI_AB, γ = 0.5) needs more than 1.5 × the torque limit, by
    MuJoCo's inverse dynamics on 2001 instants; the constrained plan converges admissible
    within it, and the planner's own figure is MuJoCo's, up to round-off."""
    constrained = dataclasses.replace(problem, constraints=constraints_of(problem, limits))
    assert constrained.constraints.torque is not None
    options = PlanOptions(gamma=0.5)
    plain = plan(problem, "GLJI_AB", options)
    assert max_torque_ratio(constrained, plain.lam, limits)["ratio"] > 1.5
    result = plan(constrained, "GLJI_AB", options)
    assert result.converged and result.constraints["admissible"]
    found = max_torque_ratio(constrained, result.lam, limits)
    assert found["ratio"] <= 1.0
    assert result.constraints["max_torque_ratio"] == pytest.approx(found["ratio"], abs=1e-9)


def test_with_momentum_a_torque_limited_plan_keeps_the_limit_mujoco_measures():
    """The SRC through its MJCF with its momentum a3 = 0.02, joint 1 limited to 0.07 N m: the
    unconstrained plan (γ = 0.5) needs many times that; the constrained plan keeps it, by
    MuJoCo's inverse dynamics with the robot's momentum on 2001 instants."""
    problem = mjcf_problem("src")
    assert np.any(problem.system.model.angular_momentum_vector)
    _assert_the_limit_is_planned(problem, robot_limits(problem, torque={"theta1": 0.07}))


def test_a_torque_range_without_zero_is_refused_naming_the_joint():
    problem = mjcf_problem("spot")
    limits = robot_limits(problem)
    limits = dataclasses.replace(limits, torque={**limits.torque, "theta2": (0.001, 0.02)})
    with pytest.raises(ValueError, match="joint theta2.*must hold 0"):
        constraints_of(problem, limits)


def test_the_command_plans_within_a_torque_limit_it_is_given(tmp_path, capsys):
    """`gljmpa plan --model spot --torque-limit theta3=3e-5`: the plan is made within it, and
    MuJoCo's inverse dynamics along it (the command's own check) says so."""
    import json

    from gljmpa.app.cli import main

    code = main(["plan", "--model", "spot", "--torque-limit", "theta3=3e-5", "--inverse",
                 "GLJI_AB", "--no-figures", "--out", str(tmp_path / "o")])
    capsys.readouterr()
    assert code == 0
    c = json.loads((tmp_path / "o" / "summary.json").read_text())["results"][0]["constraints"]
    assert c["max_torque_joint"] == "theta3"
    assert c["max_torque_ratio"] <= 1.0 and not c["violations"]
    assert c["limits"]["torque"]["theta3"] == [-3e-5, 3e-5]
