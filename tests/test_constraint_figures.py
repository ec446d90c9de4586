"""A constrained plan's own torque check (``constraints.max_torque_ratio``) and its figure
(``constraints_<INVERSE>.png``), on the SPOT example (issue 25, items 3 and 6).

The torques are checked against MuJoCo's inverse dynamics on states built here, not by
gljmpa: the arm angles follow θ' = u = P(t) λ, the base's velocities are those that give the
robot its momentum (p = 0, L = the reduced model's a3, from MuJoCo's subtree momenta), its
accelerations those that leave the base unforced (the base rows of ``mj_inverse`` zero), and
τ is the arm rows of ``mj_inverse``.
"""

from __future__ import annotations

import dataclasses
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

#: The source's torque limits [N m] (joints 1, 2: 0.02; joint 3: 0.0002), symmetric.
SPOT_TORQUE = {"theta1": 0.02, "theta2": 0.02, "theta3": 0.0002}
INVERSE = "GLJI_AB"


@pytest.fixture(scope="module")
def spot_plan(tmp_path_factory):
    """`gljmpa plan --model spot --constraints auto --inverse GLJI_AB` with its figures: the
    output folder, the JSON summary, and the plan (problem, λ)."""
    from gljmpa.app.cli import main
    from gljmpa.validation.plan_file import load_plan_file

    out = tmp_path_factory.mktemp("spot_constrained")
    code = main(["plan", "--model", "spot", "--constraints", "auto", "--inverse", INVERSE,
                 "--out", str(out), "--quiet"])
    assert code == 0
    data = json.loads((out / "summary.json").read_text())
    problem, lam, _ = load_plan_file(out / f"plan_{INVERSE}.npz")
    return out, data, problem, lam


class _Spot:
    """MuJoCo's SPOT model with its constraints off (contacts, limits: the dynamics alone) and
    the states of a plan built from it (module docstring)."""

    def __init__(self, problem, lam):
        robot = problem.system.model
        self.model = robot.mujoco_model(target=problem.y_d)
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self.data = mujoco.MjData(self.model)
        self.problem, self.lam = problem, np.asarray(lam, dtype=float)
        joint = self.model.joint
        self.base = np.array([joint(n).dofadr[0] for n in ("base_x", "base_y", "phi")])
        self.arm = np.array([joint(n).dofadr[0] for n in ("theta1", "theta2", "theta3")])
        self.phi_q = joint("phi").qposadr[0]
        self.arm_q = np.array([joint(n).qposadr[0] for n in ("theta1", "theta2", "theta3")])
        self.root = self.model.body("base").id
        self.L = float(robot.momentum[0])  # a3, about the centre of mass

    def qpos(self, phi: float, theta: np.ndarray) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[self.phi_q], q[self.arm_q] = phi, theta
        return q

    def _momentum(self, qvel: np.ndarray) -> np.ndarray:
        """(p_x, p_y, L_z) of the robot at the position in ``data`` and velocity ``qvel``."""
        m, d = self.model, self.data
        d.qvel[:] = qvel
        mujoco.mj_comVel(m, d)
        mujoco.mj_subtreeVel(m, d)
        mass = m.body_subtreemass[self.root]
        return np.array([*(mass * d.subtree_linvel[self.root, :2]),
                         d.subtree_angmom[self.root, 2]])

    def base_velocity(self, qpos: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        """The base's (x', y', φ') that give the robot p = 0 and L_z = a3 (momentum linear in
        the velocity)."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        mujoco.mj_fwdPosition(m, d)
        arm_only = np.zeros(m.nv)
        arm_only[self.arm] = theta_dot
        b = self._momentum(arm_only)
        A = np.empty((3, 3))
        for i, dof in enumerate(self.base):
            unit = np.zeros(m.nv)
            unit[dof] = 1.0
            A[:, i] = self._momentum(unit)
        return np.linalg.solve(A, np.array([0.0, 0.0, self.L]) - b)

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(φ, θ) (K, 4) at ``t``: θ' = u(t), φ' from the momentum, integrated to 1e-12."""
        m = self.problem.system.m

        def rhs(time, z):
            u = self.problem.basis.controls(self.lam, np.array([time]), m)[0]
            return np.concatenate([[self.base_velocity(self.qpos(z[0], z[1:]), u)[2]], u])

        x0 = np.asarray(self.problem.x0, dtype=float)
        sol = solve_ivp(rhs, (0.0, self.problem.T), x0, method="DOP853", t_eval=t,
                        rtol=1e-12, atol=1e-13)
        assert sol.success
        return sol.y.T

    def torques(self, t: np.ndarray) -> np.ndarray:
        """τ (K, 3) by ``mj_inverse`` along the plan (module docstring)."""
        m, d = self.model, self.data
        x = self.states(t)
        u = self.problem.basis.controls(self.lam, t, self.problem.system.m)
        udot = self.problem.basis.control_rates(self.lam, t, self.problem.system.m)
        tau = np.empty((t.size, 3))
        for k in range(t.size):
            qpos = self.qpos(x[k, 0], x[k, 1:])
            qvel = np.zeros(m.nv)
            qvel[self.arm] = u[k]
            qvel[self.base] = self.base_velocity(qpos, u[k])

            def inverse(base_acc, k=k, qpos=qpos, qvel=qvel):
                d.qpos[:], d.qvel[:] = qpos, qvel
                d.qacc[:] = 0.0
                d.qacc[self.arm], d.qacc[self.base] = udot[k], base_acc
                mujoco.mj_inverse(m, d)
                return d.qfrc_inverse.copy()

            free = inverse(np.zeros(3))  # affine in the base's acceleration
            B = np.column_stack([inverse(e)[self.base] - free[self.base] for e in np.eye(3)])
            acc = np.linalg.solve(B, -free[self.base])  # the base unforced
            tau[k] = inverse(acc)[self.arm]
        return tau, x


@pytest.fixture(scope="module")
def mujoco_torques(spot_plan):
    """τ by mj_inverse on the 2001 instants of the check, and the states built here."""
    _, _, problem, lam = spot_plan
    t = np.linspace(0.0, problem.T, 2001)
    tau, x = _Spot(problem, lam).torques(t)
    return t, tau, x


def test_states_built_here_are_the_plans(spot_plan, mujoco_torques):
    """The base angle integrated here from MuJoCo's momentum ends where the plan does (so the
    torques below are those of the plan's motion): the plan file's x(T) to 1e-8 rad."""
    out, _, _, _ = spot_plan
    with np.load(out / f"plan_{INVERSE}.npz", allow_pickle=False) as plan:
        x_T = plan["x"][-1]
    np.testing.assert_allclose(mujoco_torques[2][-1], x_T, rtol=0, atol=1e-8)


def test_plan_reports_the_largest_torque_ratio_mujoco_finds(spot_plan, mujoco_torques):
    """`plan`'s constraints.max_torque_ratio = max_j,t |τ_j|/limit_j with τ from mj_inverse on
    the same 2001 instants. Both are MuJoCo's dynamics of one motion; they differ by the
    states' integration (1e-12 here, DOP853 at T/2000 in gljmpa, whose states end within 1e-8
    rad of the plan's above) times τ's sensitivity, O(1) per radian relative: 1e-6 of the
    ratio is 100× that. The ratio at the reported joint and instant is the maximum too (no
    assertion on which of near ties is picked)."""
    _, data, _, _ = spot_plan
    c = data["results"][0]["constraints"]
    t, tau, _ = mujoco_torques
    ratio = np.abs(tau) / np.array([SPOT_TORQUE[j] for j in ("theta1", "theta2", "theta3")])
    assert c["max_torque_ratio"] == pytest.approx(ratio.max(), rel=1e-6)
    j = ("theta1", "theta2", "theta3").index(c["max_torque_joint"])
    k = int(np.flatnonzero(np.isclose(t, c["max_torque_t"], rtol=0, atol=1e-9))[0])
    assert ratio[k, j] == pytest.approx(ratio.max(), rel=1e-6)
    assert c["max_torque_ratio"] < 1.0  # the example keeps its torques (measured 0.62)
    assert c["violations"] == []


def test_a_torque_above_its_limit_is_a_violation_line_and_asymmetric_bounds(spot_plan,
                                                                            mujoco_torques):
    """A torque range (lo, hi) = (−1, h) on joint 3, h half of its largest positive τ (from
    mj_inverse): the ratio is max τ₃/h = 2 on the upper side (the lower side's |τ|/1 is far
    smaller), a violation line names it and the check (MuJoCo's inverse dynamics; the plan
    was made with the MJCF's own torque limits); the plan's status and ``admissible`` stay as
    they were."""
    from gljmpa.validation.planned_torque import with_torque_check

    _, data, problem, lam = spot_plan
    row = data["results"][0]
    tau3 = mujoco_torques[1][:, 2]
    hi = 0.5 * float(tau3.max())
    assert hi > 0
    c = json.loads(json.dumps(row["constraints"]))
    c["limits"]["torque"] = {"theta3": [-1.0, hi]}

    @dataclasses.dataclass(frozen=True)
    class Result:
        lam: np.ndarray
        constraints: dict

    checked = with_torque_check(problem, Result(lam=lam, constraints=c)).constraints
    assert checked["max_torque_ratio"] == pytest.approx(2.0, rel=1e-6)
    assert checked["max_torque_joint"] == "theta3"
    assert checked["admissible"] is True and checked["status"] == "met"
    assert len(checked["violations"]) == 1
    line = checked["violations"][0]
    assert line.startswith("torque limit theta3: 2 × the limit at t = ")
    assert "(MuJoCo's inverse dynamics)" in line


def test_no_torque_limits_no_ratio(spot_plan):
    """A robot without torque limits (SSRMS's, or limits emptied) has no ratio: None."""
    from gljmpa.models.limits import RobotLimits
    from gljmpa.validation.planned_torque import max_torque_ratio, torque_ratios

    _, _, problem, lam = spot_plan
    assert max_torque_ratio(problem, lam, RobotLimits()) is None
    assert max_torque_ratio(problem, lam, None) is None
    # asymmetric and one-sided bounds, by hand
    ratio = torque_ratios(np.array([[0.5, -2.0, 0.0, -1.0]]), np.array([-4.0, -4.0, -1.0, 0.0]),
                          np.array([1.0, 1.0, 1.0, 2.0]))
    np.testing.assert_array_equal(ratio, [[0.5, 0.5, 0.0, np.inf]])


def test_figure_written_for_a_constrained_plan_and_its_data_are_the_fine_checks(spot_plan,
                                                                                 mujoco_torques):
    """constraints_GLJI_AB.png is written; its curves are the fine check's margins (the same
    instants the JSON's figures come from: their extremes equal the JSON's); the closest
    pair annotated is the pair whose mj_geomDistance, at that instant of the states built
    here, is the smallest of the pairs and the annotated distance (1e-6 m: the states agree
    to 1e-8 rad over links of 0.3 m)."""
    from gljmpa.app.constraint_figures import constraint_series, constraints_figure
    from gljmpa.planner.constrained import fine_check
    from gljmpa.planner.options import PlanOptions

    out, data, problem, lam = spot_plan
    assert (out / f"constraints_{INVERSE}.png").stat().st_size > 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert f"constraints_{INVERSE}.png" in manifest["files"]
    options = dataclasses.replace(PlanOptions(), integrator=data["options"]["integrator"])
    fine = fine_check(problem, lam, options)
    c = problem.constraints
    fig = constraints_figure(constraint_series(problem, lam, options, INVERSE))
    clearance_ax, joints_ax, rates_ax = fig.axes[:3]
    lines = clearance_ax.get_lines()
    np.testing.assert_array_equal(lines[0].get_xdata(), fine.t)
    np.testing.assert_array_equal(lines[0].get_ydata(), (fine.distance + c.clearance).min(1))
    assert list(lines[1].get_ydata()) == [c.clearance, c.clearance]
    for j, line in enumerate(joints_ax.get_lines()[:3]):
        np.testing.assert_array_equal(line.get_ydata(), fine.state[:, j])
    assert list(joints_ax.get_lines()[3].get_ydata()) == [0.0, 0.0]
    for j, line in enumerate(rates_ax.get_lines()[:3]):
        np.testing.assert_array_equal(line.get_ydata(), 1.0 - fine.inputs[:, j])
    assert list(rates_ax.get_lines()[3].get_ydata()) == [1.0, 1.0]
    row = data["results"][0]["constraints"]
    assert min(lines[0].get_ydata()) == pytest.approx(row["min_clearance"], rel=1e-12)
    assert fine.state.min() == pytest.approx(row["joint_margin"], rel=1e-12)
    assert 1.0 - fine.inputs.min() == pytest.approx(row["max_rate_ratio"], rel=1e-12)
    # the closest pair, by MuJoCo's own distance on the states built here
    (tk, dk), = lines[2].get_xydata()
    name = clearance_ax.texts[0].get_text().split(":")[0]
    t, _, x = mujoco_torques
    k = int(np.argmin(np.abs(t - tk)))
    model = problem.system.model.mujoco_model(target=problem.y_d)
    d = mujoco.MjData(model)
    d.qpos[model.joint("phi").qposadr[0]] = x[k, 0]
    d.qpos[[model.joint(f"theta{i}").qposadr[0] for i in (1, 2, 3)]] = x[k, 1:]
    mujoco.mj_kinematics(model, d)
    dist = {}
    for g1, g2 in problem.constraints.source["limits"]["pairs"]:
        b1, b2 = (model.body(model.geom_bodyid[g]).name for g in (g1, g2))
        dist[f"{b1}/{b2}"] = mujoco.mj_geomDistance(model, d, g1, g2, 10.0, None)
    assert name in dist
    assert dist[name] == pytest.approx(dk, abs=1e-6)
    assert dist[name] == pytest.approx(min(dist.values()), abs=1e-6)


def test_no_figure_without_constraints(tmp_path):
    """`--constraints none`: no constraints_*.png, no constraints in the JSON."""
    from gljmpa.app.cli import main

    code = main(["plan", "--model", "spot", "--constraints", "none", "--inverse", INVERSE,
                 "--out", str(tmp_path), "--quiet"])
    assert code == 0
    assert not list(tmp_path.glob("constraints_*.png"))
    assert (tmp_path / "fig3_controls.png").exists()
    data = json.loads((tmp_path / "summary.json").read_text())
    assert "constraints" not in data["results"][0]


def test_the_video_marks_and_names_the_closest_pair(spot_plan, mujoco_torques):
    """A SPOT scene along the plan (states built here): at each sample the pair it names is
    the one with the smallest mj_geomDistance among every pair of geoms in different bodies,
    not parent and child (MuJoCo's default filter, enumerated here), at that distance; the
    caption says it, and the frame differs from the unmarked one by red pixels only."""
    import itertools

    from gljmpa.validation.scene import Scene, SceneRenderer

    _, _, problem, _ = spot_plan
    t_all, _, x_all = mujoco_torques
    every = slice(0, None, 250)
    t, x = t_all[every], x_all[every]
    robot = problem.system.model
    model = robot.mujoco_model(target=problem.y_d)
    qpos = np.column_stack([np.zeros((t.size, 2)), x])  # base_x, base_y, phi, theta1-3
    scene = Scene.of_motion(model, robot, t, qpos, x[:, 0], 320, 240, INVERSE)
    assert scene.closest is not None
    d = mujoco.MjData(model)
    for k in range(t.size):
        d.qpos[:] = 0.0
        d.qpos[model.joint("phi").qposadr[0]] = x[k, 0]
        d.qpos[[model.joint(f"theta{i}").qposadr[0] for i in (1, 2, 3)]] = x[k, 1:]
        mujoco.mj_kinematics(model, d)
        dist = {}
        for g1, g2 in itertools.combinations(range(model.ngeom), 2):
            b1, b2 = int(model.geom_bodyid[g1]), int(model.geom_bodyid[g2])
            if 0 in (b1, b2) or b1 == b2 or model.body_parentid[b1] == b2 \
                    or model.body_parentid[b2] == b1:
                continue
            dist[f"{model.body(b1).name}/{model.body(b2).name}"] = mujoco.mj_geomDistance(
                model, d, g1, g2, 10.0, None)
        named = scene.closest.names[scene.closest.pair[k]]
        assert dist[named] == pytest.approx(min(dist.values()), abs=1e-12)
        assert scene.closest.distance[k] == pytest.approx(dist[named], abs=1e-12)
        assert f"closest: {named} {dist[named]:.3f} m" in scene.caption(float(t[k]))
    when = float(t[np.argmin(scene.closest.distance)])
    marked = SceneRenderer.of_scene(scene)
    plain = SceneRenderer.of_scene(dataclasses.replace(scene, closest=None))
    try:
        a, b = marked.draw(when).astype(int), plain.draw(when).astype(int)
    finally:
        marked.close()
        plain.close()
    changed = np.any(a != b, axis=2)
    assert changed.sum() > 20
    red = a[changed]
    assert np.all(red[:, 0] > red[:, 1]) and np.all(red[:, 0] > red[:, 2])
