"""Plans executed on a mismatched plant (gljmpa.validation.plant, .execution, .replanning,
.identification): the plant is what its perturbation says (MuJoCo's compiled model), keeps the
momentum physics says it must, the controller's learning recovers the plant's momentum law, the
tail basis continues a plan exactly, and with no perturbation replanning changes nothing."""

from __future__ import annotations

import dataclasses
import json
import math

import mujoco
import numpy as np
import pytest

from gljmpa.models import paper_problem
from gljmpa.planner import PlanningProblem, PlanOptions, plan
from gljmpa.planner.basis import TailBasis
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import DOP853
from gljmpa.validation.base_state import joint_dofs, joint_qpos, qpos_of_states
from gljmpa.validation.diagnosis import FIT_RATIO, findings, within
from gljmpa.validation.execution import ExecuteOptions, execute
from gljmpa.validation.execution_task import row_of
from gljmpa.validation.identification import MomentumIdentifier
from gljmpa.validation.momentum import initial_velocities
from gljmpa.validation.plant import (
    NOMINAL,
    TARGET_PLANT,
    UPPER_BOUNDS,
    Perturbation,
    build_plant,
)
from gljmpa.validation.replanning import replan


@pytest.fixture(scope="module")
def paper():
    problem = paper_problem()
    return problem, {inv: plan(problem, inv, PlanOptions()).lam for inv in ("GLJI_AB", "JP")}


@pytest.mark.parametrize("fields,message", [
    (dict(link_scale=1.0), "link_scale must lie in"),
    (dict(base_scale=-0.1), "base_scale must lie in"),
    (dict(payload=-0.3), "payload must be >= 0"),
    (dict(angle_noise=float("nan")), "angle_noise must be a finite number"),
    (dict(rate_noise=-1e-4), "rate_noise must be >= 0"),
    (dict(torque_limit=0.0), "torque_limit must be > 0"),
    (dict(momentum_error=-1.0), "momentum_error must be > -1"),
    (dict(payload_radius=0.0), "payload_radius must be > 0"),
])
def test_a_non_physical_plant_is_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        Perturbation(**fields)


def test_unknown_perturbation_fields_are_named():
    with pytest.raises(ValueError, match="unknown perturbation field.*mass_scale"):
        Perturbation.from_dict({"mass_scale": 0.2})


@pytest.mark.parametrize("fields,T,message", [
    (dict(replan_period=3.0), 20.0, "does not divide the horizon"),
    (dict(replan_period=30.0), 20.0, "exceeds the horizon"),
    (dict(replan_period=1.0, reference_dt=0.3), 20.0, "reference_dt 0.3 s does not divide"),
])
def test_a_replanning_period_that_does_not_fit_is_refused(fields, T, message):
    with pytest.raises(ValueError, match=message):
        ExecuteOptions(**fields).check(T)


def test_control_period_must_be_whole_steps():
    with pytest.raises(ValueError, match="not a whole number of MuJoCo steps"):
        ExecuteOptions(control_period=0.0015)


def test_an_unknown_estimator_is_refused_naming_it_and_the_choices():
    with pytest.raises(ValueError, match="unknown estimator 'ols'; choose one of plain, corrected"):
        ExecuteOptions(estimator="ols")


def test_the_plant_is_what_its_perturbation_says(paper):
    problem, _ = paper
    robot = problem.system.model
    pert = Perturbation(payload=0.3, link_scale=0.2, base_scale=0.1, viscous=0.01, coulomb=0.002,
                        base_drag=0.5, base_angular_drag=0.05, torque_limit=2.0)
    nominal = robot.mujoco_model(target=problem.y_d)
    plant = build_plant(robot, pert, np.random.default_rng(3), target=problem.y_d,
                        timestep=0.001).model
    ee_body = int(nominal.site(robot.ee_site).bodyid[0])
    payload = plant.body("gljmpa_payload")
    assert payload.mass[0] == pytest.approx(0.3 * nominal.body_mass[ee_body], rel=1e-12)
    np.testing.assert_allclose(payload.pos, nominal.site_pos[nominal.site(robot.ee_site).id])
    for b in range(1, nominal.nbody):
        name = mujoco.mj_id2name(nominal, mujoco.mjtObj.mjOBJ_BODY, b)
        factor = plant.body(name).mass[0] / nominal.body_mass[b]
        half = 0.1 if name == robot.base_body else 0.2
        assert 1 - half <= factor <= 1 + half
        np.testing.assert_allclose(plant.body(name).inertia, factor * nominal.body_inertia[b],
                                   rtol=1e-12)
        np.testing.assert_allclose(plant.body(name).ipos, nominal.body_ipos[b], atol=1e-15)
    for j in robot.arm_joints:
        dof = int(plant.joint(j).dofadr[0])
        assert plant.dof_damping[dof] == 0.01 and plant.dof_frictionloss[dof] == 0.002
    for j, drag in zip(robot.base_joints, (0.5, 0.5, 0.05), strict=True):
        assert plant.dof_damping[int(plant.joint(j).dofadr[0])] == drag
    assert np.all(plant.actuator_ctrlrange[:, 1] == 2.0) and np.all(plant.actuator_ctrllimited)
    again = build_plant(robot, pert, np.random.default_rng(3), target=problem.y_d,
                        timestep=0.001).model
    np.testing.assert_array_equal(again.body_mass, plant.body_mass)  # seeded: reproduced


def test_the_compiled_payload_is_a_sphere_at_the_end_effector(paper):
    """Issue 24: the payload's centre of mass is AT the end-effector site in MuJoCo's compiled
    plant (its ``body_ipos``, ``xipos``, ``subtree_com``), and the inertia it adds about joint 2
    (MuJoCo's mass matrix, ``mj_fullM``) is a solid sphere's, 2/5 m r², plus m d² (parallel
    axes), d the site's distance from joint 2's axis; m = payload × the carrying link's mass."""
    problem, _ = paper
    robot = problem.system.model
    pert = Perturbation(payload=0.3, payload_radius=0.05)
    nominal = robot.mujoco_model(target=problem.y_d)
    plant = build_plant(robot, pert, np.random.default_rng(0), target=problem.y_d,
                        timestep=0.001).model
    carrier = int(nominal.site(robot.ee_site).bodyid[0])
    m, r = 0.3 * nominal.body_mass[carrier], 0.05
    body = int(plant.body("gljmpa_payload").id)
    assert plant.body_mass[body] == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(plant.body_ipos[body], 0.0, atol=1e-15)
    np.testing.assert_allclose(plant.body_inertia[body], 0.4 * m * r ** 2, rtol=1e-12)
    joint2 = robot.arm_joints[-1]
    dof_p, dof_n = int(plant.joint(joint2).dofadr[0]), int(nominal.joint(joint2).dofadr[0])
    data_p, data_n = mujoco.MjData(plant), mujoco.MjData(nominal)
    for x in (problem.x0, problem.x0 + np.array([0.3, -0.7, 1.1])):
        data_p.qpos[:] = qpos_of_states(plant, robot, x[None])[0]
        data_n.qpos[:] = qpos_of_states(nominal, robot, x[None])[0]
        mujoco.mj_forward(plant, data_p)
        mujoco.mj_forward(nominal, data_n)
        site = data_n.site_xpos[nominal.site(robot.ee_site).id]
        np.testing.assert_allclose(data_p.xipos[body], site, rtol=0, atol=1e-12)
        np.testing.assert_allclose(data_p.subtree_com[body], site, rtol=0, atol=1e-12)
        link = data_n.xipos[carrier] * nominal.body_mass[carrier]
        np.testing.assert_allclose(data_p.subtree_com[carrier],
                                   (link + m * site) / (nominal.body_mass[carrier] + m),
                                   rtol=0, atol=1e-12)
        jid = int(nominal.joint(joint2).id)
        axis, anchor = data_n.xaxis[jid], data_n.xanchor[jid]
        arm = site - anchor
        d2 = arm @ arm - (arm @ axis) ** 2
        M_p, M_n = np.zeros((plant.nv, plant.nv)), np.zeros((nominal.nv, nominal.nv))
        mujoco.mj_fullM(plant, data_p, M_p)
        mujoco.mj_fullM(nominal, data_n, M_n)
        assert M_p[dof_p, dof_p] - M_n[dof_n, dof_n] == pytest.approx(
            0.4 * m * r ** 2 + m * d2, rel=1e-9)


def test_the_plant_keeps_the_momentum_it_was_given(paper):
    """Payload, mass errors and joint friction are internal: the plant's angular momentum about
    its centre of mass stays the (1 + 10 %) a3 it started with, whatever the controller does."""
    problem, lams = paper
    run = execute(problem, lams["GLJI_AB"], "GLJI_AB", TARGET_PLANT, 1, closed_loop=True)
    assert run.plant_momentum == pytest.approx((0.022,), rel=1e-12)
    np.testing.assert_allclose(run.angular_momentum[:, 2], 0.022, rtol=0, atol=1e-9)


def test_the_momentum_law_is_learnt_from_the_motion(paper):
    """On a plant with a payload, scaled links and a wrong momentum (base unscaled, so the base
    inertia the identifier holds fixed is the plant's), driven by arbitrary torques: the learnt
    model (17) explains the measured motion to round-off and finds the plant's a3."""
    problem, _ = paper
    robot = problem.system.model
    pert = Perturbation(payload=0.3, link_scale=0.2, momentum_error=0.1)
    plant = build_plant(robot, pert, np.random.default_rng(0), target=problem.y_d,
                        timestep=0.001).model
    data = mujoco.MjData(plant)
    qpos0 = qpos_of_states(plant, robot, problem.x0[None])[0]
    data.qpos[:] = qpos0
    data.qvel[:] = initial_velocities(plant, robot, qpos0, np.zeros(2), np.zeros(3),
                                      np.array([0.0, 0.0, 0.022]))
    base_q, arm_q = joint_qpos(plant, robot.base_joints), joint_qpos(plant, robot.arm_joints)
    base_v, arm_v = joint_dofs(plant, robot.base_joints), joint_dofs(plant, robot.arm_joints)
    learner = MomentumIdentifier(problem.system)
    samples = []
    for k in range(8000):
        t = k * 0.001
        data.ctrl[:] = 0.3 * np.sin(t * np.array([0.5, 0.85])) - 0.5 * data.qvel[arm_v]
        mujoco.mj_step(plant, data)
        if k % 10 == 0:
            x = np.array([data.qpos[base_q[2]], *data.qpos[arm_q]])
            rate = np.array([data.qvel[base_v[2]], *data.qvel[arm_v]])
            learner.add(x, rate)
            samples.append((x, rate))
    I, B, C, D, a3 = learner.coefficients()[:5]
    assert a3 == pytest.approx(0.022, rel=1e-6)
    for x, rate in samples:
        c2 = math.cos(x[2])
        K = np.array([I + B + C + 2 * D * c2, B + C + 2 * D * c2, C + D * c2])
        assert abs(K @ rate - a3) <= 1e-7 * a3
    assert learner.relative_error() < 1e-4
    assert learner.learnt_system().params[4] == pytest.approx(0.022, rel=1e-6)


def test_the_tail_basis_continues_the_plan_exactly(paper):
    """From x(t0) of the plan, the tail basis's sweep over [t0, T] lands where the plan's does:
    the same controls, so the same motion."""
    problem, lams = paper
    lam = lams["JP"]
    full = run_sweep(problem, None, lam, steps=400, tableau=DOP853, sensitivities=False,
                     record=True)
    for k in (100, 360):  # t0 = 5 s, 18 s
        t0 = k * problem.T / 400
        tail = PlanningProblem(system=problem.system, x0=full.xs[k], y_d=problem.y_d,
                               basis=TailBasis(basis=problem.basis, start=t0), lambda0=lam)
        part = run_sweep(tail, None, lam, steps=400 - k, tableau=DOP853, sensitivities=False)
        np.testing.assert_allclose(part.x_T, full.x_T, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="start must lie in"):
        TailBasis(basis=problem.basis, start=problem.T)


def test_without_perturbation_replanning_changes_nothing(paper):
    """The nominal plant measured exactly: every replan starts within (about) the plans'
    tolerance of the target, and the closed loop moves as the open loop does."""
    problem, lams = paper
    for inverse, lam in lams.items():
        open_run = execute(problem, lam, inverse, NOMINAL, 0, closed_loop=False)
        closed_run = execute(problem, lam, inverse, NOMINAL, 0, closed_loop=True)
        assert len(closed_run.replans) == 20
        assert all(r.accepted and r.error_before <= 2e-6 for r in closed_run.replans)
        np.testing.assert_allclose(closed_run.y, open_run.y, rtol=0, atol=1e-4)
        assert max(open_run.ee_error, open_run.phi_error) <= 2e-6
        assert max(closed_run.ee_error, closed_run.phi_error) <= 2e-6


def test_replanning_closes_the_loop_on_the_mismatched_plant(paper):
    """Issue 14's plant: open loop the base ends tenths of a radian off; replanned, within
    1 mm and 1e-3 rad."""
    problem, lams = paper
    open_run = execute(problem, lams["GLJI_AB"], "GLJI_AB", TARGET_PLANT, 2, closed_loop=False)
    closed_run = execute(problem, lams["GLJI_AB"], "GLJI_AB", TARGET_PLANT, 2, closed_loop=True)
    assert open_run.phi_error > 0.1
    assert closed_run.ee_error <= 1e-3 and closed_run.phi_error <= 1e-3


def test_a_failed_replan_is_recorded_and_the_plan_kept(paper):
    problem, lams = paper
    lam = lams["JP"]
    record, tail, kept = replan(problem.system, problem, 0.0, 4.0,
                                np.array([np.nan, 0.1, 0.2]), (0.02,), lam, "JP")
    assert tail is None and not record.accepted and record.status.startswith("failed:")
    np.testing.assert_array_equal(kept, lam)


def test_the_feedback_is_scaled_within_the_limit_and_saturation_reported(paper):
    """Issue 24/26: with a torque limit the feedback is cut to fit it (torque_budget): the
    plan's feedforward (peak ~0.1 N m) fits 0.12 N m, so the commanded torque never exceeds
    the limit, the motors give what was commanded (MuJoCo's ``actuator_force``) and the run
    says for how long the feedback was cut. Under 0.05 N m the feedforward itself does not
    fit: the commanded torque exceeds the limit, the applied one is it clipped (a motor's law),
    and the run says so. With no limit nothing is cut and applied = commanded."""
    problem, lams = paper
    limit = 0.12
    limited = execute(problem, lams["GLJI_AB"], "GLJI_AB",
                      dataclasses.replace(TARGET_PLANT, torque_limit=limit), 1, closed_loop=False)
    s = limited.saturation
    assert s["limit"] == limit and s["plan_peak_feedforward"] < limit and s["gain_scale"] < 1
    assert s["seconds"] == 0 and s["scaled_seconds"] > 0 and s["peak_commanded"] <= limit * (
        1 + 1e-12)
    np.testing.assert_allclose(limited.applied_torque, limited.torque, rtol=1e-12, atol=1e-15)
    causes = [f["cause"] for f in findings(row_of("GLJI_AB", 1, limited, limited), 1e-3, 1e-3)]
    assert "limited feedback" in causes and "saturation" not in causes
    weak = 0.05
    over = execute(problem, lams["GLJI_AB"], "GLJI_AB",
                   dataclasses.replace(TARGET_PLANT, torque_limit=weak), 1, closed_loop=False)
    s = over.saturation
    assert s["plan_peak_feedforward"] > weak and s["seconds"] > 0 and s["peak_commanded"] > weak
    assert np.abs(over.applied_torque).max() <= weak * (1 + 1e-12)
    assert s["peak_applied"] <= weak * (1 + 1e-12)
    np.testing.assert_allclose(over.applied_torque, np.clip(over.torque, -weak, weak),
                               rtol=1e-12, atol=1e-15)
    causes = [f["cause"] for f in findings(row_of("GLJI_AB", 1, over, over), 1e-3, 1e-3)]
    assert "saturation" in causes and "plan over the limit" in causes
    free = execute(problem, lams["GLJI_AB"], "GLJI_AB", TARGET_PLANT, 1, closed_loop=False)
    assert free.saturation["limit"] is None and free.saturation["seconds"] == 0
    assert free.saturation["scaled_seconds"] == 0 and free.saturation["gain_scale"] == 1
    np.testing.assert_allclose(free.applied_torque, free.torque, rtol=1e-12, atol=1e-15)
    assert not [f for f in findings(row_of("GLJI_AB", 1, free, free), 1e-3, 1e-3)
                if f["cause"] in ("saturation", "limited feedback")]


def test_a_replan_whose_feedforward_exceeds_the_limit_is_not_applied(paper):
    """The plan's feedforward peaks near 0.1 N m; with a 0.05 N m limit a replan that needs
    more is rejected ('over the torque limit') and the plan in charge stays; one that is applied
    needs no more than the limit."""
    problem, lams = paper
    limit = 0.05
    run = execute(problem, lams["GLJI_AB"], "GLJI_AB",
                  dataclasses.replace(TARGET_PLANT, torque_limit=limit), 1, closed_loop=True)
    assert run.saturation["plan_peak_feedforward"] > limit
    over = [r for r in run.replans if r.status == "over the torque limit"]
    assert over and all(not r.accepted and r.peak_feedforward > limit for r in over)
    assert all(r.peak_feedforward <= limit for r in run.replans if r.accepted)
    row = row_of("GLJI_AB", 1, run, run)
    assert row["rejected_reasons"]["over the torque limit"] == len(over)
    causes = {f["cause"] for f in findings(row, 1e-3, 1e-3)}
    assert {"saturation", "plan over the limit", "rejected replans"} <= causes


def test_the_torque_step_at_a_replan_is_bounded_by_the_blend(paper):
    """docs/conventions.md §15: at a replan the command moves by (Δt_c / T_b) D, D the step
    switching at once would make (recorded), plus its own change between control periods
    (at most twice the open loop's largest on the same plant). Noise-free plant, so the steps
    are the controller's alone; every control period recorded."""
    problem, lams = paper
    pert = dataclasses.replace(TARGET_PLANT, angle_noise=0.0, rate_noise=0.0)
    options = ExecuteOptions(record_interval=0.001)
    open_run = execute(problem, lams["GLJI_AB"], "GLJI_AB", pert, 1, options, closed_loop=False)
    own = np.abs(np.diff(open_run.torque, axis=0)).max()
    run = execute(problem, lams["GLJI_AB"], "GLJI_AB", pert, 1, options, closed_loop=True)
    share = options.control_period / options.blend_time
    steps = np.abs(np.diff(run.torque, axis=0)).max(axis=1)  # steps[k - 1]: into t_k
    checked = 0
    for r in run.replans:
        k = round(r.t / options.control_period)
        if k == 0 or not r.accepted:
            continue
        assert steps[k - 1] <= share * r.switch_step + 2 * own
        checked += 1
    assert checked >= 10
    # the bound bites: switching at once would have stepped far more
    assert max(r.switch_step for r in run.replans) > 10 * (share * max(
        r.switch_step for r in run.replans) + 2 * own)


def test_drag_shows_as_a_poor_fit_of_the_learnt_law(paper):
    """Base angular drag takes momentum away, which model (17) has no term for: the learnt law
    leaves a residual far beyond what the measurement noise explains, and the run says so; on
    issue 14's plant (no drag) the residual is the noise's (χ about 1)."""
    problem, lams = paper
    drag = execute(problem, lams["JP"], "JP",
                   dataclasses.replace(TARGET_PLANT, base_angular_drag=3e-3), 1, closed_loop=True)
    assert drag.identification["ratio"] > 10 * FIT_RATIO
    row = row_of("JP", 1, drag, drag, angle_noise=TARGET_PLANT.angle_noise)
    assert "model fit" in {f["cause"] for f in findings(row, 1e-3, 1e-3)}
    if not within(row, 1e-3, 1e-3):
        assert findings(row, 1e-3, 1e-3)
    plain = execute(problem, lams["JP"], "JP", TARGET_PLANT, 1, closed_loop=True)
    assert plain.identification["ratio"] < FIT_RATIO
    assert plain.identification["noise"] > 0


def test_a_plant_that_blows_up_is_reported_diverged_not_nan(paper):
    """Viscous friction 1e3 N m s/rad on the paper's arm is beyond what RK4 at 1 ms integrates:
    the run stops with status 'diverged', and its row carries None, never NaN."""
    problem, lams = paper
    run = execute(problem, lams["JP"], "JP", dataclasses.replace(NOMINAL, viscous=1e3), 0,
                  closed_loop=False)
    assert run.status == "diverged" and "diverged" in run.message
    row = row_of("JP", 0, run, run)
    assert row["run_status"] == "diverged" and row["open_ee_error"] is None
    json.dumps(row, allow_nan=False)
    assert findings(row, 1e-3, 1e-3)[0]["cause"] == "diverged"


@pytest.mark.parametrize("name", sorted(UPPER_BOUNDS))
def test_absurd_magnitudes_are_refused_with_the_range(name):
    with pytest.raises(ValueError, match=rf"{name} must lie in .*{UPPER_BOUNDS[name]:g}\]"):
        Perturbation(**{name: UPPER_BOUNDS[name] * 10})
    Perturbation(**{name: UPPER_BOUNDS[name]})  # the bound itself is allowed


def test_the_fit_ratio_tells_noise_from_an_effect_the_model_lacks(paper):
    """Samples made from model (17) itself (closed form: φ' = (a3 − G θ1' − H θ2') / F) with
    rate noise σ: the learnt law's fit ratio is 1 (the residual is the noise's, χ = 1 ± (2N)^-½).
    The same with a3 drained at 2 %/s (drag, which (17) lacks): χ beyond FIT_RATIO."""
    problem, _ = paper
    system = problem.system
    I, B, C, D = np.asarray(system.params, dtype=float)[:4]
    B, C, D = 1.2 * B, 1.3 * C, 1.1 * D  # the plant's, not the nominal ones

    def learner(drain: float, sigma: float) -> MomentumIdentifier:
        rng = np.random.default_rng(4)
        out = MomentumIdentifier(system, rate_noise=sigma)
        for t in np.arange(5000) * 0.004:
            th1, th2 = 0.5 * math.sin(0.3 * t), 1.0 + 0.8 * math.sin(0.5 * t)
            r1, r2 = 0.15 * math.cos(0.3 * t), 0.4 * math.cos(0.5 * t)
            c = math.cos(th2)
            a3 = 0.022 * (1.0 - drain * t)
            phi_r = (a3 - (B + C + 2 * D * c) * r1 - (C + D * c) * r2) / (I + B + C + 2 * D * c)
            out.add(np.array([0.0, th1, th2]),
                    np.array([phi_r, r1, r2]) + rng.normal(scale=sigma, size=3))
        return out

    fits = learner(0.0, 1e-4)
    assert fits.fit()["ratio"] == pytest.approx(1.0, abs=0.05)
    assert fits.learnt_system() is not system
    assert learner(0.02, 1e-4).fit()["ratio"] > FIT_RATIO


def test_a_miss_without_learning_names_the_nominal_model():
    """A row that missed, with nothing learnt and nothing else seen, is not 'unexplained'."""
    row = {"run_status": "ok", "closed_ee_error": 3e-4, "closed_phi_error": 0.09,
           "torque_limit": None, "identification": None, "rejected_reasons": {},
           "angle_noise": 1e-4}
    assert [f["cause"] for f in findings(row, 1e-3, 1e-3)] == ["nominal model"]
    row["closed_phi_error"] = 1e-4
    assert findings(row, 1e-3, 1e-3) == []


def test_the_plants_own_motor_limits_are_the_mjcfs():
    """SPOT's MJCF declares its source's torque limits, 0.02, 0.02 and 0.0002 N m (Hovell &
    Ulrich's simulator): the executor counts saturation and rejects replans against them, as
    MuJoCo clamps its motors to them; the SRC's declares none."""
    from gljmpa.models.mjcf_example import mjcf_problem
    from gljmpa.validation.controller import motor_limits

    for name, want in (("spot", [0.02, 0.02, 0.0002]), ("src", [math.inf, math.inf])):
        problem = mjcf_problem(name)
        robot = problem.system.model
        model = robot.mujoco_model(target=problem.y_d)
        got = motor_limits(robot, model)
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_the_plants_limits_and_the_controllers_budget_are_findings():
    """A row whose plant left a joint range, turned too fast, had its feedback cut and met
    friction beyond a motor says each; the same row within every limit says none of them."""
    row = {"run_status": "ok", "closed_ee_error": 3e-3, "closed_phi_error": 1e-4,
           "torque_limit": 2e-4, "identification": None, "rejected_reasons": {},
           "angle_noise": 0.0, "closed_joint_margin": -0.01, "open_joint_margin": 0.2,
           "closed_rate_ratio": 1.3, "open_rate_ratio": 0.4, "closed_scaled_seconds": 2.5,
           "friction_over_limit": 4.2, "gain_scale": 0.35}
    causes = [f["cause"] for f in findings(row, 1e-3, 1e-3)]
    assert {"joint limit", "rate limit", "limited feedback", "friction", "low gains"} <= set(
        causes)
    assert causes.count("joint limit") == 1 and causes.count("rate limit") == 1
    row.update(closed_joint_margin=0.01, closed_rate_ratio=0.9, closed_scaled_seconds=0.0,
               friction_over_limit=0.4, closed_ee_error=1e-5)
    assert not {"joint limit", "rate limit", "limited feedback", "friction", "low gains"} & {
        f["cause"] for f in findings(row, 1e-3, 1e-3)}
