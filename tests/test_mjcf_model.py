"""The MuJoCo model of the SRC robot (models/src_mjcf.py) against the mechanics of Lagrangian (14).

Independent sources:

- the geometry of Lagrangian (14), typed in here: a base of mass M and inertia I whose centre
  of mass is at (x, y), orientation φ; joint θ1 at the base's centre of mass; link 1's centre
  of mass at d1 along it; joint θ2 at l1 along link 1; link 2's centre of mass at d2 and the
  end effector at l2 along link 2; link inertias I1, I2 about the links' centres of mass
  (docs/conventions.md §4). The Jacobians of these positions are taken by complex-step
  differentiation (exact to round-off), so the planar mass matrix Σ m_i J_iᵀ J_i +
  Σ I_i j_ωᵀ j_ω and the momenta come from the positions alone, not from the code under test;
- the paper's F, G, H of (16) (typed in) and the barycentric constants of (15);
- the law L_O = L_c + (c − O) × p relating angular momenta about different points.

MuJoCo's point-mass links carry ``TINY_INERTIA``; comparisons with the paper's I1 = I2 = 0 use
a tolerance of a few TINY_INERTIA, comparisons with the same inertias are tight.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import gljmpa.models as models  # noqa: E402
from gljmpa.models import src_mjcf as mjcf  # noqa: E402
from gljmpa.models.src_mjcf import JOINTS, TINY_INERTIA, src_mjcf  # noqa: E402
from gljmpa.validation.momentum import momenta  # noqa: E402

PAPER = models.SRCParameters()


def load_model(params=None, *, timestep=0.001, integrator="RK4", target=(0.6, 0.0)):
    """The compiled MuJoCo model of the SRC robot with ``params``, the marker at ``target``."""
    robot = models.SRCModel(params or models.SRCParameters())
    return robot.mujoco_model(target=(0.0, *target), timestep=timestep, integrator=integrator)

# -- the point-mass model of Lagrangian (14), typed in -----------------------------------------

#: Absolute rotation rates of (base, link 1, link 2) as rows acting on q' = (x', y', φ', θ1', θ2').
ROTATION_RATES = np.array([[0, 0, 1, 0, 0], [0, 0, 1, 1, 0], [0, 0, 1, 1, 1]], dtype=float)


def _e(a):
    return np.array([np.cos(a), np.sin(a)])


def points(p: models.SRCParameters, q) -> dict[str, np.ndarray]:
    """World (x, y) of the bodies' centres of mass, the joint axes and the end effector.

    Works for complex q (complex-step differentiation).
    """
    x, y, phi, t1, t2 = q
    a1, a12 = phi + t1, phi + t1 + t2
    r0 = np.array([x, y])
    elbow = r0 + p.l1 * _e(a1)
    return {"base": r0, "link1": r0 + p.d1 * _e(a1), "link2": elbow + p.d2 * _e(a12),
            "theta1": r0, "theta2": elbow, "end_effector": elbow + p.l2 * _e(a12)}


BODIES = ("base", "link1", "link2")


def com_positions(p, q) -> np.ndarray:
    """(3, 2): centres of mass of base, link 1, link 2."""
    pts = points(p, q)
    return np.array([pts[b] for b in BODIES])


def com_jacobians(p, q) -> np.ndarray:
    """(3, 2, 5): ∂r_i/∂q by complex step, h = 1e-30."""
    q = np.asarray(q, dtype=float)
    h = 1e-30
    J = np.empty((3, 2, 5))
    for j in range(5):
        dq = q.astype(complex)
        dq[j] += 1j * h
        J[:, :, j] = com_positions(p, dq).imag / h
    return J


def masses(p) -> np.ndarray:
    return np.array([p.M, p.m1, p.m2])


def inertias(p, mujoco_like: bool = False) -> np.ndarray:
    """Rotational inertias about z of (base, link 1, link 2); zeros → TINY_INERTIA if asked."""
    I1, I2 = p.I1, p.I2
    if mujoco_like:
        I1, I2 = I1 or TINY_INERTIA, I2 or TINY_INERTIA
    return np.array([p.I, I1, I2])


def mass_matrix(p, q, mujoco_like: bool = False) -> np.ndarray:
    """(5, 5): Σ m_i J_iᵀ J_i + Σ I_i j_ωᵀ j_ω of the planar robot."""
    J = com_jacobians(p, q)
    Mq = sum(m * Ji.T @ Ji for m, Ji in zip(masses(p), J, strict=True))
    Mq = Mq + sum(I * np.outer(j, j)
                  for I, j in zip(inertias(p, mujoco_like), ROTATION_RATES, strict=True))
    return Mq


def cross2(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def point_mass_momenta(p, q, qdot, mujoco_like: bool = False, about=None):
    """Linear momentum Σ m v (2,), centre of mass c (2,), and the angular momentum about
    ``about`` (default: about c): Σ m (r − O) × v + Σ I ω."""
    r = com_positions(p, q)
    v = com_jacobians(p, q) @ np.asarray(qdot, dtype=float)
    m = masses(p)
    lin = (m[:, None] * v).sum(axis=0)
    c = (m[:, None] * r).sum(axis=0) / m.sum()
    O = c if about is None else np.asarray(about, dtype=float)
    L = sum(mi * cross2(ri - O, vi) for mi, ri, vi in zip(m, r, v, strict=True))
    L += float(inertias(p, mujoco_like) @ (ROTATION_RATES @ qdot))
    return lin, c, L


def barycentric(p, mujoco_like: bool = False):
    """A, B, C, D of (15), with I1 → B and I2 → C (docs/conventions.md §4)."""
    mt = p.M + p.m1 + p.m2
    _, I1, I2 = inertias(p, mujoco_like)
    B = (p.m1 * p.m2 * (p.l1 - p.d1) ** 2 + p.M * (p.m1 * p.d1**2 + p.m2 * p.l1**2)) / mt + I1
    C = (p.M + p.m1) * p.m2 * p.d2**2 / mt + I2
    D = (p.m1 * p.m2 * (p.l1 - p.d1) * p.d2 + p.M * p.m2 * p.l1 * p.d2) / mt
    return mt, B, C, D


def fgh(p, theta2, mujoco_like: bool = False):
    """F, G, H of (16)."""
    _, B, C, D = barycentric(p, mujoco_like)
    c2 = math.cos(theta2)
    return p.I + B + C + 2 * D * c2, B + C + 2 * D * c2, C + D * c2


def random_parameters(rng, link_inertias: bool = True) -> models.SRCParameters:
    """Random physical parameters, as Python floats (NumPy scalars: see the last test)."""
    l1, l2 = (float(v) for v in rng.uniform(0.2, 1.5, size=2))
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    return models.SRCParameters(
        m1=u(0.3, 20), m2=u(0.3, 20), l1=l1, l2=l2, d1=u(0, l1), d2=u(0, l2), M=u(1, 50),
        I=u(0.02, 3), I1=u(0.01, 0.5) if link_inertias else 0.0,
        I2=u(0.01, 0.5) if link_inertias else 0.0)


def random_configuration(rng) -> np.ndarray:
    return np.concatenate([rng.uniform(-2, 2, size=2), rng.uniform(-math.pi, math.pi, size=3)])


# -- MuJoCo access by name -----------------------------------------------------------------------


def set_state(model, data, q, qdot=None) -> None:
    """Put q = (x, y, φ, θ1, θ2) (and q') into MuJoCo by joint name, then mj_forward."""
    for name, value in zip(JOINTS, q, strict=True):
        data.qpos[model.joint(name).qposadr[0]] = value
    if qdot is not None:
        for name, value in zip(JOINTS, qdot, strict=True):
            data.qvel[model.joint(name).dofadr[0]] = value
    mujoco.mj_forward(model, data)


def dofs(model) -> np.ndarray:
    return np.array([int(model.joint(name).dofadr[0]) for name in JOINTS])


@pytest.fixture(scope="module")
def paper_model():
    return load_model()


# -- structure -----------------------------------------------------------------------------------


def test_joints_by_name(paper_model):
    m = paper_model
    assert m.njnt == 5 and m.nq == 5 and m.nv == 5
    assert {m.joint(i).name for i in range(m.njnt)} == set(JOINTS)
    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    expected = {"base_x": (slide, (1, 0, 0), "base"), "base_y": (slide, (0, 1, 0), "base"),
                "phi": (hinge, (0, 0, 1), "base"), "theta1": (hinge, (0, 0, 1), "link1"),
                "theta2": (hinge, (0, 0, 1), "link2")}
    for name, (kind, axis, body) in expected.items():
        j = m.joint(name)
        assert j.type[0] == kind, name
        np.testing.assert_array_equal(j.axis, axis)
        assert m.body(int(j.bodyid[0])).name == body, name
        assert j.limited[0] == 0, name
        assert j.stiffness[0] == 0, name
    # the kinematic chain world → base → link1 → link2
    assert m.body("base").parentid[0] == 0
    assert m.body("link1").parentid[0] == m.body("base").id
    assert m.body("link2").parentid[0] == m.body("link1").id
    assert m.nbody == 4


@pytest.mark.parametrize("case", ["paper", "random"])
def test_local_frames_match_the_parameters(case, rng):
    p = PAPER if case == "paper" else random_parameters(rng)
    m = load_model(p)
    base, link1, link2 = (m.body(n) for n in BODIES)
    # base joints at the base's centre of mass, which is the base body's origin
    np.testing.assert_array_equal(base.ipos, 0.0)
    for name in ("base_x", "base_y", "phi"):
        np.testing.assert_array_equal(m.joint(name).pos, 0.0)
    # θ1 at the base centre (an out-of-plane offset is immaterial), θ2 at l1 along link 1
    np.testing.assert_array_equal(link1.pos[:2], 0.0)
    np.testing.assert_array_equal(m.joint("theta1").pos, 0.0)
    np.testing.assert_allclose(link2.pos, [p.l1, 0, 0], rtol=0, atol=0)
    np.testing.assert_array_equal(m.joint("theta2").pos, 0.0)
    # centres of mass at d1, d2 along the links; end effector at l2 along link 2
    np.testing.assert_allclose(link1.ipos, [p.d1, 0, 0], rtol=0, atol=0)
    np.testing.assert_allclose(link2.ipos, [p.d2, 0, 0], rtol=0, atol=0)
    ee = m.site("end_effector")
    assert ee.bodyid[0] == link2.id
    np.testing.assert_allclose(ee.pos, [p.l2, 0, 0], rtol=0, atol=0)
    for body in (base, link1, link2):
        np.testing.assert_array_equal(body.iquat, [1, 0, 0, 0])


@pytest.mark.parametrize("case", ["paper", "random"])
def test_world_positions_at_random_configurations(case, rng):
    """Centres of mass, joint anchors, joint axes and end effector where (14) puts them."""
    p = PAPER if case == "paper" else random_parameters(rng)
    m = load_model(p)
    d = mujoco.MjData(m)
    for _ in range(20):
        q = random_configuration(rng)
        set_state(m, d, q)
        want = points(p, q)
        for body in BODIES:
            np.testing.assert_allclose(d.xipos[m.body(body).id][:2], want[body], atol=1e-12)
        for joint in ("theta1", "theta2"):
            np.testing.assert_allclose(d.xanchor[m.joint(joint).id][:2], want[joint],
                                       atol=1e-12)
        np.testing.assert_allclose(d.xanchor[m.joint("phi").id][:2], want["base"], atol=1e-12)
        np.testing.assert_allclose(d.site("end_effector").xpos[:2], want["end_effector"],
                                   atol=1e-12)
        # x, y are inertial coordinates (Lagrangian (14)): the slides do not turn with φ
        np.testing.assert_allclose(d.xaxis[m.joint("base_x").id], [1, 0, 0], atol=1e-15)
        np.testing.assert_allclose(d.xaxis[m.joint("base_y").id], [0, 1, 0], atol=1e-15)
        for joint in ("phi", "theta1", "theta2"):
            np.testing.assert_allclose(d.xaxis[m.joint(joint).id], [0, 0, 1], atol=1e-15)
        # the robot stays in its plane: every centre of mass at a fixed height
        z = d.xipos[1:, 2].copy()
        set_state(m, d, np.zeros(5))
        np.testing.assert_allclose(d.xipos[1:, 2], z, atol=1e-15)


@pytest.mark.parametrize("I1, I2", [(0.0, 0.0), (0.05, 0.0), (0.0, 0.02), (0.07, 0.03)])
def test_masses_and_inertias(I1, I2):
    p = models.SRCParameters(I1=I1, I2=I2)
    m = load_model(p)
    for body, mass, inertia in (("base", p.M, p.I), ("link1", p.m1, I1 or TINY_INERTIA),
                                ("link2", p.m2, I2 or TINY_INERTIA)):
        b = m.body(body)
        assert b.mass[0] == mass, body
        assert b.inertia[2] == inertia, body  # about z, the only axis that turns
    assert m.body_subtreemass[0] == pytest.approx(p.M + p.m1 + p.m2, rel=1e-15)
    assert TINY_INERTIA <= 1e-9  # docs/conventions.md §4


def test_no_gravity_contacts_or_joint_losses(paper_model):
    m = paper_model
    np.testing.assert_array_equal(m.opt.gravity, 0.0)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_array_equal(m.geom_contype, 0)
    np.testing.assert_array_equal(m.geom_conaffinity, 0)
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.dof_damping, 0.0)
    np.testing.assert_array_equal(m.dof_frictionloss, 0.0)
    np.testing.assert_array_equal(m.jnt_stiffness, 0.0)
    assert m.opt.density == 0 and m.opt.viscosity == 0
    np.testing.assert_array_equal(m.opt.wind, 0.0)
    assert m.neq == 0 and m.ntendon == 0
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == 0.001


def test_nothing_but_the_arm_moves_a_resting_robot(paper_model):
    """No external or passive force at all: at rest, with zero torque, q'' = 0 everywhere."""
    m = paper_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(5):
        set_state(m, d, random_configuration(rng), np.zeros(5))
        np.testing.assert_array_equal(d.qfrc_bias, 0.0)
        np.testing.assert_array_equal(d.qfrc_passive, 0.0)
        np.testing.assert_array_equal(d.qacc, 0.0)


@pytest.mark.parametrize("integrator, enum", [
    ("RK4", mujoco.mjtIntegrator.mjINT_RK4), ("Euler", mujoco.mjtIntegrator.mjINT_EULER),
    ("implicit", mujoco.mjtIntegrator.mjINT_IMPLICIT),
    ("implicitfast", mujoco.mjtIntegrator.mjINT_IMPLICITFAST)])
def test_integrator_and_timestep_options(integrator, enum):
    assert integrator in mjcf.INTEGRATORS
    m = load_model(timestep=0.0025, integrator=integrator)
    assert m.opt.integrator == enum
    assert m.opt.timestep == 0.0025


def test_actuators_only_on_the_arm_joints(paper_model):
    m = paper_model
    assert m.nu == 2
    for name, joint in (("tau1", "theta1"), ("tau2", "theta2")):
        a = m.actuator(name)
        assert a.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        assert a.trnid[0] == m.joint(joint).id
        np.testing.assert_array_equal(a.gear, [1, 0, 0, 0, 0, 0])
        assert a.ctrllimited[0] == 0 and a.forcelimited[0] == 0  # computed torque unclipped
    # torques act on the arm joints exactly, and on the base not at all
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("tau1").id], d.ctrl[m.actuator("tau2").id] = 0.7, -1.3
    set_state(m, d, np.array([0.1, -0.2, 0.3, 0.4, 0.5]))
    f = d.qfrc_actuator[dofs(m)]
    np.testing.assert_array_equal(f, [0, 0, 0, 0.7, -1.3])


def test_visual_and_sites(paper_model):
    m = paper_model
    assert m.vis.global_.offwidth >= 1280 and m.vis.global_.offheight >= 720
    m.site("target")
    m.site("end_effector")
    m.camera("top")


# -- dynamics: mass matrix and momenta against the point-mass model ----------------------------


def mujoco_mass_matrix(m, d, q) -> np.ndarray:
    set_state(m, d, q)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    idx = dofs(m)
    return full[np.ix_(idx, idx)]


def test_mass_matrix_paper_parameters(paper_model, rng):
    m, d = paper_model, mujoco.MjData(paper_model)
    for _ in range(30):
        q = random_configuration(rng)
        got = mujoco_mass_matrix(m, d, q)
        # the paper's point-mass links, I1 = I2 = 0: MuJoCo differs by TINY_INERTIA per link
        np.testing.assert_allclose(got, mass_matrix(PAPER, q), rtol=0, atol=3 * TINY_INERTIA)
        # with the same tiny inertias, to round-off
        np.testing.assert_allclose(got, mass_matrix(PAPER, q, mujoco_like=True), rtol=0,
                                   atol=1e-13)


def test_mass_matrix_random_parameters_with_link_inertias(rng):
    for _ in range(8):
        p = random_parameters(rng)
        m = load_model(p)
        d = mujoco.MjData(m)
        for _ in range(10):
            q = random_configuration(rng)
            want = mass_matrix(p, q)
            np.testing.assert_allclose(mujoco_mass_matrix(m, d, q), want, rtol=0,
                                       atol=1e-13 * np.abs(want).max())
            # MuJoCo's kinetic energy ½ q'ᵀ M q' is (15) (typo fixed, docs/conventions.md §9)
            qdot = rng.normal(size=5)
            _, _, phid, t1d, t2d = qdot
            w1, w12 = phid + t1d, phid + t1d + t2d
            lin, _, _ = point_mass_momenta(p, q, qdot)
            A, B, C, D = barycentric(p)
            vbar = lin / A
            energy15 = (0.5 * A * vbar @ vbar + 0.5 * p.I * phid**2 + 0.5 * B * w1**2
                        + 0.5 * C * w12**2 + D * math.cos(q[4]) * w1 * w12)
            assert 0.5 * qdot @ mujoco_mass_matrix(m, d, q) @ qdot == pytest.approx(
                energy15, rel=1e-12)


def mujoco_momenta(m, d, q, qdot):
    for name, value in zip(JOINTS, q, strict=True):
        d.qpos[m.joint(name).qposadr[0]] = value
    for name, value in zip(JOINTS, qdot, strict=True):
        d.qvel[m.joint(name).dofadr[0]] = value
    return momenta(m, d)


@pytest.mark.parametrize("case", ["paper", "random"])
@pytest.mark.parametrize("linear", ["zero", "nonzero"])
def test_angular_momentum_about_the_centre_of_mass_is_F_G_H(case, linear, rng):
    """momenta() against (16) and the point-mass model, with p = 0 and p ≠ 0.

    About the centre of mass, L_c = F φ' + G θ1' + H θ2' whatever the linear momentum (the
    centre of mass's own velocity carries no angular momentum about it). About another point
    O, L_O = L_c + (c − O) × p: the same only when p = 0 (docs/conventions.md §5).
    """
    params = [PAPER] if case == "paper" else [random_parameters(rng) for _ in range(4)]
    for p in params:
        m = load_model(p)
        d = mujoco.MjData(m)
        like = case == "paper"  # compare with MuJoCo's TINY_INERTIA links tightly
        for _ in range(15):
            q = random_configuration(rng)
            rates = rng.normal(size=3)
            # base velocity: zero linear momentum, or a random one
            probe = np.concatenate([[0.0, 0.0], rates])
            lin0, _, _ = point_mass_momenta(p, q, probe)
            v0 = -lin0 / masses(p).sum()
            if linear == "nonzero":
                v0 = v0 + rng.normal(size=2)
            qdot = np.concatenate([v0, rates])
            lin, c, L_c = point_mass_momenta(p, q, qdot, mujoco_like=like)
            assert (np.linalg.norm(lin) < 1e-12) == (linear == "zero")
            F, G, H = fgh(p, q[4], mujoco_like=like)
            assert L_c == pytest.approx(F * rates[0] + G * rates[1] + H * rates[2],
                                        rel=1e-12, abs=1e-13)
            got_p, got_L = mujoco_momenta(m, d, q, qdot)
            np.testing.assert_allclose(got_p, lin, rtol=0, atol=1e-12 * (1 + np.abs(lin).max()))
            assert got_L == pytest.approx(L_c, rel=1e-12, abs=1e-13)
            if case == "paper":  # against the paper's point-mass (16), I1 = I2 = 0
                F0, G0, H0 = fgh(p, q[4])
                assert got_L == pytest.approx(F0 * rates[0] + G0 * rates[1] + H0 * rates[2],
                                              abs=4 * TINY_INERTIA * np.abs(rates).sum())
                assert models.angular_momentum(q[2:], rates, p) == pytest.approx(
                    got_L, abs=4 * TINY_INERTIA * np.abs(rates).sum())
            # about another point: equal to L_c exactly when p = 0
            O = np.array([3.0, -7.0])
            _, _, L_O = point_mass_momenta(p, q, qdot, mujoco_like=like, about=O)
            assert L_O == pytest.approx(L_c + cross2(c - O, lin), rel=1e-12, abs=1e-12)
            if linear == "zero":
                assert L_O == pytest.approx(L_c, rel=1e-11, abs=1e-12)
            else:
                assert abs(L_O - L_c) > 1e-6


# -- the shipped file ------------------------------------------------------------------------------


def _shipped() -> str:
    assert mjcf.DEFAULT_XML.is_file(), (
        f"{mjcf.DEFAULT_XML} is missing; write it with "
        "Path(DEFAULT_XML).write_text(models.src_mjcf.src_mjcf())")
    return mjcf.DEFAULT_XML.read_text(encoding="utf-8")


def test_shipped_xml_is_the_builders_output():
    assert _shipped() == src_mjcf()


def test_shipped_xml_loads_standalone(paper_model):
    _shipped()
    m = mujoco.MjModel.from_xml_path(str(mjcf.DEFAULT_XML))
    for name in ("nq", "nv", "nu", "nbody", "njnt", "nsite"):
        assert getattr(m, name) == getattr(paper_model, name), name
    np.testing.assert_array_equal(m.body_mass, paper_model.body_mass)
    np.testing.assert_array_equal(m.body_ipos, paper_model.body_ipos)
    np.testing.assert_array_equal(m.body_inertia, paper_model.body_inertia)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and m.opt.timestep == 0.001


# -- bad input -----------------------------------------------------------------------------------


@pytest.mark.parametrize("timestep", [0.0, -1e-3, math.nan, math.inf, -math.inf, "0.001", None])
@pytest.mark.parametrize("build", [src_mjcf, load_model])
def test_bad_timestep(build, timestep):
    with pytest.raises(ValueError, match="time step must be positive and finite"):
        build(timestep=timestep)


@pytest.mark.parametrize("integrator", ["rk4", "RK45", "semi-implicit", ""])
@pytest.mark.parametrize("build", [src_mjcf, load_model])
def test_unknown_integrator(build, integrator):
    with pytest.raises(ValueError, match=f"unknown MuJoCo integrator {integrator!r}"):
        build(integrator=integrator)


@pytest.mark.parametrize("params", [
    dict(m1=1e-20), dict(m2=1e-18), dict(M=1e-20), dict(I=1e-20), dict(I1=1e-20)])
def test_masses_and_inertias_mujoco_rejects(params):
    """SRCParameters accepts any positive mass and inertia; MuJoCo requires moving bodies'
    masses and inertias above mjMINVAL (1e-15). load_model reports MuJoCo's reason."""
    p = models.SRCParameters(**params)
    src_mjcf(p)  # the text is built; the compiler refuses it
    with pytest.raises(ValueError, match="MuJoCo rejected the model of the SRC .*mjMINVAL"):
        load_model(p)


def test_huge_but_finite_mass_ratio_is_accepted():
    m = load_model(models.SRCParameters(M=1e12, m1=1e-3, m2=1e-3, I=1e9))
    assert m.body("base").mass[0] == 1e12


def test_numpy_scalars_build_the_same_model():
    """Parameters and time steps that are NumPy floats (e.g. from np.linspace in a sweep) pass
    every validation, so they must give the same model as Python floats."""
    p64 = models.SRCParameters(**{k: np.float64(v) for k, v in PAPER.to_dict().items()})
    assert src_mjcf(p64) == src_mjcf(PAPER)
    assert src_mjcf(timestep=np.float64(0.001)) == src_mjcf(timestep=0.001)
    m = load_model(p64, timestep=np.float64(0.002))
    assert m.body("base").mass[0] == PAPER.M and m.opt.timestep == 0.002


def test_target_marker_in_the_base_frame():
    """The red target marker sits at the end-effector target (x_e, y_e) in the base frame."""
    m = load_model()
    target = m.site("target")
    assert target.bodyid[0] == m.body("base").id
    np.testing.assert_array_equal(target.pos[:2], models.paper_problem().y_d[1:])
    m = load_model(target=(0.3, -0.45))
    np.testing.assert_array_equal(m.site("target").pos[:2], [0.3, -0.45])
    d = mujoco.MjData(m)
    q = np.array([0.2, -0.1, 1.1, 0.0, 0.0])
    set_state(m, d, q)  # world position: base centre + R(φ) (x_e, y_e)
    c, s = math.cos(q[2]), math.sin(q[2])
    np.testing.assert_allclose(d.site("target").xpos[:2],
                               q[:2] + [c * 0.3 + s * 0.45, s * 0.3 - c * 0.45], atol=1e-15)


@pytest.mark.parametrize("target", [(math.nan, 0.0), (0.1, math.inf), (0.1, 0.2, 0.3)])
def test_bad_target(target):
    with pytest.raises(ValueError, match="target must be two finite numbers"):
        src_mjcf(target=target)
