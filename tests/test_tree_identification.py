"""The momentum law of any free-floating tree learnt from its motion
(gljmpa.validation.tree_identification), against MuJoCo's own momentum, the plant's own reduced
model, and model (17)'s identification of the SRC."""

import math

import mujoco
import numpy as np
import pytest

from gljmpa.models import floating_kinematics as fk
from gljmpa.models.mjcf_example import mjcf_problem
from gljmpa.models.mjcf_tree import HEADER, tree_from_model
from gljmpa.validation.base_state import joint_dofs, joint_qpos
from gljmpa.validation.controller import actuator_indices
from gljmpa.validation.fast_replay import arm_inertia
from gljmpa.validation.identification import MomentumIdentifier
from gljmpa.validation.plant import Perturbation, build_plant
from gljmpa.validation.tree_identification import PER_BODY, TreeIdentifier, _body_row

ROBOTS = ("spot", "ssrms", "src")


def _robot(name):
    problem = mjcf_problem(name)
    robot = problem.system.model
    return problem, robot, robot.mujoco_model(target=problem.y_d)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_regressor_gives_mujocos_momentum(name):
    """Y(q, q')·π of the nominal parameters is the robot's (P, L_O) as MuJoCo computes it
    (mj_subtreeVel: the whole robot's centre-of-mass velocity and angular momentum about its
    centre of mass, moved to the origin)."""
    _, robot, model = _robot(name)
    ident = TreeIdentifier(robot, model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(5):
        qpos, qvel = ident._random_qpos(rng), rng.normal(size=model.nv)
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        mujoco.mj_subtreeVel(model, data)
        M, c, v = model.body_subtreemass[1], data.subtree_com[1], data.subtree_linvel[1]
        P, L = M * v, data.subtree_angmom[1] + np.cross(c, M * v)
        want = np.r_[P, L] if robot.spatial else np.r_[P[:2], L[2]]
        got = ident._rows(qpos, qvel)[:, :ident.n_pi] @ ident.pi_nominal
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))


def _params_with(ident, pi):
    """The reduced model's parameters of the barycentric ``pi`` (the nominal momentum)."""
    params = np.array(ident.system.params, dtype=float)
    rows = ident.robot.tree.body_rows.copy()
    for b in range(len(rows)):
        s, q, values, m, _ = _body_row(pi[PER_BODY * b:PER_BODY * (b + 1)])
        rows[b, 8:11], rows[b, 11:15], rows[b, 16:19], rows[b, 15] = s, q, values, m
    params[HEADER:HEADER + rows.size] = rows.ravel()
    return params


def _reduced_difference(params, reference, n, spatial, rng, samples=10):
    """The largest relative difference of f and g between two parameter vectors."""
    worst = 0.0
    for _ in range(samples):
        x = rng.uniform(-1.5, 1.5, size=n)
        if spatial:
            x[:4] /= np.linalg.norm(x[:4])
        for fn in (fk.input_matrix, fk.drift):
            a, b = fn(x, params), fn(x, reference)
            worst = max(worst, float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(b))),
                                                                    1e-300))
    return worst


@pytest.mark.parametrize("name", ("spot", "ssrms"))
def test_what_the_regressor_cannot_see_does_not_change_the_reduced_model(name):
    """Moving the nominal parameters along a combination the regressor's rank leaves out
    (the dependent parameters, each with the base parameters that cancel it) leaves f and g
    of the reduced model (the tree's own code, not the regressor) as they are; along an
    identifiable combination it changes them (the check can fail)."""
    problem, robot, model = _robot(name)
    spatial = robot.spatial
    if spatial:  # a momentum, so that f is not zero
        robot = type(robot).from_file(robot_path(name), ee_site=robot.ee_site,
                                      momentum=(0.3, -0.2, 0.5))
    ident = TreeIdentifier(robot, model)
    nominal = _params_with(ident, ident.pi_nominal)
    rng = np.random.default_rng(1)
    assert ident.rank < len(ident.unknown)
    kind = np.array([ident._kind_scale(int(c)) for c in ident.unknown])
    for k, d in enumerate(ident.dependent):
        dzeta = np.zeros(len(ident.unknown))  # in the equilibrated unknowns ζ = scale · z
        dzeta[d] = 1.0
        dzeta[ident.base] = -ident.K[:, k]  # β = ζ_B + K ζ_D unchanged
        dz = dzeta / ident.scale
        size = np.max(np.abs(dz) / kind)
        if size == 0:
            continue
        z = ident._z_nominal()
        z[ident.unknown] += 0.05 / size * dz  # 5 % of the largest parameter's scale
        if _body_row_fails(z[:ident.n_pi]):
            continue
        moved = _params_with(ident, z[:ident.n_pi])
        assert _reduced_difference(moved, nominal, robot.system.n, spatial, rng) < 1e-9
    z = ident._z_nominal()
    i = next(i for i, c in enumerate(ident.unknown[ident.base])  # a base parameter ≠ 0
             if c < ident.n_pi and z[c] != 0)
    z[ident.unknown[ident.base[i]]] *= 1.2
    moved = _params_with(ident, z[:ident.n_pi])
    assert _reduced_difference(moved, nominal, robot.system.n, spatial, rng) > 1e-4


def robot_path(name):
    from gljmpa.models.mjcf_example import model_path

    return model_path(name)


def _body_row_fails(pi):
    return any(_body_row(pi[PER_BODY * b:PER_BODY * (b + 1)]) is None
               for b in range(pi.size // PER_BODY))


def _plant_motion(name, seed=3, seconds=8.0):
    """Samples (qpos, qvel) every 5 ms of a perturbed plant whose joints follow sinusoids
    (0.5 rad, periods of 4–12 s; a PD in the nominal arm's inertia) from a turning start, and
    the plant's own reduced-model parameters (its tree, its momentum)."""
    problem, robot, model = _robot(name)
    plant = build_plant(robot, Perturbation(payload=0.3, link_scale=0.2),
                        np.random.default_rng(seed), target=problem.y_d, timestep=0.001)
    pm = plant.model
    data = mujoco.MjData(pm)
    rotational = [3, 4, 5] if robot.spatial else [2]
    data.qvel[rotational] = 0.02  # a momentum, so that the drift f is not zero
    mujoco.mj_forward(pm, data)
    qpos_arm, dofs = joint_qpos(pm, robot.arm_joints), joint_dofs(pm, robot.arm_joints)
    motors = actuator_indices(pm, robot.arm_joints)
    n = len(dofs)
    omega = 2 * math.pi / np.linspace(4.0, 12.0, n)
    scratch = mujoco.MjData(model)
    samples = []
    for k in range(round(seconds / 0.001)):
        t = k * 0.001
        if k % 10 == 0:
            H = arm_inertia(model, robot, data.qpos, scratch)
        theta_d, rate_d = 0.5 * np.sin(omega * t), 0.5 * omega * np.cos(omega * t)
        data.ctrl[motors] = H @ (100.0 * (theta_d - data.qpos[qpos_arm])
                                 + 20.0 * (rate_d - data.qvel[dofs]))
        mujoco.mj_step(pm, data)
        if k % 5 == 0:
            samples.append((data.qpos.copy(), data.qvel.copy()))
    mujoco.mj_subtreeVel(pm, data)
    tree = tree_from_model(pm, robot.ee_site)
    L = data.subtree_angmom[1]
    plant_params = np.concatenate([tree.packed(), L if robot.spatial else L[2:]])
    return problem, robot, model, samples, plant_params


@pytest.mark.parametrize("name", ("spot", "ssrms"))
def test_a_perturbed_plants_reduced_model_is_learnt(name):
    """A plant with a payload (+30 % of the last link's mass) and ±20 % links, moved and
    measured exactly: the learnt model's f and g are the plant's own (its tree, compiled by
    MuJoCo from its MJCF), where the nominal model's are not.

    Tolerance: the samples' residual is the simulation's error (RK4 at 1 ms, relative 1e-7 of
    the momenta); the least squares amplify it by the inverse square root of the normal
    matrix's smallest kept eigenvalue relative to the largest (≥ 1e-6 here: × 1e3), so 1e-4."""
    problem, robot, model, samples, plant_params = _plant_motion(name)
    ident = TreeIdentifier(robot, model)
    for qpos, qvel in samples:
        ident.add(qpos, qvel)
    params, _ = ident.learnt_params()
    assert params is not None
    rng = np.random.default_rng(2)
    n = robot.system.n
    learnt = _reduced_difference(params, plant_params, n, robot.spatial, rng)
    nominal = _reduced_difference(robot.system.params, plant_params, n, robot.spatial, rng)
    assert learnt < 1e-4
    assert nominal > 100 * 1e-4
    fit = ident.fit()
    assert fit["learnt"] and fit["rank"] == ident.rank and fit["ratio"] < 2.0


def _src_coefficients(params):
    """(I, B, C, D) of model (17) from a planar tree's parameters: its momentum row
    K = (F, G, H) at θ2 = π/2 and 0 (F = I + B + C + 2D cos θ2, G = B + C + 2D cos θ2,
    H = C + D cos θ2)."""
    def K(theta2):
        A = fk.momentum_matrix(np.array([0.0, 0.0, theta2]), params)
        return A[2, 2:5]

    F, G, H = K(math.pi / 2)
    H0 = K(0.0)[2]
    return np.array([F - G, G - H, H, H0 - H])


def test_the_src_is_a_special_case_of_the_tree():
    """The SRC through its MJCF, on the same measured motion: the tree's learnt model, read as
    model (17)'s coefficients, is model (17)'s identification (both up to the scale each
    holds fixed: the base's inertia for (17), its mass for the tree), and both are the plant's."""
    problem, robot, model, samples, plant_params = _plant_motion("src", seconds=6.0)
    tree_ident = TreeIdentifier(robot, model)
    from gljmpa.models import paper_problem

    src_ident = MomentumIdentifier(paper_problem().system)
    for qpos, qvel in samples:
        tree_ident.add(qpos, qvel)
        src_ident.add(qpos[2:5], qvel[2:5])  # (φ, θ1, θ2): the base's hinge, the arm
    params, _ = tree_ident.learnt_params()
    I, B, C, D = _src_coefficients(params)
    tree_ratios = np.array([B, C, D, params[-1]]) / I
    coefficients = src_ident.coefficients()
    src_ratios = coefficients[1:5] / coefficients[0]
    Ip, Bp, Cp, Dp = _src_coefficients(plant_params)
    plant_ratios = np.array([Bp, Cp, Dp, plant_params[-1]]) / Ip
    np.testing.assert_allclose(tree_ratios, src_ratios, rtol=1e-4)
    np.testing.assert_allclose(tree_ratios, plant_ratios, rtol=1e-4)


@pytest.mark.parametrize("name", ("spot", "ssrms"))
def test_the_check_prefers_the_model_that_predicts_the_base(name):
    """The check of the learnt model (its predicted base orientation over the replanning
    intervals against the measured one): the plant's own reduced model predicts the measured
    base better than the nominal one, and the learnt model, being the plant's, is chosen."""
    problem, robot, model, samples, plant_params = _plant_motion(name)
    ident = TreeIdentifier(robot, model)
    every = round(1.0 / 0.005)  # a replan every second
    chosen = []
    for k, (qpos, qvel) in enumerate(samples):
        if k % every == 0:
            chosen.append(ident.learnt_system() is not ident.system)
        ident.add(qpos, qvel)
    ident.marks.append(len(ident.track))
    plant = ident._prediction_error(plant_params)
    nominal = ident._prediction_error(np.asarray(robot.system.params, dtype=float))
    assert plant < 0.1 * nominal
    assert chosen[-1] and sum(chosen) >= len(chosen) - 2  # the first ones have no estimate


def _noisy(robot, model, qpos, qvel, sigma, rng):
    """The executor's measurement (validation.execution): a turn of σ per axis of a spatial
    base (σ on a planar one's angle), σ on every joint's angle and on every rotation rate."""
    qpos, qvel = qpos.copy(), qvel.copy()
    base_qpos, base_dofs = joint_qpos(model, robot.base_joints), joint_dofs(model,
                                                                           robot.base_joints)
    if robot.spatial:
        turn = np.array([1.0, *(0.5 * rng.normal(scale=sigma, size=3))])
        q = np.empty(4)
        mujoco.mju_mulQuat(q, qpos[base_qpos[3:7]], turn)
        qpos[base_qpos[3:7]] = q / np.linalg.norm(q)
        rotational = base_dofs[3:]
    else:
        qpos[base_qpos[2]] += rng.normal(scale=sigma)
        rotational = base_dofs[2:]
    arm_qpos, arm_dofs = joint_qpos(model, robot.arm_joints), joint_dofs(model, robot.arm_joints)
    qpos[arm_qpos] += rng.normal(scale=sigma, size=arm_qpos.size)
    qvel[rotational] += rng.normal(scale=sigma, size=rotational.size)
    qvel[arm_dofs] += rng.normal(scale=sigma, size=arm_dofs.size)
    return qpos, qvel


@pytest.mark.parametrize("name", ("spot", "ssrms"))
def test_the_noise_correction_is_the_rows_own_noise_covariance(name):
    """The corrected least squares subtract E[ΔAᵀ ΔA] of a sample's rows A = [B | rhs] from
    the normal matrix: the identifier's (from the rows' derivatives in each noisy measurement)
    against the mean of ΔAᵀ ΔA over M = 4000 simulated noisy measurements of one instant.
    (M) is linear in the rates and the angles' σ = 1e-4 leaves second-order terms of 1e-4
    relative, so the two differ by the Monte Carlo's error, ~√(2/M) = 2 % of ‖E[ΔAᵀ ΔA]‖: 10 %
    is five of it."""
    problem, robot, model, samples, _ = _plant_motion(name, seconds=1.0)
    qpos, qvel = samples[-1]
    sigma = 1e-4
    ident = TreeIdentifier(robot, model, angle_noise=sigma, rate_noise=sigma,
                           estimator="corrected")
    Y = ident._rows(qpos, qvel)
    ident._noise(qpos, qvel, Y)
    expected = ident.correction
    exact = ident._equations(Y)
    rng = np.random.default_rng(11)
    M = 4000
    found = np.zeros_like(expected)
    for _ in range(M):
        delta = ident._equations(ident._rows(*_noisy(robot, model, qpos, qvel, sigma, rng))) \
            - exact
        found += delta.T @ delta / M
    assert np.linalg.norm(found - expected) <= 0.1 * np.linalg.norm(expected)


def test_the_corrected_least_squares_learn_the_ssrms_better_than_plain_ones():
    """On the SSRMS-type arm, 30 s of a perturbed plant's motion measured with issue 26's noise
    (σ = 1e-4 on angles and rates): the plain least squares' learnt model is biased (errors in
    variables: the base's rate, 1e-4 on some 1e-2 rad/s, is in every row), the corrected one
    much less. Measured over 4 noise draws: 1.1–1.4e-2 corrected, 1.4–2.8e-2 plain, 1.07 the
    nominal model's; asserted per draw: the corrected one within the plain one's, and both
    far better than the nominal."""
    problem, robot, model, samples, plant_params = _plant_motion("ssrms", seconds=30.0)
    n = robot.system.n
    nominal = _reduced_difference(robot.system.params, plant_params, n, True,
                                  np.random.default_rng(2))
    rng = np.random.default_rng(100)
    ident = TreeIdentifier(robot, model, angle_noise=1e-4, rate_noise=1e-4,
                           estimator="corrected")
    for qpos, qvel in samples:
        ident.add(*_noisy(robot, model, qpos, qvel, 1e-4, rng))
    corrected, _ = ident.learnt_params()
    plain, _ = ident.learnt_params(corrected=False)  # the plain least squares, same rows
    errors = [_reduced_difference(p, plant_params, n, True, np.random.default_rng(2))
              for p in (corrected, plain)]
    assert errors[0] < errors[1] < 0.1 * nominal
