"""The Carleton SPOT chaser's file (``--model spot``) against its cited source.

The source is the code of Hovell & Ulrich, "Manipulator-based spacecraft capture and
simultaneous stabilization using deep reinforcement learning guidance" (J. Guidance, Control,
and Dynamics, 2021), repository Kirkados/JGCD_2021, ``environment_manipulator.py``: the numbers
below are typed from it. The compiled model (MuJoCo's own body_mass, body_inertia, xipos, joint
ranges, actuator ranges, contacts and distances) is checked against them, and the reduced model
gljmpa derives from the MJCF against a planar chain written out here from the source's
formulas (its end effector and centres of mass: link i along π/2 + φ + θ1 + … + θi).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from importlib.resources import files

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

#: environment_manipulator.py, Environment.__init__, "Physical properties".
LENGTH = 0.3  # [m] side of the chaser's square
PHI = 74.3106 * np.pi / 180  # [rad] direction of the shoulder in the body frame
B0 = 0.2515  # [m] base centre of mass to the shoulder
MASS, INERTIA = 11.211, 0.202150  # chaser [kg], [kg m²]
M = (0.3450, 0.3350, 0.1110)  # links [kg]
A = (0.196822, 0.198152, 0.062097)  # joint to centre of mass [m]
B = (0.107678, 0.106348, 0.025153)  # centre of mass to the next joint [m]
I_LINK = (0.003704, 0.003506, 0.000106)  # about the centre of mass [kg m²]
ANGLE_LIMIT = np.pi / 2  # [rad] every joint
MAX_ARM_ANGULAR_VELOCITY = 30 * np.pi / 180  # [rad/s]
MAX_TORQUE = (0.02, 0.02, 0.0002)  # [N m] MAX_JOINT1n2_TORQUE, MAX_JOINT3_TORQUE

ARM = ("theta1", "theta2", "theta3")
LINKS = ("link1", "link2", "link3")
RADIUS = 0.02  # the links' capsules (the file's choice, stated in its comment)


def _rot(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _perp(v: np.ndarray) -> np.ndarray:
    """v turned by +90° (ω × v for ω along z)."""
    return np.array([-v[1], v[0]])


def chain(phi: float, theta, phi_dot: float = 0.0, theta_dot=(0.0, 0.0, 0.0)):
    """The source's planar chain, the base's centre of mass at the origin: the centres of mass
    (base, links 1-3), their velocities with the base's centre of mass held still, the bodies'
    angular velocities and the end effector (world frame)."""
    shoulder = _rot(phi) @ (B0 * np.array([math.cos(PHI), math.sin(PHI)]))
    com, vel = [np.zeros(2)], [np.zeros(2)]
    omega = [phi_dot]
    joint, joint_vel = shoulder, phi_dot * _perp(shoulder)
    alpha, alpha_dot = math.pi / 2 + phi, phi_dot
    for i in range(3):
        alpha += theta[i]
        alpha_dot += theta_dot[i]
        d = np.array([math.cos(alpha), math.sin(alpha)])  # link i's direction
        com.append(joint + A[i] * d)
        vel.append(joint_vel + A[i] * alpha_dot * _perp(d))
        omega.append(alpha_dot)
        joint = joint + (A[i] + B[i]) * d
        joint_vel = joint_vel + (A[i] + B[i]) * alpha_dot * _perp(d)
    return np.array(com), np.array(vel), np.array(omega), joint


def momentum(x: np.ndarray, x_dot: np.ndarray) -> float:
    """Angular momentum about the system's centre of mass, Σ m (ρ × ρ') + Σ I ω, ρ = c_b − c:
    the base's translation drops out (whatever it is, it moves every c_b and c alike)."""
    com, vel, omega, _ = chain(x[0], x[1:], x_dot[0], x_dot[1:])
    mass = np.array([MASS, *M])
    rho = com - mass @ com / mass.sum()
    rho_dot = vel - mass @ vel / mass.sum()
    cross = rho[:, 0] * rho_dot[:, 1] - rho[:, 1] * rho_dot[:, 0]
    return float(mass @ cross + np.array([INERTIA, *I_LINK]) @ omega)


def end_effector_in_base(theta) -> np.ndarray:
    """The source's update_end_effector_location_body_frame (φ = 0: the base frame)."""
    return chain(0.0, theta)[3]


@pytest.fixture(scope="module")
def spot() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(files("gljmpa.models") / "spot_robot.xml"))


@pytest.fixture(scope="module")
def example() -> dict:
    return tomllib.loads((files("gljmpa.models") / "spot_robot.example.toml").read_text())


def _id(model, kind, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    assert i >= 0, name
    return i


def _qpos(model, x: np.ndarray, base_xy=(0.0, 0.0)) -> np.ndarray:
    q = np.zeros(model.nq)
    for name, value in zip(("base_x", "base_y", "phi", *ARM), (*base_xy, *x)):
        q[model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    return q


def test_mass_properties_are_the_sources(spot):
    """MuJoCo's compiled masses and inertias about z are the file's numbers, as printed."""
    base = _id(spot, mujoco.mjtObj.mjOBJ_BODY, "base")
    assert spot.body_mass[base] == MASS and spot.body_inertia[base][2] == INERTIA
    for name, mass, inertia in zip(LINKS, M, I_LINK):
        b = _id(spot, mujoco.mjtObj.mjOBJ_BODY, name)
        assert spot.body_mass[b] == mass and spot.body_inertia[b][2] == inertia
    np.testing.assert_array_equal(spot.body_ipos[base], 0.0)  # the base's origin: its CoM


@pytest.mark.parametrize("seed", range(3))
def test_centres_of_mass_and_end_effector_are_the_sources_chain(spot, seed):
    """MuJoCo's xipos (every body's centre of mass) and the end-effector site at a random
    configuration and base position equal the source's chain (joint i + a_i along link i,
    the shoulder at B0 ∠ PHI, link i along π/2 + φ + Σθ) to round-off."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-np.pi, np.pi, 4)
    base_xy = rng.uniform(-1, 1, 2)
    data = mujoco.MjData(spot)
    data.qpos[:] = _qpos(spot, x, base_xy)
    mujoco.mj_kinematics(spot, data)
    com, _, _, ee = chain(x[0], x[1:])
    for name, expected in zip(("base", *LINKS), com):
        b = _id(spot, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(data.xipos[b][:2] - base_xy, expected, rtol=0, atol=1e-14)
        assert data.xipos[b][2] == 0.0
    site = _id(spot, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
    np.testing.assert_allclose(data.site_xpos[site][:2] - base_xy, ee, rtol=0, atol=1e-14)


def test_joint_limits_and_torque_limits_are_the_sources(spot):
    for joint in ARM:
        j = _id(spot, mujoco.mjtObj.mjOBJ_JOINT, joint)
        assert spot.jnt_limited[j]
        np.testing.assert_array_equal(spot.jnt_range[j], [-ANGLE_LIMIT, ANGLE_LIMIT])
    for name in ("base_x", "base_y", "phi"):
        assert not spot.jnt_limited[_id(spot, mujoco.mjtObj.mjOBJ_JOINT, name)]
    assert spot.nu == 3
    for a, (joint, limit) in enumerate(zip(ARM, MAX_TORQUE)):
        assert spot.actuator_trnid[a][0] == _id(spot, mujoco.mjtObj.mjOBJ_JOINT, joint)
        assert spot.actuator_gear[a][0] == 1.0
        assert spot.actuator_forcelimited[a] and spot.actuator_ctrllimited[a]
        np.testing.assert_array_equal(spot.actuator_forcerange[a], [-limit, limit])
        np.testing.assert_array_equal(spot.actuator_ctrlrange[a], [-limit, limit])


def test_the_example_limits_table(example):
    assert example["limits"]["rate"] == MAX_ARM_ANGULAR_VELOCITY
    assert example["limits"]["clearance"] > 0


def _distances(model, x: np.ndarray) -> dict:
    """mj_geomDistance of every pair of the robot's geoms MuJoCo's default filter would test
    (different bodies, not parent and child)."""
    data = mujoco.MjData(model)
    data.qpos[:] = _qpos(model, x)
    mujoco.mj_kinematics(model, data)
    out = {}
    for g1, g2 in itertools.combinations(range(model.ngeom), 2):
        b1, b2 = model.geom_bodyid[g1], model.geom_bodyid[g2]
        if 0 in (b1, b2) or b1 == b2 or model.body_parentid[b1] == b2 \
                or model.body_parentid[b2] == b1:
            continue
        key = (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g1),
               mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g2))
        out[key] = mujoco.mj_geomDistance(model, data, g1, g2, 10.0, None)
    return out


def test_contacts_are_on_and_the_example_starts_clear(spot, example):
    """Contacts enabled, every robot geom colliding; the table drawn only. At the example's x0
    the closest pair is link 1 and link 3, their capsules' ends at joints 2 and 3: the length
    of link 2 less two radii apart; every pair keeps the example's clearance."""
    assert not spot.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    for g in range(spot.ngeom):
        robot = spot.geom_bodyid[g] != 0
        assert (spot.geom_contype[g], spot.geom_conaffinity[g]) == ((1, 1) if robot else (0, 0))
    distances = _distances(spot, np.asarray(example["x0"]))
    assert set(distances) == {("base", "link2"), ("base", "link3"), ("link1", "link3")}
    closest = min(distances, key=distances.get)
    assert closest == ("link1", "link3")
    assert distances[closest] == pytest.approx(A[1] + B[1] - 2 * RADIUS, abs=1e-9)
    assert min(distances.values()) > example["limits"]["clearance"]


def test_inside_the_limits_link_3_can_reach_the_base(spot):
    """The joint limits alone do not keep the arm off the chaser (why the example asks for a
    clearance): folded at +π/2 thrice, link 3 reaches into the base's −x side, and MuJoCo's
    collision finds that contact and no other."""
    x = np.array([0.0, ANGLE_LIMIT, ANGLE_LIMIT, ANGLE_LIMIT])
    data = mujoco.MjData(spot)
    data.qpos[:] = _qpos(spot, x)
    mujoco.mj_forward(spot, data)
    pairs = {tuple(sorted((spot.geom_bodyid[c.geom1], spot.geom_bodyid[c.geom2])))
             for c in data.contact[:data.ncon]}
    base, link3 = (_id(spot, mujoco.mjtObj.mjOBJ_BODY, n) for n in ("base", "link3"))
    assert pairs == {(base, link3)}
    # link 1 along −x, link 2 along −y (link 3 at y = B0 sin PHI − L2, inside the square), link
    # 3 along +x: its far cap at x = B0 cos PHI − L1 + L3 + r, that far past the −x side
    depth = LENGTH / 2 + (B0 * math.cos(PHI) - (A[0] + B[0]) + (A[2] + B[2]) + RADIUS)
    assert abs(B0 * math.sin(PHI) - (A[1] + B[1])) < LENGTH / 2
    assert _distances(spot, x)[("base", "link3")] == pytest.approx(-depth, abs=1e-9)


def test_the_example_target_is_reachable_inside_the_joint_limits(example):
    """A configuration with every joint inside ±π/2 puts the source's end effector on the
    example's target (bounded least squares on the chain above), and x0 is inside too."""
    assert np.all(np.abs(example["x0"][1:]) < ANGLE_LIMIT)
    target = np.asarray(example["target"][1:])
    fit = least_squares(lambda th: end_effector_in_base(th) - target, np.zeros(3),
                        bounds=(-ANGLE_LIMIT, ANGLE_LIMIT), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.linalg.norm(end_effector_in_base(fit.x) - target) < 1e-12
    assert np.all(np.abs(fit.x) < ANGLE_LIMIT - 0.1)


def test_the_reduced_model_conserves_the_sources_angular_momentum():
    """ẋ = f(x) + g(x) u of the model gljmpa derives from the MJCF, at random states and joint
    rates with a momentum a3 ≠ 0: the hand-written chain's angular momentum about the centre
    of mass of (x, ẋ) is a3, and k(x) is (φ, the source's end effector in the base frame).
    Tolerance: the sum's terms (≤ 0.2 kg m²/s here) round off at ~1e-16 each, 1e-12 of a3 is
    4e-14; a wrong digit in a mass, length or inertia moves L by far more."""
    from gljmpa.models.mjcf_example import model_path
    from gljmpa.models.mjcf_robot import MJCFRobot

    a3 = 0.037
    system = MJCFRobot.from_file(model_path("spot"), ee_site="end_effector",
                                 momentum=[a3]).system
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = rng.uniform(-np.pi, np.pi, 4)
        u = rng.uniform(-0.5, 0.5, 3)
        x_dot = system.f(x) + system.g(x) @ u
        assert momentum(x, x_dot) == pytest.approx(a3, rel=1e-12)
        np.testing.assert_allclose(system.k(x), [x[0], *end_effector_in_base(x[1:])],
                                   rtol=0, atol=1e-14)


def test_gljmpa_plan_model_spot_converges_and_leaves_the_limits(tmp_path, capsys):
    """`gljmpa plan --model spot --constraints none` (GLJI_AB and JP): both converge
    (‖e‖ ≤ 1e-6), and the unconstrained plans leave the joint limits on their way, as the
    example's comment says (measured: θ1 up to 1.99 and 2.04 rad; asserted with 0.2 rad to
    spare), while ending inside them. With the default `--constraints auto` both converge
    with every joint inside ±π/2 on the plan's own samples (the trajectory of its file)."""
    from gljmpa.app.cli import main

    for mode in ("none", "auto"):
        out = tmp_path / mode
        code = main(["plan", "--model", "spot", "--inverse", "GLJI_AB,JP", "--out", str(out),
                     "--quiet", "--json", "--constraints", mode])
        assert code == 0
        data = json.loads(capsys.readouterr().out)
        assert [r["status"] for r in data["results"]] == ["converged", "converged"]
        for row in data["results"]:
            assert row["error"] <= 1e-6
            with np.load(out / f"plan_{row['inverse']}.npz", allow_pickle=False) as plan:
                theta = plan["x"][:, 1:]
            if mode == "none":
                assert np.abs(theta[:, 0]).max() > ANGLE_LIMIT + 0.2
                assert np.all(np.abs(theta[-1]) < ANGLE_LIMIT)
            else:
                assert np.all(np.abs(theta) <= ANGLE_LIMIT)
                assert row["constraints"]["admissible"]
