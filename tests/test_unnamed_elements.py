"""Robots whose MJCF leaves joints and bodies unnamed, or already uses the names gljmpa gives
its own additions, plan, replay (fast and exact), draw and execute like their named twins.

Each robot is compared with its *named twin*: the same MJCF text with every element named
(or, for the colliding robot, the colliding names replaced by neutral ones). The two are the
same physics, so every recorded number of the replays and the executions must agree to 1e-12
— an independent reference: the twin goes through the names the code always handled. The
replays themselves are also held to the planner (1e-7, as for the shipped robots in
test_spatial_replay.py), so the comparison is between correct runs.
"""

from __future__ import annotations

import json
import os
import re

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from gljmpa.app.cli import main  # noqa: E402
from gljmpa.models.mjcf_robot import MJCFRobot  # noqa: E402
from gljmpa.models.spec_names import compile_additions, unique_name  # noqa: E402
from gljmpa.planner import FourierBasis, PlanningProblem, PlanOptions, plan  # noqa: E402
from gljmpa.validation.execution import ExecuteOptions, execute  # noqa: E402
from gljmpa.validation.fast_replay import fast_model  # noqa: E402
from gljmpa.validation.plant import Perturbation, build_plant  # noqa: E402
from gljmpa.validation.replay import ReplayOptions, replay  # noqa: E402

#: A planar 3-link arm on a planar base (slide, slide, hinge), every element named. Contacts
#: are off: the reduced model has none, and overlapping link geoms would collide in MuJoCo.
PLANAR = """<mujoco>
  <option gravity="0 0 0"><flag contact="disable"/></option>
  <worldbody>
    <body name="base">
      <joint name="bx" type="slide" axis="1 0 0"/>
      <joint name="by" type="slide" axis="0 1 0"/>
      <joint name="phi" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.2 0.2 0.05" mass="10"/>
      <body name="l1" pos="0.2 0 0">
        <joint name="j1" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>
        <body name="l2" pos="0.5 0 0">
          <joint name="j2" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="1"/>
          <body name="l3" pos="0.4 0 0">
            <joint name="j3" type="hinge" axis="0 0 1"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5"/>
            <site name="ee" pos="0.3 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""

#: A 6-joint arm on a free-floating base (a free joint), every element named.
SPATIAL = """<mujoco>
  <option gravity="0 0 0"><flag contact="disable"/></option>
  <worldbody>
    <body name="base">
      <freejoint name="free"/>
      <geom type="box" size="0.3 0.3 0.3" mass="50"/>
      <body name="l1" pos="0 0 0.3">
        <joint name="j1" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.04" mass="2"/>
        <body name="l2" pos="0 0 0.3">
          <joint name="j2" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0.6 0 0" size="0.04" mass="2"/>
          <body name="l3" pos="0.6 0 0">
            <joint name="j3" type="hinge" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1.5"/>
            <body name="l4" pos="0.5 0 0">
              <joint name="j4" type="hinge" axis="1 0 0"/>
              <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.03" mass="0.5"/>
              <body name="l5" pos="0.1 0 0">
                <joint name="j5" type="hinge" axis="0 1 0"/>
                <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.03" mass="0.5"/>
                <body name="l6" pos="0.1 0 0">
                  <joint name="j6" type="hinge" axis="1 0 0"/>
                  <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.02" mass="0.3"/>
                  <site name="ee" pos="0.1 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""

#: The planar arm with, besides its own, elements carrying the names gljmpa gives its
#: additions: the last link is a body ``gljmpa_payload``; the first hinge is unnamed and the
#: second is called ``gljmpa_joint_3`` (what gljmpa would call the unnamed joint 3); the base
#: is unnamed and a link is called ``gljmpa_body_1``; a motor ``gljmpa_motor_j1`` drives j2
#: and one called ``gljmpa_ramp_gljmpa_joint_3`` drives j3; a tendon ``gljmpa_pd_0``,
#: sensors ``gljmpa_ee`` and ``gljmpa_angmom``, and a site ``target`` on a link (not the base:
#: not the marker, it must stay where it is). ``{g}`` is ``gljmpa_`` (the colliding robot) or
#: ``user_`` (its twin, the same MJCF without a collision).
COLLIDING = """<mujoco>
  <option gravity="0 0 0"><flag contact="disable"/></option>
  <worldbody>
    <body {base}>
      <joint name="bx" type="slide" axis="1 0 0"/>
      <joint name="by" type="slide" axis="0 1 0"/>
      <joint name="phi" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.2 0.2 0.05" mass="10"/>
      <body name="{g}body_1" pos="0.2 0 0">
        <joint {j1} type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>
        <site name="target" pos="0.25 0 0"/>
        <body name="l2" pos="0.5 0 0">
          <joint name="{g}joint_3" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="1"/>
          <body name="{g}payload" pos="0.4 0 0">
            <joint name="j3" type="hinge" axis="0 0 1"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5"/>
            <site name="ee" pos="0.3 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon><fixed name="{g}pd_0"><joint joint="j3" coef="1"/></fixed></tendon>
  <actuator>
    <motor name="{g}motor_j1" joint="{g}joint_3"/>
    <motor name="{g}ramp_{g}joint_3" joint="j3"/>
  </actuator>
  <sensor>
    <framepos name="{g}ee" objtype="site" objname="ee"/>
    <subtreeangmom name="{g}angmom" body="world"/>
  </sensor>
</mujoco>"""


def unnamed(xml: str, tags: str = "body|joint|freejoint") -> str:
    """``xml`` with the names of its elements ``tags`` removed (default: bodies and joints,
    the free joint included)."""
    return re.sub(rf'(<(?:{tags})\b[^>]*?) name="[^"]*"', r"\1", xml)


def colliding(twin: bool) -> str:
    g = "user_" if twin else "gljmpa_"
    return COLLIDING.format(g=g, base='name="base"' if twin else "",
                            j1='name="j1"' if twin else "")


def _problem(xml: str, momentum, x0, x1, T: float) -> PlanningProblem:
    system = MJCFRobot(xml=xml, momentum=momentum).system
    basis = FourierBasis(T=T, harmonics=2)
    return PlanningProblem(system=system, x0=np.asarray(x0, dtype=float),
                           y_d=np.asarray(system.k(np.asarray(x1, dtype=float))), basis=basis,
                           lambda0=np.zeros(system.m * basis.size), name="twin")


PLANAR_CASE = dict(momentum=[0.02], x0=[0.0, 0.5, 0.5, 0.5], x1=[0.1, 0.7, 0.3, 0.6], T=2.0)
SPATIAL_CASE = dict(momentum=[0.01, -0.02, 0.015], x0=[1, 0, 0, 0, 0.3, 0.4, -0.5, 0.3, 0.4, 0.3],
                    x1=[np.cos(0.025), 0, 0, np.sin(0.025), 0.5, 0.6, -0.7, 0.5, 0.6, 0.5],
                    T=2.0)
#: The planar arm wholly unnamed (its base body too); the spatial one with an unnamed
#: ``<freejoint/>`` (the issue's: ``simulate --plan`` stopped on KeyError "Invalid name '#0'").
CASES = {"planar unnamed": (unnamed(PLANAR), PLANAR, PLANAR_CASE),
         "spatial unnamed free joint": (unnamed(SPATIAL, "freejoint"), SPATIAL, SPATIAL_CASE),
         "colliding names": (colliding(False), colliding(True), PLANAR_CASE)}


@pytest.fixture(scope="module", params=list(CASES))
def twins(request):
    """(robot's problem, its λ, the twin's problem, the twin's λ): each planned on its own."""
    xml, twin_xml, case = CASES[request.param]
    out = []
    for text in (xml, twin_xml):
        problem = _problem(text, **case)
        result = plan(problem, "GLJI_AB", PlanOptions(gamma=0.5, tol=1e-9))
        assert result.converged, result.message
        out += [problem, result.lam]
    return out


def test_the_unnamed_robots_elements_are_unnamed():
    """The test's own premise: the stripped MJCF really has no joint or body names (but the
    world's), and the robot refers to them by id."""
    model = mujoco.MjModel.from_xml_string(CASES["planar unnamed"][0])
    assert not any(model.joint(j).name for j in range(model.njnt))
    assert not any(model.body(b).name for b in range(1, model.nbody))
    robot = MJCFRobot(xml=CASES["planar unnamed"][0], momentum=[0.0])
    assert robot.base_joints == (0, 1, 2) and robot.arm_joints == (3, 4, 5)
    assert robot.base_body == 1 and robot.system.input_labels == ("#3'", "#4'", "#5'")
    model = mujoco.MjModel.from_xml_string(CASES["spatial unnamed free joint"][0])
    assert not model.joint(0).name and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    robot = MJCFRobot(xml=CASES["spatial unnamed free joint"][0], momentum=[0, 0, 0])
    assert robot.base_joints == (0,) and robot.arm_joints == tuple(f"j{i}" for i in range(1, 7))


def test_the_plans_are_the_twins(twins):
    """Names do not reach the reduced model: the robot and its twin plan the same λ."""
    problem, lam, twin_problem, twin_lam = twins
    np.testing.assert_allclose(lam, twin_lam, rtol=0, atol=1e-12 * max(1, np.abs(twin_lam).max()))


def _close(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, float(np.abs(b).max())))


@pytest.mark.parametrize("mode", ["fast", "exact"])
def test_replays_follow_the_plan_and_equal_the_twins(twins, mode):
    """Fast and exact replays of the robot run (no KeyError on '#0', no unknown transmission
    target '#3'), follow the planner (base orientation and end effector within 1e-7), and
    record what the twin's replay records, to 1e-12: so every check made of a replay (its
    momentum drift, deviations, errors to the target) is the twin's."""
    problem, lam, twin_problem, twin_lam = twins
    options = ReplayOptions(mode=mode, a1=0.01, a2=-0.02)
    rp, twin = replay(problem, lam, options), replay(twin_problem, lam, options)
    m, expected = rp.metrics(), twin.metrics()
    assert m["max_phi_deviation"] <= 1e-7 and m["max_ee_deviation"] <= 1e-7
    for field in ("t", "qpos", "ee_base", "torque", "linear_momentum", "angular_momentum",
                  "plan_x", "plan_ee"):
        _close(getattr(rp, field), getattr(twin, field))
    for key, value in expected.items():
        if key != "wall_time" and isinstance(value, float):
            assert m[key] == pytest.approx(value, rel=0, abs=1e-12), key


def test_an_execution_equals_the_twins(twins):
    """`gljmpa execute`'s run (open loop, on a plant with a payload, scaled links, friction
    and a momentum error: every element the plant edits, found by id) records what the twin's
    does, to 1e-12."""
    problem, lam, twin_problem, _ = twins
    pert = Perturbation(payload=0.3, link_scale=0.2, base_scale=0.1, viscous=0.01,
                        coulomb=0.002, base_drag=0.05, base_angular_drag=0.05,
                        momentum_error=0.1)
    options = ExecuteOptions(replan_period=problem.T)
    runs = [execute(p, lam, "GLJI_AB", pert, 1, options, closed_loop=False)
            for p in (problem, twin_problem)]
    for field in ("t", "y", "y_ref", "torque", "angular_momentum", "x", "qpos"):
        _close(getattr(runs[0], field), getattr(runs[1], field))
    assert runs[0].ee_error == pytest.approx(runs[1].ee_error, rel=0, abs=1e-12)
    assert runs[0].payload_mass == runs[1].payload_mass > 0


KINDS = [(mujoco.mjtObj.mjOBJ_BODY, "nbody"), (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
         (mujoco.mjtObj.mjOBJ_SITE, "nsite"), (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
         (mujoco.mjtObj.mjOBJ_TENDON, "ntendon"), (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor")]


def _signature(model, kind, i) -> tuple:
    """What makes element i of ``kind`` the one it is (bodies and joints keep their ids:
    gljmpa adds no joint, and the payload hangs from the last body; sites do not, the marker
    on the base comes first)."""
    if i < 0:
        return ("missing",)
    obj = mujoco.mjtObj
    return {obj.mjOBJ_BODY: lambda: (i, float(model.body_mass[i]), int(model.body_parentid[i])),
            obj.mjOBJ_JOINT: lambda: (i, int(model.jnt_type[i]), int(model.jnt_bodyid[i])),
            obj.mjOBJ_SITE: lambda: (int(model.site_bodyid[i]), *model.site_pos[i]),
            obj.mjOBJ_ACTUATOR: lambda: (int(model.actuator_trntype[i]),
                                         int(model.actuator_trnid[i, 0])),
            obj.mjOBJ_TENDON: lambda: (int(model.tendon_num[i]),
                                       int(model.wrap_objid[model.tendon_adr[i]])),
            obj.mjOBJ_SENSOR: lambda: (int(model.sensor_type[i]), mujoco.mj_id2name(
                model, int(model.sensor_objtype[i]), int(model.sensor_objid[i])))
            }[kind]()


def test_gljmpas_names_never_take_the_users():
    """Every name the colliding MJCF uses is still the user's element, unchanged, in the fast
    replay's model and the plant; gljmpa's own elements got fresh names; the user's site
    ``target`` (on a link, not the base) is not moved to the target."""
    xml = colliding(False)
    robot = MJCFRobot(xml=xml, momentum=[0.0])
    user = mujoco.MjModel.from_xml_string(xml)
    target = np.array([0.0, 0.9, 0.2])
    fast = fast_model(robot, target, 0.001, "RK4").model
    plant = build_plant(robot, Perturbation(payload=0.3), np.random.default_rng(0),
                        target=target, timestep=0.001).model
    for model in (fast, plant):
        for kind, count in KINDS:
            for i in range(getattr(user, count)):
                name = mujoco.mj_id2name(user, kind, i)
                if name:  # the same element, whatever its id now
                    same = mujoco.mj_name2id(model, kind, name)
                    assert _signature(model, kind, same) == _signature(user, kind, i), name
        marker = model.site("gljmpa_target")  # gljmpa's marker, on the base, at the target
        assert marker.bodyid[0] == 1
        np.testing.assert_array_equal(marker.pos, [0.9, 0.2, 0.1])
    # the user's actuator called gljmpa_motor_j1 drives j2 (named gljmpa_joint_3), as written
    assert fast.actuator_trnid[fast.actuator("gljmpa_motor_j1").id, 0] == fast.joint(
        "gljmpa_joint_3").id
    # the unnamed first hinge got a name of gljmpa's that no joint had
    assert fast.joint(robot.arm_joints[0]).name == "gljmpa_joint_3_2"
    payload = plant.body("gljmpa_payload_2")  # the user's gljmpa_payload is a link
    assert payload.parentid[0] == plant.body("gljmpa_payload").id
    assert plant.body("gljmpa_payload").mass[0] == user.body("gljmpa_payload").mass[0]


def test_gljmpas_own_faults_are_not_blamed_on_the_model():
    """A model gljmpa's additions break is reported as gljmpa's fault, not the MJCF's or
    MuJoCo's."""
    spec = mujoco.MjSpec.from_string(PLANAR)
    spec.add_actuator(name=unique_name(spec, "actuator", "gljmpa_motor"), target="nowhere")
    with pytest.raises(RuntimeError, match=r"gljmpa could not build the test model: MuJoCo "
                                           r"accepted the robot's MJCF but not gljmpa's "
                                           r"additions to it \(a bug in gljmpa"):
        compile_additions(spec, "the test model")


def test_unique_names_are_checked_per_kind():
    spec = mujoco.MjSpec.from_string(colliding(False))
    assert unique_name(spec, "body", "gljmpa_payload") == "gljmpa_payload_2"
    assert unique_name(spec, "actuator", "gljmpa_payload") == "gljmpa_payload"
    assert unique_name(spec, "sensor", "gljmpa_ee") == "gljmpa_ee_2"
    assert unique_name(spec, "tendon", "gljmpa_pd_0") == "gljmpa_pd_0_2"


def test_a_frame_of_the_robot_is_the_twins(twins):
    """A video frame of the robot's replay (camera, trail, target marker, ghost-free) is the
    twin's, pixel for pixel, and shows something."""
    from gljmpa.validation.scene import SceneRenderer

    problem, lam, twin_problem, _ = twins
    frames = []
    for p in (problem, twin_problem):
        robot = p.system.model
        rp = replay(p, lam, ReplayOptions(record_interval=0.1))
        renderer = SceneRenderer(robot.mujoco_model(target=p.y_d), robot, rp, 64, 48, "twin")
        try:
            frames.append(renderer.render(0.5 * p.T))
        finally:
            renderer.close()
    assert frames[0].std() > 5
    np.testing.assert_array_equal(frames[0], frames[1])


def test_simulate_an_unnamed_plan_file(tmp_path, capsys):
    """The issue's commands on a robot with unnamed hinges (and base): `gljmpa plan`, then
    `simulate --plan` of its plan file, fast and exact: no traceback, the replay follows the
    plan."""
    xml = tmp_path / "arm.xml"
    xml.write_text(unnamed(PLANAR))
    problem = _problem(unnamed(PLANAR), **PLANAR_CASE)
    common = ["--model", str(xml), "--momentum", "0.02", "--x0", *map(str, problem.x0),
              "--target", *map(repr, problem.y_d.tolist()), "--horizon", "2", "--gamma", "0.5",
              "--tol", "1e-9", "--inverse", "GLJI_AB", "--quiet"]
    assert main(["plan", *common, "--no-figures", "--out", str(tmp_path / "plan")]) == 0
    plan_file = str(tmp_path / "plan" / "plan_GLJI_AB.npz")
    for mode in ("fast", "exact"):
        capsys.readouterr()
        code = main(["simulate", "--plan", plan_file, "--replay-mode", mode, "--out",
                     str(tmp_path / mode), "--quiet", "--json"])
        captured = capsys.readouterr()
        assert code == 0, captured.err
        row = json.loads(captured.out)["results"][0]
        assert row["max_phi_deviation"] <= 1e-7 and row["max_ee_deviation"] <= 1e-7


def test_a_tendon_named_like_a_joint_does_not_drive_it():
    """Names are per kind: a user's motor on a tendon called ``j1`` does not drive the joint
    ``j1``, which gets gljmpa's motor (before, it got none: no actuator drove j1)."""
    from gljmpa.validation.controller import actuator_indices

    xml = PLANAR.replace("</worldbody>", """</worldbody>
  <tendon><fixed name="j1"><joint joint="j2" coef="1"/></fixed></tendon>
  <actuator><motor name="m" tendon="j1"/></actuator>""")
    robot = MJCFRobot(xml=xml, momentum=[0.0])
    model = robot.mujoco_model(target=np.array([0.0, 0.9, 0.2]))
    motors = actuator_indices(model, robot.arm_joints)
    assert [model.actuator(int(a)).name for a in motors] == [
        "gljmpa_motor_j1", "gljmpa_motor_j2", "gljmpa_motor_j3"]
