"""The replay with the MJCF's constraints on, and its audit (validation/constraint_audit.py).

Independent sources:

- closed forms of prescribed motions of a hand-built robot of spheres: the distance of two
  spheres is |c1 − c2| − r1 − r2 with the centres from the poses typed in (planar: rotation by
  φ; spatial: the quaternion of a rotation about z); a joint's margin and rate from the formula
  of its prescribed angle;
- the plan's own motion: with a constant control θ1' = λ0 the arm's joint angle is θ1(0) + λ0 t,
  so the contact of the hand with the hull (in the base's frame, whatever the base does) starts
  at the θ* where |s + l e(θ*)| = r_hull + r_hand, and without MuJoCo's contacts and limits the
  motion reaches θ1(T) (the plan's own value);
- MuJoCo's force limit: the torque it applies is the one asked, clipped to the force range.
"""

from __future__ import annotations

import json
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from cli_checks import rewrite  # noqa: E402

import gljmpa.models as models  # noqa: E402
from gljmpa.models.limits import limits_of, with_overrides  # noqa: E402
from gljmpa.models.mjcf_robot import MJCFRobot  # noqa: E402
from gljmpa.validation.constraint_audit import audit_constraints  # noqa: E402
from gljmpa.validation.replay import ReplayOptions, replay  # noqa: E402
from gljmpa.validation.replay_result import Replay  # noqa: E402

#: The robot: a hull sphere on the base, a hand sphere at the end of link 1 (the origin of
#: link 2), a rock sphere fixed in the world.
SHOULDER, LINK, R_HULL, R_HAND = np.array([0.5, 0.0]), 0.6, 0.3, 0.1
ROCK, R_ROCK = np.array([0.0, 3.0, 0.0]), 0.2
XML = """<mujoco><compiler angle="radian"/><option gravity="0 0 0" timestep="0.001"/><worldbody>
  <geom name="rock" type="sphere" size="{r_rock}" pos="{rock}"/>
  <body name="base">{base}<inertial pos="0 0 0" mass="10" diaginertia="1 1 1"/>
    <geom name="hull" type="sphere" size="{r_hull}"/>
    <body name="l1" pos="0.5 0 0"><joint name="q1" type="hinge" axis="0 0 1" {range}/>
      <inertial pos="0.3 0 0" mass="1" diaginertia="0.01 0.05 0.05"/>
      <body name="l2" pos="0.6 0 0"><joint name="q2" type="hinge" axis="0 0 1"/>
        <inertial pos="0.2 0 0" mass="0.5" diaginertia="0.01 0.02 0.02"/>
        <geom name="hand" type="sphere" size="{r_hand}"/><site name="ee" pos="0.4 0 0"/>
      </body></body></body></worldbody>{actuators}</mujoco>"""
PLANAR = ('<joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" '
          'axis="0 1 0"/><joint name="phi" type="hinge" axis="0 0 1"/>')
FREE = '<freejoint name="free"/>'


def make_robot(*, spatial=False, joint_range="", actuators="") -> MJCFRobot:
    xml = XML.format(base=FREE if spatial else PLANAR, range=joint_range, actuators=actuators,
                     r_rock=R_ROCK, rock=" ".join(map(str, ROCK)), r_hull=R_HULL,
                     r_hand=R_HAND)
    return MJCFRobot(xml=xml, ee_site="ee", momentum=[0.0, 0.0, 0.0] if spatial else [0.0])


def compiled(robot):
    return robot.mujoco_model(target=np.zeros(6 if robot.spatial else 3))


def prescribed(robot, t, qpos, *, qvel=None, applied=None, commanded=None) -> Replay:
    """A Replay of a motion typed in (MuJoCo's recordings stood in for by the formulas)."""
    n, k = len(robot.arm_joints), t.size
    width = 3 if robot.spatial else 2
    return Replay(inverse="typed", options=ReplayOptions(), a3=0.0, t=t, qpos=qpos,
                  ee_base=np.zeros((k, width)), torque=np.zeros((k, n)),
                  linear_momentum=np.zeros((k, width)), angular_momentum=np.zeros(k),
                  plan_x=qpos[:, width:], plan_ee=np.zeros((k, width)), wall_time=0.0,
                  spatial=robot.spatial, qvel=qvel, applied_torque=applied,
                  commanded_torque=commanded)


def closed_form_distances(B, phi, theta1):
    """(rock–hull, rock–hand, hull–hand) distances [m] of poses: base position B (K, 3), its
    rotation φ about z, joint 1's angle (link 2's origin is link 1's tip)."""
    c, s = np.cos(phi), np.sin(phi)
    local = SHOULDER[None, :] + LINK * np.column_stack([np.cos(theta1), np.sin(theta1)])
    hand = B.copy()
    hand[:, 0] += c * local[:, 0] - s * local[:, 1]
    hand[:, 1] += s * local[:, 0] + c * local[:, 1]
    return np.column_stack([np.linalg.norm(B - ROCK, axis=1) - R_ROCK - R_HULL,
                            np.linalg.norm(hand - ROCK, axis=1) - R_ROCK - R_HAND,
                            np.linalg.norm(local, axis=1) - R_HULL - R_HAND])


def poses(spatial: bool, t, B, phi, theta1, theta2):
    if spatial:
        quat = np.column_stack([np.cos(phi / 2), 0 * t, 0 * t, np.sin(phi / 2)])
        return np.column_stack([B, quat, theta1, theta2])
    return np.column_stack([B[:, :2], phi, theta1, theta2])


@pytest.mark.parametrize("spatial", [False, True], ids=["planar", "spatial"])
def test_min_clearance_is_the_closed_form_distance_of_two_spheres(spatial):
    robot = make_robot(spatial=spatial)
    model = compiled(robot)
    limits = with_overrides(limits_of(robot, model), robot, model, clearance=0.05)
    assert len(limits.pairs) == 3  # rock–hull, rock–hand, hull–hand (l1 has no geom)
    t = np.linspace(0.0, 2.0, 2001)
    # the base flies to the rock turning (and, spatial, rising): the hand passes through it
    B = np.column_stack([0.2 * t - 0.1 * t**2, 1.1 * t + 0.05 * t**2,
                         (0.05 * t if spatial else 0 * t)])
    phi, theta1 = 0.6 * t + 0.3 * np.sin(2.0 * t), 0.5 + 0.4 * t
    audit = audit_constraints(model, robot,
                              prescribed(robot, t, poses(spatial, t, B, phi, theta1, t)), limits)
    expected = closed_form_distances(B, phi, theta1)
    k, pair = np.unravel_index(np.argmin(expected), expected.shape)
    assert pair == 1 and 0 < k < t.size - 1  # rock–hand, inside the motion: the pose counts
    assert audit["min_clearance"] == pytest.approx(expected[k, pair], abs=1e-9)
    assert audit["min_clearance_time"] == t[k]
    assert audit["min_clearance_pair"] == ["world", "l2"]
    assert audit["min_clearance_geoms"] == ["rock", "hand"]
    assert audit["clearance_instants"] == 2001
    below = np.flatnonzero(expected.min(axis=1) < 0.05)
    assert audit["below_clearance"] == [t[below[0]], t[below[-1]]]
    assert any(line.startswith("clearance") and "between world and l2" in line
               for line in audit["violations"])


def test_a_coarse_recording_is_interpolated_to_the_instants():
    """A motion linear in time, recorded at 101 instants: interpolated exactly, so the audit's
    minimum over 2001 instants is the closed form's there (and not the recording's)."""
    robot = make_robot()
    model = compiled(robot)
    limits = limits_of(robot, model)
    def motion(t):
        return np.column_stack([0.1 * t, 1.25 * t, 0 * t]), 0.5 * t, 0.5 + 0.4 * t

    coarse = np.linspace(0.0, 2.0, 101)
    B, phi, theta1 = motion(coarse)
    audit = audit_constraints(model, robot, prescribed(
        robot, coarse, poses(False, coarse, B, phi, theta1, coarse)), limits, instants=2001)
    fine = np.linspace(0.0, 2.0, 2001)
    expected = closed_form_distances(*motion(fine))
    k, pair = np.unravel_index(np.argmin(expected), expected.shape)
    assert pair == 1 and k % 20  # the rock and the hand, between two recorded instants
    assert audit["clearance_instants"] == 2001
    assert audit["min_clearance"] == pytest.approx(expected[k, pair], abs=1e-9)
    assert audit["min_clearance_time"] == pytest.approx(fine[k], abs=1e-12)


def test_joint_margin_and_rate_ratio_are_the_closed_forms():
    robot = make_robot()
    model = compiled(robot)
    t = np.linspace(0.0, 2.0, 2001)
    omega = math.pi / 2  # θ1 = 0.9 sin ωt peaks at t = 1 s, a recorded instant
    theta1, theta2 = 0.9 * np.sin(omega * t), 0.6 * t - 0.5
    rates = np.column_stack([0.9 * omega * np.cos(omega * t), np.full_like(t, 0.6)])
    qpos = poses(False, t, np.zeros((t.size, 3)), 0 * t, theta1, theta2)
    limits = with_overrides(limits_of(robot, model), robot, model,
                            joint_range={"q1": (-1.0, 1.2), "q2": (-2.0, 2.0)},
                            rate={"q1": 2.0, "q2": 0.5})
    audit = audit_constraints(model, robot, prescribed(robot, t, qpos, qvel=rates), limits)
    assert audit["joint_margin"] == pytest.approx(1.2 - 0.9, abs=1e-12)
    assert (audit["joint_margin_joint"], audit["joint_margin_time"]) == ("q1", 1.0)
    assert audit["max_rate_ratio"] == pytest.approx(0.6 / 0.5, abs=1e-12)
    assert audit["max_rate_joint"] == "q2" and audit["rate_source"] == "MuJoCo qvel"
    assert [line.split(" rate")[0] for line in audit["violations"]] == ["joint q2"]
    # a tighter range: out of it by 0.1 rad at t = 1 s; rates from the recorded angles
    tight = with_overrides(limits, robot, model, joint_range={"q1": (-1.0, 0.8)},
                           rate={"q1": 10.0, "q2": 0.5})
    audit = audit_constraints(model, robot, prescribed(robot, t, qpos), tight)
    assert audit["joint_margin"] == pytest.approx(-0.1, abs=1e-12)
    assert audit["max_rate_ratio"] == pytest.approx(1.2, abs=1e-9)  # θ2 linear: exact
    assert audit["rate_source"].startswith("central differences")
    assert any(line.startswith("joint q1 out of its range by 0.1 rad at t = 1 s")
               for line in audit["violations"])


def test_torque_ratio_of_asymmetric_limits():
    robot = make_robot()
    model = compiled(robot)
    t = np.linspace(0.0, 2.0, 201)
    applied = np.column_stack([0.3 * np.sin(math.pi * t), np.full_like(t, -0.5)])
    limits = with_overrides(limits_of(robot, model), robot, model)
    from dataclasses import replace
    limits = replace(limits, torque={"q1": (-1.0, 0.5), "q2": (-0.4, 2.0)})
    qpos = poses(False, t, np.zeros((t.size, 3)), 0 * t, 0 * t, 0 * t)
    audit = audit_constraints(model, robot,
                              prescribed(robot, t, qpos, applied=applied, commanded=applied),
                              limits)
    # q1: 0.3/0.5 at its peak (t = 0.5 s); q2: -0.5/-0.4 = 1.25 throughout
    assert audit["max_torque_ratio"] == pytest.approx(1.25, abs=1e-12)
    assert audit["max_torque_joint"] == "q2"
    assert any(line.startswith("joint q2 torque 1.25") for line in audit["violations"])


# --- replays in MuJoCo with its constraints on ------------------------------------------------

T = 2.0
LAMBDA0 = math.pi / T  # θ1' = π/2: θ1 from 0 to π, the hand through the hull


def swing(robot, **entries):
    problem = robot.problem(x0=[0.0, 0.0, 0.0], y_d=[0.0, 0.5, 0.5], T=T)
    lam = np.zeros(problem.s)
    for index, value in entries.items():
        lam[int(index[1:])] = value
    return problem, lam


@pytest.mark.parametrize("mode", ["fast", "exact"])
def test_a_replay_driven_into_contact_counts_the_contacts(mode):
    robot = make_robot()
    problem, lam = swing(robot, l0=LAMBDA0)
    model = compiled(robot)
    limits = limits_of(robot, model)
    # the hand meets the hull (base frame) where |s + l e(θ*)|² = 0.61 + 0.6 cos θ* = 0.4²
    touch = math.acos((0.4**2 - SHOULDER @ SHOULDER - LINK**2) / (2 * LINK * SHOULDER[0]))
    first = touch / LAMBDA0
    on = replay(problem, lam, ReplayOptions(mode=mode, constraints="auto"))
    audit = audit_constraints(model, robot, on, limits)
    assert audit["contacts"]["steps"] > 0 and audit["contacts"]["max"] >= 1
    assert abs(audit["contacts"]["first_time"] - first) <= 2 * on.options.timestep
    assert any(line.startswith("contacts at") for line in audit["violations"])
    off = replay(problem, lam, ReplayOptions(mode=mode, constraints="none"))
    audit = audit_constraints(model, robot, off, limits)
    assert audit["contacts"] == {"steps": 0, "max": 0, "first_time": None}
    assert not np.any(off.ncon)
    # without contacts the hand goes through: at θ1 = π it is 0.1 m from the hull's centre
    assert audit["min_clearance"] == pytest.approx(0.1 - R_HULL - R_HAND, abs=1e-5)
    assert audit["min_clearance_pair"] == ["base", "l2"]
    assert any("between base and l2" in line for line in audit["violations"])


def test_mujoco_holds_the_joint_limit_only_with_constraints_on():
    robot = make_robot(joint_range='range="-1 1"')
    problem, lam = swing(robot, l0=LAMBDA0)
    model = compiled(robot)
    limits = limits_of(robot, model)
    assert limits.joint_range == {"q1": (-1.0, 1.0)}
    on = audit_constraints(model, robot, replay(problem, lam, ReplayOptions()), limits)
    off = audit_constraints(model, robot,
                            replay(problem, lam, ReplayOptions(constraints="none")), limits)
    assert off["joint_margin"] == pytest.approx(1.0 - math.pi, abs=1e-5)  # the plan's θ1(T)
    assert -0.1 < on["joint_margin"]  # MuJoCo's soft limit: a little beyond, not 2 rad
    for audit in (on, off):
        assert audit["joint_margin_joint"] == "q1"
        assert (audit["joint_margin"] < 0) == any(line.startswith("joint q1 out of its range")
                                                  for line in audit["violations"])


@pytest.mark.parametrize("mode", ["fast", "exact"])
def test_a_force_limited_actuator_saturates_and_is_named(mode):
    limit = 0.002
    robot = make_robot(actuators=f'<actuator><motor name="m1" joint="q1" '
                                 f'forcerange="{-limit} {limit}"/></actuator>')
    problem, lam = swing(robot, l1=0.3)  # θ1' = 0.3 sin ωt: some 0.1 N m at joint 1
    model = compiled(robot)
    limits = limits_of(robot, model)
    assert limits.torque == {"q1": (-limit, limit)}
    r = replay(problem, lam, ReplayOptions(mode=mode))
    # MuJoCo applies what was asked, clipped to the force range
    np.testing.assert_allclose(r.applied_torque[:, 0],
                               np.clip(r.commanded_torque[:, 0], -limit, limit),
                               rtol=0, atol=1e-15)
    audit = audit_constraints(model, robot, r, limits)
    assert audit["max_torque_ratio"] == pytest.approx(1.0, abs=1e-12)
    assert audit["max_commanded_torque_ratio"] > 10
    assert any(line.startswith("joint q1 saturated") for line in audit["violations"])
    # --constraints none: the force range off, the torque asked is applied
    free = replay(problem, lam, ReplayOptions(mode=mode, constraints="none"))
    np.testing.assert_allclose(free.applied_torque, free.commanded_torque, rtol=1e-14,
                               atol=1e-15)
    assert audit_constraints(model, robot, free, limits)["max_torque_ratio"] > 10


def test_a_joints_actuatorfrcrange_bounds_its_torque_as_mujoco_clamps_it():
    """A joint's ``actuatorfrcrange`` caps its actuators' total force; with a looser actuator
    forcerange the joint's cap is the torque limit. Expected: MuJoCo's own qfrc_actuator for a
    control far beyond both, on each side."""
    import mujoco

    robot = make_robot(joint_range='actuatorfrcrange="-0.003 0.005"',
                       actuators='<actuator><motor name="m1" joint="q1" '
                                 'forcerange="-1 1"/></actuator>')
    model = compiled(robot)
    assert limits_of(robot, model).torque == {"q1": (-0.003, 0.005)}
    data = mujoco.MjData(model)
    dof = int(model.jnt_dofadr[model.joint("q1").id])
    for ctrl, side in ((100.0, 1), (-100.0, 0)):
        data.ctrl[:] = ctrl
        mujoco.mj_forward(model, data)
        assert data.qfrc_actuator[dof] == limits_of(robot, model).torque["q1"][side]


def test_the_srcs_replays_are_the_same_with_constraints_on_or_off():
    problem = models.paper_problem(T=2.0)
    lam = np.random.default_rng(5).normal(scale=0.15, size=problem.s)
    for mode in ("fast", "exact"):
        a = replay(problem, lam, ReplayOptions(mode=mode, constraints="auto"))
        b = replay(problem, lam, ReplayOptions(mode=mode, constraints="none"))
        np.testing.assert_array_equal(a.qpos, b.qpos)
        np.testing.assert_array_equal(a.angular_momentum, b.angular_momentum)
        assert not np.any(a.ncon)


def test_a_bad_constraints_mode_is_refused():
    with pytest.raises(ValueError, match="unknown constraints mode 'off'"):
        ReplayOptions(constraints="off")


# --- `gljmpa simulate` -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def plan_files(tmp_path_factory):
    """Plan files of the robot: the swing through the hull, and staying still (λ = 0)."""
    from gljmpa.planner import PlanOptions, plan
    from gljmpa.planner.io import save_plan

    folder = tmp_path_factory.mktemp("plans")
    robot = make_robot()
    out = {}
    for name, entries in (("swing", {"l0": LAMBDA0}), ("still", {})):
        problem, lam = swing(robot, **entries)
        result = plan(problem, "JP", PlanOptions(max_iter=0), lambda0=lam)
        out[name] = save_plan(folder / f"plan_{name}.npz", problem, result)
    return out


def simulate(path, out, *extra):
    from gljmpa.app.cli import main

    return main(["simulate", "--plan", str(path), "--out", str(out), "--quiet", "--json",
                 "--no-figures", "--no-require-converged", "--target-tol", "1e9", *extra])


def test_simulate_fails_on_contacts_naming_them(plan_files, tmp_path, capsys):
    assert simulate(plan_files["swing"], tmp_path / "on", "--constraints", "auto") == 1
    captured = capsys.readouterr()
    (entry,) = json.loads(captured.out)["results"]
    audit = entry["constraints"]
    assert audit["contacts"]["steps"] > 0 and audit["enforced"]
    assert audit["min_clearance"] < 0 and audit["min_clearance_pair"] == ["base", "l2"]
    lines = [line for line in captured.err.splitlines() if line.startswith("gljmpa: JP: ")]
    assert lines == [f"gljmpa: JP: {line}" for line in audit["violations"]] and len(lines) == 2
    saved = json.loads((tmp_path / "on" / "validation.json").read_text())
    assert saved["results"][0]["constraints"]["violations"] == audit["violations"]
    assert saved["replay"]["constraints"] == "auto"
    # --constraints none: the unconstrained replay; its violations said, not failed on
    assert simulate(plan_files["swing"], tmp_path / "off", "--constraints", "none") == 0
    captured = capsys.readouterr()
    audit = json.loads(captured.out)["results"][0]["constraints"]
    assert audit["contacts"]["steps"] == 0 and not audit["enforced"]
    assert "(not enforced: the replay's --constraints none)" in captured.err


def test_simulate_audits_against_the_plan_files_limits(plan_files, tmp_path, capsys):
    """A plan file's constraints: its limits (a clearance of 0.8 m, the still arm's hand is
    1.1 − 0.4 = 0.7 m from the hull) and its mode (none: not failed on)."""
    with np.load(plan_files["still"]) as archive:
        summary = json.loads(str(archive["summary"]))
    for mode, code in (("auto", 1), ("none", 0)):
        summary["constraints"] = {"mode": mode, "limits": {"clearance": 0.8, "rate": {"q1": 1}}}
        path = rewrite(plan_files["still"], tmp_path / f"plan_{mode}.npz",
                       summary=np.array(json.dumps(summary)))
        assert simulate(path, tmp_path / mode, "--constraints", "auto") == code
        captured = capsys.readouterr()
        audit = json.loads(captured.out)["results"][0]["constraints"]
        assert audit["min_clearance"] == pytest.approx(LINK + SHOULDER[0] - R_HULL - R_HAND,
                                                       abs=1e-9)
        assert audit["required_clearance"] == 0.8 and audit["max_rate_ratio"] == 0.0
        assert audit["violations"] == [
            "clearance 0.7 m < 0.8 m between base and l2 at t = 0 s (below it from t = 0 s "
            "to 2 s)"]
        assert ("not enforced: the plan was made with --constraints none" in captured.err) == (
            mode == "none")
    summary["constraints"] = {"mode": "auto", "limits": {"rate": {"q9": 1.0}}}
    bad = rewrite(plan_files["still"], tmp_path / "plan_bad.npz",
                  summary=np.array(json.dumps(summary)))
    assert simulate(bad, tmp_path / "bad", "--constraints", "auto") == 2
    assert "no arm joint 'q9' to limit" in capsys.readouterr().err


def test_the_torque_a_replay_reads_at_T_is_the_plans():
    """SPOT's example replayed with its limits on: at every recorded instant, T included, the
    torque the actuators ask and apply is the plan's own (MuJoCo's inverse dynamics along it,
    the replay's feedforward) up to the hold of a step's command (the feedback adds only what
    the tracking error asks, here ~1e-14 rad). Its largest ratio to the limit is then the
    plan's, and no joint saturates (the last reading, at T, once read the feedback's bias
    alone: 428 × the limit of joint 3)."""
    from gljmpa.models.mjcf_example import mjcf_problem
    from gljmpa.models.robot_constraints import constrained_problem
    from gljmpa.planner import PlanOptions, plan

    problem = mjcf_problem("spot")
    robot = problem.system.model
    problem = constrained_problem(problem, "auto", example={"rate": 0.5235987755982988,
                                                            "clearance": 0.01})
    result = plan(problem, "GLJI_AB", PlanOptions(gamma=0.5))
    options = ReplayOptions()
    r = replay(problem, result.lam, options)
    # the actuators hold each step's command over the step: within h · max |τ'| of τ(t_k)
    # (τ' from the recorded torques), twice for the feedback's share
    rate = np.abs(np.diff(r.torque, axis=0) / np.diff(r.t)[:, None]).max()
    bound = 2.0 * options.timestep * rate
    np.testing.assert_allclose(r.commanded_torque, r.torque, rtol=0, atol=bound)
    np.testing.assert_allclose(r.applied_torque, r.torque, rtol=0, atol=bound)
    audit = audit_constraints(compiled(robot), robot, r, limits_of(robot, compiled(robot)))
    assert not any("saturated" in line for line in audit["violations"])
    assert audit["max_commanded_torque_ratio"] == pytest.approx(
        result.constraints["max_torque_ratio"], rel=1e-3)
