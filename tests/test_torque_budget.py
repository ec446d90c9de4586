"""The controller within the motors' limits (gljmpa.validation.torque_budget): the feedback's
scale against a linear program, the gains' scale against the noise it lets through (sampled),
and SPOT, whose wrist motor gives 0.0002 N m, executed within every limit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from gljmpa.validation.torque_budget import (
    NOISE_SHARE,
    NOISE_SIGMAS,
    feedback_scale,
    gain_scale,
)


def _largest_s(ff, fb, limits):
    """max s in [0, 1] with −limit ≤ ff + s fb ≤ limit on the joints whose ff fits: scipy."""
    fits = np.abs(ff) < limits
    A = np.concatenate([fb[fits], -fb[fits]])[:, None]
    b = np.concatenate([limits[fits] - ff[fits], limits[fits] + ff[fits]])
    out = linprog(c=[-1.0], A_ub=A, b_ub=b, bounds=[(0.0, 1.0)])
    assert out.status == 0
    return out.x[0]


def test_the_feedback_scale_is_the_largest_that_fits():
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 7))
        limits = rng.uniform(0.1, 2.0, n)
        ff = rng.uniform(-1.0, 1.0, n) * limits
        fb = rng.normal(scale=2.0, size=n)
        s = feedback_scale(ff, fb, limits)
        assert s == pytest.approx(_largest_s(ff, fb, limits), abs=1e-9)
        fits = np.abs(ff) < limits
        assert np.all(np.abs(ff + s * fb)[fits] <= limits[fits] * (1 + 1e-12))


def test_a_feedforward_over_its_limit_is_left_to_the_motor_and_unlimited_joints_bind_nothing():
    limits = np.array([1.0, 1.0, math.inf])
    # joint 0's feedforward is over its limit: no s helps it, joint 1 sets s
    assert feedback_scale(np.array([1.5, 0.5, 0.0]), np.array([1.0, 1.0, 50.0]),
                          limits) == pytest.approx(0.5)
    assert feedback_scale(np.array([0.2, 0.2, 9.0]), np.array([0.1, -0.1, 1e6]), limits) == 1.0


def test_the_gains_scale_lets_through_the_noise_it_says():
    """(N): sample the noise's feedback H (k_p r² n_θ + k_d r n_ω) and compare its standard
    deviation with NOISE_SHARE · margin / NOISE_SIGMAS on the joint that binds r, and below it
    on the others. 200 000 samples: the estimate's relative error is 1/√(2N) = 0.16 %; 1 %
    is six of them."""
    rng = np.random.default_rng(7)
    H = np.array([[0.5, 0.2, 0.01], [0.2, 0.15, 0.005], [0.01, 0.005, 5e-4]])
    limits, peaks = np.array([0.02, 0.02, 2e-4]), np.array([0.001, 0.002, 5e-5])
    kp, kd, s_th, s_om = 1e4, 200.0, 1e-4, 3e-4
    r = gain_scale(np.linalg.norm(H, axis=1), limits, peaks, kp, kd, s_th, s_om)
    assert 0 < r < 1
    N = 200_000
    noise = (kp * r * r * rng.normal(scale=s_th, size=(N, 3))
             + kd * r * rng.normal(scale=s_om, size=(N, 3))) @ H.T
    spread = noise.std(axis=0)
    allowed = NOISE_SHARE * (limits - peaks) / NOISE_SIGMAS
    assert np.all(spread <= allowed * 1.01)
    assert np.max(spread / allowed) == pytest.approx(1.0, abs=0.01)


def test_the_gains_are_kept_without_limits_or_noise_and_fall_with_the_noise():
    norms, limits, peaks = np.array([0.3, 0.01]), np.array([0.02, 2e-4]), np.zeros(2)
    assert gain_scale(norms, np.full(2, math.inf), peaks, 1e4, 200.0, 1e-4, 1e-4) == 1.0
    assert gain_scale(norms, limits, peaks, 1e4, 200.0, 0.0, 0.0) == 1.0
    # a joint whose feedforward fills its limit sets no bound (the motor saturates anyway)
    assert gain_scale(norms, limits, np.array([0.0, 3e-4]), 1e4, 200.0, 1e-4, 1e-4) == (
        gain_scale(norms[:1], limits[:1], peaks[:1], 1e4, 200.0, 1e-4, 1e-4))
    scales = [gain_scale(norms, limits, peaks, 1e4, 200.0, s, s) for s in (1e-5, 1e-4, 1e-3)]
    assert scales[0] > scales[1] > scales[2] > 0
    # rate noise alone: σ_τ = ‖H_i‖ k_d r σ_ω, so r is that bound's closed form
    r = gain_scale(norms, limits, peaks, 1e4, 200.0, 0.0, 1e-2)
    assert r == pytest.approx(NOISE_SHARE * 2e-4 / (NOISE_SIGMAS * 0.01 * 200.0 * 1e-2))


@pytest.fixture(scope="module")
def spot():
    from gljmpa.models.mjcf_example import mjcf_problem
    from gljmpa.models.robot_constraints import constrained_problem
    from gljmpa.planner import PlanOptions, plan

    problem = constrained_problem(mjcf_problem("spot"), "auto",
                                  example={"rate": 0.5235987755982988, "clearance": 0.01})
    return problem, plan(problem, "JP", PlanOptions(gamma=0.5)).lam


def test_spot_runs_within_its_motors_and_its_friction_is_audited(spot):
    """SPOT's motors give 0.02, 0.02 and 0.0002 N m. Under issue 14's plant with a tenth of
    its friction the stiff gains would ask 60× the wrist's limit (measured); lowered and with
    the feedback scaled, the commanded torque stays within every motor's limit, so the applied
    torque (MuJoCo's) is the commanded one. The friction audit is the plant's viscous friction
    times the plan's peak rate over the limit: linear in the friction, and above 1 for the
    wrist under issue 14's 0.01 N m s/rad (planned 0.08 rad/s: 4×), which the run says."""
    from gljmpa.validation.diagnosis import findings
    from gljmpa.validation.execution import execute
    from gljmpa.validation.execution_task import row_of
    from gljmpa.validation.plant import TARGET_PLANT

    problem, lam = spot
    limits = np.array([0.02, 0.02, 0.0002])
    light = dataclasses.replace(TARGET_PLANT, viscous=0.001)
    run = execute(problem, lam, "JP", light, 0, closed_loop=False)
    s = run.saturation
    assert s["gain_scale"] < 1 and s["seconds"] == 0
    assert np.all(np.abs(run.torque) <= limits * (1 + 1e-12))
    np.testing.assert_allclose(run.applied_torque, run.torque, rtol=1e-12, atol=1e-15)
    heavy = execute(problem, lam, "JP", TARGET_PLANT, 0, closed_loop=False)
    ratio = heavy.saturation["friction_over_limit"]
    assert ratio > 1
    assert s["friction_over_limit"] == pytest.approx(ratio / 10, rel=1e-12)
    causes = {f["cause"] for f in findings(row_of("JP", 0, heavy, heavy), 1e-3, 1e-3)}
    assert "friction" in causes


def test_the_switch_time_is_the_slowest_motors_at_its_margin():
    """T_s = max_i |(H Δu)_i| / (limit_i − |τ_ff,i|): by hand on a 2-joint arm."""
    from gljmpa.validation.torque_budget import switch_time

    H = np.array([[2.0, 0.5], [0.5, 1.0]])
    du = np.array([0.1, -0.2])  # H du = (0.1, -0.15)
    ff = np.array([0.3, -0.05])
    limits = np.array([0.5, 0.2])  # margins 0.2 and 0.15: 0.5 s and 1 s
    assert switch_time(H, du, ff, limits) == pytest.approx(1.0)
    assert switch_time(H, du, ff, np.full(2, math.inf)) == 0.0
    assert switch_time(H, np.zeros(2), ff, limits) == 0.0
    assert switch_time(H, du, np.array([0.3, 0.2]), limits) == math.inf  # no margin left


def test_spot_replans_within_its_motors(spot):
    """Closed loop on the same plant: the commanded torque never exceeds a motor's limit, and
    every applied replan's switch takes the motors at most CATCH_UP_SHARE of what was left,
    every one rejected as ``switch too slow`` more."""
    from gljmpa.validation.execution import execute
    from gljmpa.validation.plant import TARGET_PLANT
    from gljmpa.validation.torque_budget import CATCH_UP_SHARE

    problem, lam = spot
    limits = np.array([0.02, 0.02, 0.0002])
    run = execute(problem, lam, "JP", dataclasses.replace(TARGET_PLANT, viscous=0.001), 0,
                  closed_loop=True)
    assert run.saturation["seconds"] == 0
    assert np.all(np.abs(run.torque) <= limits * (1 + 1e-12))
    np.testing.assert_allclose(run.applied_torque, run.torque, rtol=1e-12, atol=1e-15)
    applied = [r for r in run.replans if r.applied_t is not None]
    assert applied and all(r.switch_time <= CATCH_UP_SHARE * (problem.T - r.applied_t)
                           for r in applied)
    # the plant's joints against the ranges (±π/2) and the rate limit (30°/s): audited every
    # step, so no larger than the recorded samples' smallest margin, and within what the
    # joints move between two samples (0.02 s at up to 0.52 rad/s) of it
    theta = run.qpos[:, -3:]
    recorded = float(np.min(np.minimum(theta + math.pi / 2, math.pi / 2 - theta)))
    margin = run.joint_audit["joint_margin"]
    assert recorded - 0.02 * 0.5236 <= margin <= recorded
    assert margin > 0 and 0 < run.joint_audit["rate_ratio"] < 1
    assert all(r.switch_time > 0 for r in run.replans if r.status == "switch too slow")
