"""A robot from its MJCF as a RobotModel: the SRC through the generic path plans as the
hand-derived model (17) does; the robot round-trips through its description; the replay MJCF
gets motors and the target marker; robots the reduced model does not handle are refused with a
line naming the problem."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from gljmpa.models import paper_values as pv
from gljmpa.models.mjcf_robot import MJCFRobot
from gljmpa.models.robot import model_from_dict
from gljmpa.models.src_mjcf import src_mjcf
from gljmpa.models.src_model import SRCModel
from gljmpa.models.src_params import SRCParameters
from gljmpa.planner import PlanOptions, plan

PARAMS = SRCParameters(I1=1e-9, I2=1e-9)  # the link inertias the MJCF gives MuJoCo


@pytest.fixture(scope="module")
def src_mjcf_robot():
    return MJCFRobot(xml=src_mjcf(PARAMS), ee_site="end_effector", momentum=0.02, name="SRC")


def test_the_src_through_the_generic_path_plans_as_model_17(src_mjcf_robot):
    generic = src_mjcf_robot.problem(x0=pv.X0, y_d=pv.Y_D, T=pv.T)
    hand = SRCModel(PARAMS, 0.02).problem(x0=pv.X0, y_d=pv.Y_D, T=pv.T)
    options = PlanOptions(max_iter=6)
    a, b = plan(generic, "GLJI_AB", options), plan(hand, "GLJI_AB", options)
    assert a.iterations == b.iterations == 6 and a.steps == b.steps and a.sweeps == b.sweeps
    np.testing.assert_allclose(a.history.error_norm, b.history.error_norm, rtol=1e-11)
    np.testing.assert_allclose(a.lam, b.lam, rtol=0, atol=1e-11 * np.max(np.abs(b.lam)))


def test_the_description_round_trips(src_mjcf_robot):
    again = model_from_dict(src_mjcf_robot.to_dict())
    assert isinstance(again, MJCFRobot)
    x = np.array([0.3, -0.5, 1.1])
    np.testing.assert_array_equal(again.system.f(x), src_mjcf_robot.system.f(x))
    assert again.arm_joints == ("theta1", "theta2") and again.base_body == "base"
    assert again.state_joints == ("phi", "theta1", "theta2")


def test_the_replay_mjcf_has_motors_and_the_target(src_mjcf_robot):
    bare = mujoco.MjSpec.from_string(src_mjcf(PARAMS))
    for actuator in list(bare.actuators):
        bare.delete(actuator)
    robot = MJCFRobot(xml=bare.to_xml(), ee_site="end_effector", momentum=0.02)
    model = mujoco.MjModel.from_xml_string(
        robot.mjcf(target=np.array([0.0, 0.6, 0.1]), timestep=0.002, integrator="Euler"))
    assert model.nu == 2 and model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    np.testing.assert_allclose(model.site("target").pos[:2], [0.6, 0.1])


BASE = """<mujoco><option gravity="{gravity}"/><worldbody>
  <body name="base">{base}<inertial pos="0 0 0" mass="10" diaginertia="1 1 1"/>
    <body name="l1" pos="0.5 0 0">{joint}<inertial pos="0.2 0 0" mass="{mass}"
      diaginertia="{inertia}"/><site name="ee" pos="0.4 0 0"/></body>
  </body>{extra}</worldbody></mujoco>"""
PLANAR = ('<joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" '
          'axis="0 1 0"/><joint name="phi" type="hinge" axis="0 0 1"/>')
HINGE = '<joint name="q1" type="hinge" axis="0 0 1"/>'


def _xml(**changes):
    parts = dict(gravity="0 0 0", base=PLANAR, joint=HINGE, mass="1", inertia="0.1 0.1 0.1",
                 extra="")
    parts.update(changes)
    return BASE.format(**parts)


def test_a_good_small_robot_is_accepted():
    robot = MJCFRobot(xml=_xml(), momentum=[0.01])
    assert robot.system.n == 2 and robot.system.m == 1 and robot.system.r == 3


@pytest.mark.parametrize("changes,momentum,message", [
    ({"gravity": "0 0 -9.81"}, 0.0, "has gravity"),
    ({"base": ""}, 0.0, "exactly one floating base"),
    ({"extra": '<body name="other"><freejoint/><inertial pos="0 0 0" mass="1" '
               'diaginertia="1 1 1"/></body>'}, 0.0, "exactly one floating base"),
    ({"joint": '<joint name="q1" type="slide" axis="1 0 0"/>'}, 0.0, "hinge joints only"),
    ({"joint": '<joint name="q1" type="ball"/>'}, 0.0, "hinge joints only"),
    ({"joint": '<joint name="q1" type="hinge" axis="1 0 0"/>'}, 0.0, "not planar"),
    ({"mass": "0"}, 0.0, "MuJoCo rejected the MJCF.*mass and inertia"),
    ({"inertia": "0.1 0.1 0.5"}, 0.0, "MuJoCo rejected the MJCF.*inertia must satisfy"),
    ({}, [0.0, 1.0], "momentum is 1 finite number"),
    ({}, float("nan"), "momentum is 1 finite number"),
    ({"base": '<joint name="x" type="slide" axis="1 0 0"/>'}, 0.0, "a floating base is"),
])
def test_robots_the_reduced_model_does_not_handle_are_refused(changes, momentum, message):
    with pytest.raises(ValueError, match=message):
        MJCFRobot(xml=_xml(**changes), momentum=momentum)


def test_a_missing_site_is_named():
    with pytest.raises(ValueError, match="no site 'tip'.*its sites: ee"):
        MJCFRobot(xml=_xml(), ee_site="tip", momentum=0.0)


def test_malformed_and_missing_files(tmp_path):
    with pytest.raises(ValueError, match="the MJCF is not well-formed XML"):
        MJCFRobot(xml="<mujoco><worldbody><body>", momentum=0.0)
    with pytest.raises(ValueError, match="no MJCF file"):
        MJCFRobot.from_file(tmp_path / "absent.xml")
    path = tmp_path / "robot.xml"
    path.write_text(_xml())
    assert MJCFRobot.from_file(path, momentum=0.0).name == "robot"
