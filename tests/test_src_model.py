"""The SRC space robot's reduced model (15)–(18), checked against mechanics and the paper.

Independent sources:

- the geometry of Lagrangian (14): a base (mass M, inertia I) at (x, y) with orientation φ,
  joint θ1 at the base's centre of mass, link 1's centre of mass at d1 along it, link 2's at l1
  along link 1 plus d2 along link 2 (plus link inertias I1, I2, docs/conventions.md §4). From the
  positions and velocities of these bodies the angular momentum about the system's centre of
  mass and the kinetic energy are computed directly and compared with (16) and (15);
- the paper's formulas for F, G, H, N, system (17) and the brackets of (18)
  (docs/conventions.md §11), typed in here;
- central differences for derivatives.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gljmpa.models as models
import gljmpa.planner as planner

# -- the paper's formulas, typed in ------------------------------------------------------------


def barycentric_constants(p: models.SRCParameters):
    """A, B, C, D of (15) from the masses and lengths, plus I1 → B and I2 → C
    (docs/conventions.md §4)."""
    mt = p.M + p.m1 + p.m2
    B = (p.m1 * p.m2 * (p.l1 - p.d1) ** 2 + p.M * (p.m1 * p.d1**2 + p.m2 * p.l1**2)) / mt
    C = (p.M + p.m1) * p.m2 * p.d2**2 / mt
    D = (p.m1 * p.m2 * (p.l1 - p.d1) * p.d2 + p.M * p.m2 * p.l1 * p.d2) / mt
    return mt, B + p.I1, C + p.I2, D


def fghn(theta2, p: models.SRCParameters):
    """F, G, H of (16) and N = F² + G² + H² of (17)."""
    _, B, C, D = barycentric_constants(p)
    c2 = np.cos(theta2)
    F = p.I + B + C + 2 * D * c2
    G = B + C + 2 * D * c2
    H = C + D * c2
    return F, G, H, F**2 + G**2 + H**2


def bodies(p: models.SRCParameters, q, qdot):
    """Positions, velocities, masses, and absolute angular rates/inertias of the three bodies.

    q = (x, y, φ, θ1, θ2) with (x, y) the base's centre of mass, as in Lagrangian (14).
    """
    x, y, phi, t1, t2 = q
    xd, yd, phid, t1d, t2d = qdot
    a1, a12 = phi + t1, phi + t1 + t2
    w1, w12 = phid + t1d, phid + t1d + t2d
    e = lambda a: np.array([math.cos(a), math.sin(a)])  # noqa: E731
    n = lambda a: np.array([-math.sin(a), math.cos(a)])  # noqa: E731
    r0, v0 = np.array([x, y]), np.array([xd, yd])
    r1, v1 = r0 + p.d1 * e(a1), v0 + p.d1 * w1 * n(a1)
    r2 = r0 + p.l1 * e(a1) + p.d2 * e(a12)
    v2 = v0 + p.l1 * w1 * n(a1) + p.d2 * w12 * n(a12)
    masses = np.array([p.M, p.m1, p.m2])
    rotations = [(p.I, phid), (p.I1, w1), (p.I2, w12)]
    return np.array([r0, r1, r2]), np.array([v0, v1, v2]), masses, rotations


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def angular_momentum_about(p, q, qdot, point):
    r, v, masses, rotations = bodies(p, q, qdot)
    orbital = sum(mi * cross(ri - point, vi) for mi, ri, vi in zip(masses, r, v, strict=True))
    return orbital + sum(I * w for I, w in rotations)


def zero_momentum_velocities(p, q, joint_rates):
    """qdot with the given (φ', θ1', θ2') and the base velocity making Σ m v = 0."""
    probe = np.concatenate([[0.0, 0.0], joint_rates])
    _, v, masses, _ = bodies(p, q, probe)
    v0 = -(masses[:, None] * v).sum(axis=0) / masses.sum()  # the bodies' v are relative here
    return np.concatenate([v0, joint_rates])


def random_parameters(rng, inertias=True):
    l1, l2 = rng.uniform(0.2, 1.5, size=2)
    return models.SRCParameters(
        m1=rng.uniform(0.5, 10), m2=rng.uniform(0.5, 10), l1=l1, l2=l2,
        d1=rng.uniform(0, l1), d2=rng.uniform(0, l2), M=rng.uniform(2, 30),
        I=rng.uniform(0.05, 2), I1=rng.uniform(0, 0.3) if inertias else 0.0,
        I2=rng.uniform(0, 0.3) if inertias else 0.0)


# -- derived constants and F, G, H ---------------------------------------------------------------


def test_paper_parameters(src_params):
    # Sec. IV: m1 = 4.5, m2 = 1.5, l1 = 0.619, l2 = 0.6, d1 = 0.313, d2 = 0.287, M = 12.9,
    # I = 0.208; point-mass links (I1 = I2 = 0).
    p = src_params
    assert (p.m1, p.m2, p.l1, p.l2, p.d1, p.d2, p.M, p.I, p.I1, p.I2) == (
        4.5, 1.5, 0.619, 0.6, 0.313, 0.287, 12.9, 0.208, 0.0, 0.0)
    assert p.reach == pytest.approx((0.019, 1.219), abs=1e-15)


@pytest.mark.parametrize("inertias", [False, True])
def test_barycentric_constants_and_FGHN(rng, inertias):
    for _ in range(10):
        p = random_parameters(rng, inertias)
        mt, B, C, D = barycentric_constants(p)
        assert (p.A, p.B, p.C, p.D) == pytest.approx((mt, B, C, D), rel=1e-14)
        theta2 = rng.uniform(-4, 4, size=5)
        for got, want in zip(models.FGHN(theta2, p), fghn(theta2, p), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-14)


# -- mechanics: momentum (16) and energy (15) from the bodies of Lagrangian (14) ---------------


@pytest.mark.parametrize("inertias", [False, True])
def test_angular_momentum_about_the_centre_of_mass_is_F_G_H(rng, inertias):
    cases = [models.SRCParameters()] + [random_parameters(rng, inertias) for _ in range(5)]
    if inertias:
        cases.append(models.SRCParameters(I1=0.05, I2=0.02))
    for params in cases:
        for _ in range(20):
            q = np.concatenate([rng.normal(size=2), rng.uniform(-math.pi, math.pi, size=3)])
            rates = rng.normal(size=3)
            qdot = zero_momentum_velocities(params, q, rates)
            r, v, masses, _ = bodies(params, q, qdot)
            np.testing.assert_allclose((masses[:, None] * v).sum(axis=0), 0, atol=1e-13)
            com = (masses[:, None] * r).sum(axis=0) / masses.sum()
            L_com = angular_momentum_about(params, q, qdot, com)
            # with zero linear momentum it is the same about any point (docs/conventions.md §5)
            L_far = angular_momentum_about(params, q, qdot, np.array([3.0, -7.0]))
            assert L_far == pytest.approx(L_com, rel=1e-12, abs=1e-13)
            F, G, H, _ = models.FGHN(q[4], params)
            assert F * rates[0] + G * rates[1] + H * rates[2] == pytest.approx(
                L_com, rel=1e-12, abs=1e-13)
            x3, xdot3 = q[2:], rates
            assert models.angular_momentum(x3, xdot3, params) == pytest.approx(
                L_com, rel=1e-12, abs=1e-13)


@pytest.mark.parametrize("inertias", [False, True])
def test_kinetic_energy_is_lagrangian_15(rng, inertias):
    # (15) with the typo fixed (docs/conventions.md §9): ½ A (x̄'² + ȳ'²) + ½ I φ'² + ½ B (φ' + θ1')²
    # + ½ C (φ' + θ12')² + D c2 (φ' + θ1')(φ' + θ12'), for any linear momentum.
    for _ in range(5):
        params = random_parameters(rng, inertias)
        for _ in range(10):
            q = np.concatenate([rng.normal(size=2), rng.uniform(-math.pi, math.pi, size=3)])
            qdot = rng.normal(size=5)
            r, v, masses, rotations = bodies(params, q, qdot)
            kinetic = 0.5 * sum(mi * vi @ vi for mi, vi in zip(masses, v, strict=True))
            kinetic += 0.5 * sum(I * w * w for I, w in rotations)
            vbar = (masses[:, None] * v).sum(axis=0) / masses.sum()
            _, _, phid, t1d, t2d = qdot
            w1, w12 = phid + t1d, phid + t1d + t2d
            lagrangian = (0.5 * params.A * vbar @ vbar + 0.5 * params.I * phid**2
                          + 0.5 * params.B * w1**2 + 0.5 * params.C * w12**2
                          + params.D * math.cos(q[4]) * w1 * w12)
            assert lagrangian == pytest.approx(kinetic, rel=1e-12)


# -- system (17) ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def src(paper_problem):
    return paper_problem.system


A3 = 0.02  # the paper's a3, that of paper_problem


def test_system_17_is_the_paper_formula(src, src_params, rng):
    for _ in range(30):
        x = rng.uniform(-4, 4, size=3)
        u = rng.normal(size=2)
        F, G, H, N = fghn(x[2], src_params)
        expected = np.array([F * A3 / N - G / F * u[0] - H / F * u[1],
                             G * A3 / N + u[0], H * A3 / N + u[1]])
        np.testing.assert_allclose(src.dynamics(x, u), expected, rtol=1e-14, atol=1e-16)
        # the drift is the pseudoinverse solution M⁺ a3 of M x' = a3, M = (F, G, H), and the
        # control fields span the null space of M
        Mrow = np.array([[F, G, H]])
        np.testing.assert_allclose(src.f(x), (np.linalg.pinv(Mrow) * A3).ravel(), rtol=1e-12)
        np.testing.assert_allclose(Mrow @ src.g(x), 0.0, atol=1e-15)
        l1, l2 = src_params.l1, src_params.l2
        np.testing.assert_allclose(src.k(x), [x[0], l1 * math.cos(x[1]) + l2 * math.cos(
            x[1] + x[2]), l1 * math.sin(x[1]) + l2 * math.sin(x[1] + x[2])], atol=1e-15)


def _fd_jacobian(fun, x, h=1e-6):
    cols = []
    for j in range(x.size):
        dx = np.zeros_like(x)
        dx[j] = h
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * h))
    return np.column_stack(cols)


def test_analytic_jacobians_match_finite_differences(src, rng):
    for _ in range(30):
        x = rng.uniform(-4, 4, size=3)
        u = rng.normal(size=2)
        np.testing.assert_allclose(src.A(x, u), _fd_jacobian(lambda z: src.dynamics(z, u), x),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(src.C(x), _fd_jacobian(src.k, x), rtol=0, atol=1e-9)


def test_momentum_identity_along_a_planned_trajectory(paper_problem, src_params):
    result = planner.plan(paper_problem, "GLJI_AB", planner.PlanOptions(max_iter=30))
    traj = result.trajectory
    system = paper_problem.system
    xdot = np.array([system.dynamics(x, u) for x, u in zip(traj.x, traj.u, strict=True)])
    assert np.abs(traj.u).max() > 0.05  # a genuinely controlled motion
    F, G, H, _ = fghn(traj.x[:, 2], src_params)
    momentum = F * xdot[:, 0] + G * xdot[:, 1] + H * xdot[:, 2]  # (16)
    np.testing.assert_allclose(momentum, A3, rtol=1e-12)
    np.testing.assert_allclose(models.angular_momentum(traj.x, xdot, src_params), A3,
                               rtol=1e-12)


@settings(max_examples=100, deadline=None)
@given(x=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
       u=st.lists(st.floats(-10, 10), min_size=2, max_size=2),
       a3=st.floats(-1, 1))
def test_momentum_identity_holds_for_every_state_and_control(src_params, x, u, a3):
    system = models.src_system(src_params, a3)
    x, u = np.array(x), np.array(u)
    F, G, H, _ = fghn(x[2], src_params)
    xdot = system.dynamics(x, u)
    assert F * xdot[0] + G * xdot[1] + H * xdot[2] == pytest.approx(
        a3, abs=1e-13 * (1 + np.abs(u).sum()))


# -- Lie brackets and controllability of (18) (docs/conventions.md §11) -----------------------


def _fields(p):
    def g1(x):
        F, G, _, _ = fghn(x[2], p)
        return np.array([-G / F, 1.0, 0.0])

    def g2(x):
        F, _, H, _ = fghn(x[2], p)
        return np.array([-H / F, 0.0, 1.0])

    return g1, g2


def bracket(a, b, h):
    """[a, b] = Db·a − Da·b with central-difference Jacobians."""
    return lambda x: _fd_jacobian(b, x, h) @ a(x) - _fd_jacobian(a, x, h) @ b(x)


def closed_forms(x, p):
    _, _, _, D = barycentric_constants(p)
    F, _, _, _ = fghn(x[2], p)
    s2, c2 = math.sin(x[2]), math.cos(x[2])
    g12 = np.array([-2 * p.I * D * s2 / F**2, 0.0, 0.0])
    g212 = np.array([-2 * p.I * D * (F * c2 + 4 * D * s2**2) / F**3, 0.0, 0.0])
    return g12, g212


@pytest.mark.parametrize("params", [models.SRCParameters(),
                                    models.SRCParameters(I1=0.05, I2=0.02)])
def test_lie_brackets_match_the_closed_forms(params, src, rng):
    g1, g2 = _fields(params)
    g12 = bracket(g1, g2, 1e-6)
    g212 = bracket(g2, bracket(g1, g2, 1e-4), 1e-4)
    for _ in range(20):
        x = rng.uniform(-math.pi, math.pi, size=3)
        want12, want212 = closed_forms(x, params)
        np.testing.assert_allclose(g12(x), want12, rtol=0, atol=1e-9)
        np.testing.assert_allclose(g212(x), want212, rtol=0, atol=1e-6)
    # the system's control fields are those of (18) (the feedback only moves the drift)
    x = rng.uniform(-math.pi, math.pi, size=3)
    if params == models.SRCParameters():
        np.testing.assert_allclose(src.g(x), np.column_stack([g1(x), g2(x)]), rtol=1e-14)


def test_lie_algebra_rank_condition(src_params):
    p = src_params
    g1, g2 = _fields(p)
    I, (_, B, C, D) = p.I, barycentric_constants(p)
    # g212 vanishes where F c2 + 4 D s2² = 0, i.e. 2D c2² − (I + B + C) c2 − 4D = 0
    c_star = ((I + B + C) - math.sqrt((I + B + C) ** 2 + 32 * D**2)) / (4 * D)
    assert -1 < c_star < 0
    theta_star = math.acos(c_star)
    grid = np.concatenate([np.linspace(-math.pi, math.pi, 721),
                           [0.0, math.pi, -math.pi, theta_star, -theta_star]])
    for theta2 in grid:
        x = np.array([0.3, -1.1, theta2])
        g12, g212 = closed_forms(x, p)
        d12 = np.linalg.det(np.column_stack([g1(x), g2(x), g12]))
        d212 = np.linalg.det(np.column_stack([g1(x), g2(x), g212]))
        if abs(math.sin(theta2)) > 1e-3:
            assert abs(d12) > 1e-5  # rank [g1, g2, g12] = 3 off the singular configurations
        else:
            assert abs(d212) > 1e-2  # rank [g1, g2, g212] = 3 where sin θ2 = 0
        # "at any point of the torus": {g1, g2, g12, g212} together have rank 3
        sv = np.linalg.svd(np.column_stack([g1(x), g2(x), g12, g212]), compute_uv=False)
        assert sv[-1] > 1e-3
    # where g212 vanishes, g12 does not: both brackets are needed
    x = np.array([0.0, 0.0, theta_star])
    g12, g212 = closed_forms(x, p)
    assert abs(g212[0]) < 1e-12 and abs(g12[0]) > 1e-2


def test_drift_divergence(src, src_params, rng):
    """div f = 0 for the drift of (18), f̃ = (a3/F, 0, 0): Poisson stability (Sec. IV).

    (The drift of (17) itself, a3 (F, G, H)/N, has divergence a3 d(H/N)/dθ2, which is not
    zero: the paper's "the drift vector field in (17) has zero divergence" holds for the
    feedback-equivalent (18), the system the controllability argument is made for.)
    """
    p = src_params

    def drift18(x):
        # v1 = G a3/N + u1, v2 = H a3/N + u2 turn (17) into (18)
        _, G, H, N = fghn(x[2], p)
        return src.f(x) - src.g(x) @ np.array([G * A3 / N, H * A3 / N])

    for _ in range(30):
        x = rng.uniform(-math.pi, math.pi, size=3)
        F, G, H, N = fghn(x[2], p)
        np.testing.assert_allclose(drift18(x), [A3 / F, 0.0, 0.0], rtol=1e-13, atol=1e-17)
        assert np.trace(_fd_jacobian(drift18, x, 1e-5)) == pytest.approx(0.0, abs=1e-12)
        # div of (17)'s drift: trace of A(x, 0), against the closed form a3 d(H/N)/dθ2
        D = barycentric_constants(p)[3]
        s2 = math.sin(x[2])
        dH = -D * s2
        dN = 2 * (F * (-2 * D * s2) + G * (-2 * D * s2) + H * dH)
        div17 = A3 * (dH * N - H * dN) / N**2
        assert np.trace(src.A(x, np.zeros(2))) == pytest.approx(div17, rel=1e-10, abs=1e-16)
        assert np.trace(_fd_jacobian(src.f, x, 1e-5)) == pytest.approx(div17, rel=1e-6,
                                                                        abs=1e-12)


# -- parameter validation ----------------------------------------------------------------------


@pytest.mark.parametrize("field, value, match", [
    ("m1", 0.0, "m1 must be a positive"),
    ("m2", -1.5, "m2 must be a positive"),
    ("M", 0.0, "M must be a positive"),
    ("I", -0.2, "I must be a positive"),
    ("l1", 0.0, "l1 must be a positive"),
    ("l2", -0.6, "l2 must be a positive"),
    ("m1", math.nan, "m1 must be a positive finite"),
    ("l1", math.inf, "l1 must be a positive finite"),
    ("d1", -0.01, r"d1 must lie in \[0, l1\]"),
    ("d1", 0.62, r"d1 must lie in \[0, l1\] = \[0, 0.619\]"),
    ("d2", 0.61, r"d2 must lie in \[0, l2\] = \[0, 0.6\]"),
    ("I1", -1e-3, "I1 must be a finite number >= 0"),
    ("I2", -1.0, "I2 must be a finite number >= 0"),
])
def test_parameter_validation(field, value, match):
    with pytest.raises(ValueError, match=match):
        models.SRCParameters(**{field: value})


def test_parameter_edges_are_accepted(src_params):
    # d at the ends of [0, l] and zero link inertias are admissible
    p = replace(src_params, d1=0.0, d2=src_params.l2, I1=0.0)
    # ... and give the barycentric constants of (15) there, typed in above
    assert (p.A, p.B, p.C, p.D) == pytest.approx(barycentric_constants(p), rel=1e-14)


def test_src_system_rejects_a_non_finite_a3():
    with pytest.raises(ValueError, match="a3 must be a finite number"):
        models.src_system(a3=math.nan)
