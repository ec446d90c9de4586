"""The end effector's reach derived from the MJCF (gljmpa.models.reach), against the SRC's
closed form [|l1 − l2|, l1 + l2] and, on random robots, against MuJoCo's own kinematics: no
configuration leaves the annulus, and optimising the distance over the joint angles reaches both
of its radii (planar chains: the annulus is exact)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize
from test_floating_model import random_robot

from gljmpa.models.mjcf_robot import MJCFRobot
from gljmpa.models.mjcf_tree import tree_from_model
from gljmpa.models.reach import reach
from gljmpa.models.src_mjcf import src_mjcf
from gljmpa.models.src_params import SRCParameters


def test_the_src_reach_is_the_closed_form():
    params = SRCParameters()
    robot = MJCFRobot(xml=src_mjcf(params, target=np.array([0.6, 0.0])),
                      ee_site="end_effector", momentum=0.02)
    inner, outer = abs(params.l1 - params.l2), params.l1 + params.l2
    assert robot.reach.inner == pytest.approx(inner, abs=1e-12)
    assert robot.reach.outer == pytest.approx(outer, abs=1e-12)
    assert robot.reach.joint == "theta1" and robot.reach.exact
    robot.system.target_check(np.array([0.0, 0.0, outer - 1e-6]))
    with pytest.raises(ValueError, match="outside the arm's reach"):
        robot.system.target_check(np.array([0.0, 0.0, outer + 1e-3]))
    with pytest.raises(ValueError, match="outside the arm's reach"):
        robot.system.target_check(np.array([0.0, inner / 2, 0.0]))


def _ee_in_base(model, data, tree, angles):
    """The site in the base frame by MuJoCo, the arm's hinges at ``angles``."""
    data.qpos[:] = model.qpos0
    for name, angle in zip(tree.arm_joints, angles, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = angle
    mujoco.mj_kinematics(model, data)
    base = model.body(tree.base_body).id
    site = data.site(tree.ee_site).xpos
    return data.xmat[base].reshape(3, 3).T @ (site - data.xpos[base])


@pytest.mark.parametrize("seed,kind,links", [(1, "planar", 2), (2, "planar", 3),
                                             (3, "planar", 5), (4, "spatial", 4)])
def test_the_reach_against_mujoco(seed, kind, links):
    model = random_robot(seed, kind, links)
    tree = tree_from_model(model, "ee")
    found = reach(tree)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    planar = kind == "planar"

    def radius(angles):
        e = _ee_in_base(model, data, tree, angles)
        return float(np.linalg.norm((e[:2] if planar else e) - found.centre))

    samples = [radius(rng.uniform(-np.pi, np.pi, tree.n_arm)) for _ in range(300)]
    assert found.inner - 1e-9 <= min(samples) and max(samples) <= found.outer + 1e-9
    starts = rng.uniform(-np.pi, np.pi, (20, tree.n_arm))
    far = max(-minimize(lambda a: -radius(a), s, method="Nelder-Mead",
                        options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000}).fun
              for s in starts)
    if planar:  # the annulus is exact: both radii are reached
        assert far == pytest.approx(found.outer, abs=1e-6)
        near = min(minimize(radius, s, method="Nelder-Mead",
                            options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000}).fun
                   for s in starts)
        assert near == pytest.approx(found.inner, abs=1e-6)
    else:  # an outer bound
        assert far <= found.outer + 1e-9


def test_a_site_on_the_base_is_refused():
    xml = """<mujoco><option gravity="0 0 0"/><worldbody><body name="base">
      <joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" axis="0 1 0"/>
      <joint name="phi" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="10" diaginertia="1 1 1"/><site name="on_base" pos="0.1 0 0"/>
      <body name="l1" pos="0.5 0 0"><joint name="q1" type="hinge" axis="0 0 1"/>
        <inertial pos="0.2 0 0" mass="1" diaginertia="0.1 0.1 0.1"/></body>
    </body></worldbody></mujoco>"""
    with pytest.raises(ValueError, match="is on the base 'base': no joint moves it"):
        MJCFRobot(xml=xml, ee_site="on_base")
