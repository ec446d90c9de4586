"""Replays without Python in MuJoCo's loop: torques computed along the plan, run by rollout in C.

The arm torques τ(t) that make the robot follow the plan are computed before the run
(:mod:`gljmpa.validation.feedforward`, every ``record_interval``) and interpolated by a cubic
spline; ``mujoco.rollout`` then integrates all replays at once, in threads, in C.

**The hold.** MuJoCo's RK4 holds the controls over a step, so a torque sampled once per step
is a poor hold: at the step's start it is first order, at its midpoint the position update
RK4 makes (it sees the stage accelerations a₁, a₂, a₃ with weights h²/6) is off by
τ' h³/12 per step, which adds up to 1e-7 rad over the paper's 20 000 steps. Each arm joint
gets instead a constant part c (a motor) and a linear part (an actuator with integrator
dynamics, act' = s, force = act, which RK4 integrates exactly), so that the force at RK4's
four stages is (V − Δ/2, V, V, V + Δ/2) with Δ = τ(t+h) − τ(t) and
V = (τ(t) + 4 τ(t+h/2) + τ(t+h))/6. Then RK4's velocity update h (Σ bᵢ forceᵢ) is h V and its
position update h² (force₁ + 2 force₂)/6 is h² (τ(t) + 2 τ(t+h/2))/6: both what RK4 makes of
the true τ(t), which the exact mode evaluates at every stage. The replay agrees with the exact
mode to 1e-11 rad on the paper's problem.

**Feedback.** Open loop, a plan is only as steady as the motion it makes: along some motions of
a large arm a joint error grows tenfold every few seconds, so an open-loop replay of a minute
drifts off by millimetres whatever its torques' accuracy. The arm therefore also gets the exact
mode's PD feedback, in C, τ_fb = H (k_p (θ_d − θ) + k_d (θ'_d − θ')), with H = M_aa − M_ab
M_bb⁻¹ M_ba the arm's free-floating inertia at x0: like computed torque it asks for a joint
acceleration, and at x0 it is exactly computed torque's. Its state part −H (k_p θ + k_d θ') is
made of fixed tendons along H's eigenvectors c_l (H = Σ λ_l c_l c_lᵀ), each driven by an
actuator of affine bias −λ_l (k_p L_l + k_d L_l') of its length L_l = c_lᵀ θ, which MuJoCo
evaluates at every RK4 stage from that stage's state; its reference part H (k_p θ_d(t) + k_d
θ'_d(t)), a known function of time, is added to τ(t) before the hold.

Recording uses MuJoCo's sensors: the momenta of the world body's subtree (the whole robot)
and the end effector in the base's frame, at every ``record_interval``; for the constraints'
audit also the arm joints' rates (the state), the torque MuJoCo applies at each arm joint
(``jointactuatorfrc``, after the force limits) and the one the actuators ask (the sum of their
``actuatorfrc`` times their moments), and the contacts at every step
(:mod:`gljmpa.validation.replay_constraints`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np
from scipy.interpolate import CubicSpline

from gljmpa.models.spec_names import compile_additions, label, name_of, unique_name

from .base_state import joint_dofs, joint_qpos, orientation_size, position_size, qpos_of_states
from .controller import actuator_indices
from .feedforward import arm_torques
from .momentum import initial_velocities
from .reference import ReferenceMotion, reference_motion
from .replay_constraints import add_contact_sensor, apply_constraints

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
#: Stems of the names of the ramps and the feedback's tendons and actuators (made unique).
RAMP_PREFIX = "gljmpa_ramp_"
PD_PREFIX = "gljmpa_pd_"


@dataclass(frozen=True)
class FastModel:
    """The replay's MuJoCo model: the robot's MJCF with a ramp actuator per arm joint and the
    recording sensors, and where to find them."""

    model: object  # mujoco.MjModel
    motors: np.ndarray  # actuator index of each arm joint's motor
    ramps: np.ndarray  # actuator index of each arm joint's ramp (integrator dynamics)
    feedback: np.ndarray  # actuator index of each feedback tendon's (affine bias; gains unset)
    tendons: np.ndarray  # wrap_prm address of each feedback tendon (its coefficients unset)
    ramp_act: np.ndarray  # their activation indices
    sensors: dict  # name → (address, dimension) in sensordata
    applied: np.ndarray  # sensordata address of each arm joint's applied torque
    forces: np.ndarray  # sensordata address of each motor's, ramp's and feedback's force


def fast_model(robot, target: np.ndarray, timestep: float, integrator: str,
               constraints: str = "auto") -> FastModel:
    """The robot's MJCF, edited with MjSpec: ramp actuators, the feedback's tendons and their
    actuators (coefficients and gains set by :func:`prepare`) and recording sensors added, each
    named uniquely among the MJCF's own names (:mod:`gljmpa.models.spec_names`); the MJCF's
    constraints kept or dropped as ``constraints`` says (:mod:`.replay_constraints`).

    Raises
    ------
    RuntimeError
        MuJoCo rejects the edited model (gljmpa's fault: the robot's MJCF compiled).
    """
    spec = robot.mjcf_spec(target=target, timestep=timestep, integrator=integrator)
    apply_constraints(spec, robot, constraints, joint_level=True)
    joints = [name_of(spec, "joint", ref) for ref in robot.arm_joints]  # mjcf_spec named them
    ramp_names, pd_names, tendon_names = [], [], []
    for joint in joints:
        ramp = spec.add_actuator(name=unique_name(spec, "actuator", RAMP_PREFIX + joint),
                                 target=joint)
        ramp.trntype = mujoco.mjtTrn.mjTRN_JOINT
        ramp.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
        ramp.dynprm[0] = 1.0
        ramp.gainprm[0] = 1.0
        ramp_names.append(ramp.name)
    for i in range(len(joints)):
        tendon = spec.add_tendon(name=unique_name(spec, "tendon", f"{PD_PREFIX}{i}"))
        for joint in joints:
            tendon.wrap_joint(joint, 1.0)
        pd = spec.add_actuator(name=unique_name(spec, "actuator", tendon.name),
                               target=tendon.name)
        pd.trntype = mujoco.mjtTrn.mjTRN_TENDON
        pd.gainprm[0] = 0.0  # force = biasprm · (1, L, L'): the feedback's state part
        pd.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        pd_names.append(pd.name)
        tendon_names.append(tendon.name)
    base = name_of(spec, "body", robot.base_body)  # the frame of the end effector's sensor
    wanted = {"linvel": (mujoco.mjtSensor.mjSENS_SUBTREELINVEL, mujoco.mjtObj.mjOBJ_BODY,
                         "world", None),
              "angmom": (mujoco.mjtSensor.mjSENS_SUBTREEANGMOM, mujoco.mjtObj.mjOBJ_BODY,
                         "world", None),
              "ee": (mujoco.mjtSensor.mjSENS_FRAMEPOS, mujoco.mjtObj.mjOBJ_SITE, robot.ee_site,
                     base)}
    sensor_names = {}
    for name, (kind, objtype, objname, refname) in wanted.items():
        sensor = spec.add_sensor(name=unique_name(spec, "sensor", "gljmpa_" + name))
        sensor.type, sensor.objtype, sensor.objname = kind, objtype, objname
        if refname is not None:
            sensor.reftype, sensor.refname = mujoco.mjtObj.mjOBJ_XBODY, refname  # the body frame
        sensor_names[name] = sensor.name
    sensor_names["contacts"] = add_contact_sensor(spec)
    applied = []
    for joint in joints:
        sensor = spec.add_sensor(name=unique_name(spec, "sensor", f"gljmpa_applied_{joint}"))
        sensor.type, sensor.objtype = mujoco.mjtSensor.mjSENS_JOINTACTFRC, mujoco.mjtObj.mjOBJ_JOINT
        sensor.objname = joint
        applied.append(sensor.name)
    model = compile_additions(spec, f"the fast replay's MuJoCo model of {robot.system.name}")
    motors = actuator_indices(model, robot.arm_joints)
    forces = []  # one actuatorfrc sensor per motor, ramp and feedback actuator (in that order)
    for a in [*(int(m) for m in motors), *ramp_names, *pd_names]:
        name = name_of(spec, "actuator", a)  # a user's unnamed motor gets a name
        sensor = spec.add_sensor(name=unique_name(spec, "sensor", f"gljmpa_force_{name}"))
        sensor.type, sensor.objtype = (mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                                       mujoco.mjtObj.mjOBJ_ACTUATOR)
        sensor.objname = name
        forces.append(sensor.name)
    model = compile_additions(spec, f"the fast replay's MuJoCo model of {robot.system.name}")
    ramps = np.array([int(model.actuator(name).id) for name in ramp_names])
    feedback = np.array([int(model.actuator(name).id) for name in pd_names])
    tendons = np.array([int(model.tendon_adr[model.tendon(name).id]) for name in tendon_names])
    sensors = {name: (int(model.sensor(full).adr[0]), int(model.sensor(full).dim[0]))
               for name, full in sensor_names.items()}
    return FastModel(model=model, motors=motors, ramps=ramps, feedback=feedback, tendons=tendons,
                     ramp_act=np.array([int(model.actuator_actadr[a]) for a in ramps]),
                     sensors=sensors,
                     applied=np.array([int(model.sensor(n).adr[0]) for n in applied]),
                     forces=np.array([int(model.sensor(n).adr[0]) for n in forces]))


#: The spline of the torques is refined until it reproduces them between its nodes to this
#: fraction of their largest value (or its nodes are every half step).
SPLINE_RTOL = 1e-9


def half_step_torques(model, robot, problem, lam, momentum: tuple, reference: ReferenceMotion,
                      torque: np.ndarray, h: float) -> tuple[np.ndarray, ReferenceMotion]:
    """τ at every half step t = j h/2, (2N + 1, n): a cubic spline through τ on the reference's
    nodes. Its error is estimated from the spline through every other node, checked against
    the nodes in between, divided by 2⁴ (a cubic spline's error goes as the spacing⁴); while it
    exceeds :data:`SPLINE_RTOL` of the largest τ the spacing is cut (to about half, a whole
    number of half steps). Fast motions need close nodes; the paper's problem does with 10 ms;
    at a spacing of one half step τ itself is used. Returns τ and the reference on the grid it
    settled on."""
    halves = round(2 * problem.T / h)  # 2N
    scale = max(float(np.max(np.abs(torque))), 1e-300)
    t, tau = reference.t, torque
    spacing = round((t[1] - t[0]) / (h / 2))  # in half steps
    while spacing > 1:
        if t.size >= 7:
            coarse = CubicSpline(t[::2], tau[::2])(t[1::2])
            if np.max(np.abs(coarse - tau[1::2])) / 16.0 <= SPLINE_RTOL * scale:
                return CubicSpline(t, tau)(np.arange(halves + 1) * (h / 2)), reference
        spacing = max(d for d in range(1, spacing // 2 + 1) if halves % d == 0)
        reference = reference_motion(problem, lam, spacing * h / 2)
        t, tau = reference.t, arm_torques(model, robot, reference, *momentum)
    return tau, reference  # τ itself at every half step


def rk4_hold(tau_half: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The motor parts c (N, n) and ramp slopes s (N, n) of N steps from the torques at every
    half step, ``tau_half`` (2N + 1, n), the ramps starting at 0 (module docstring)."""
    start, middle, end = tau_half[0:-1:2], tau_half[1::2], tau_half[2::2]
    mean = (start + 4.0 * middle + end) / 6.0  # V
    ramp = start - tau_half[0]  # the ramp's activation at each step's start
    return mean - ramp - 0.5 * (end - start), (end - start) / h


@dataclass(frozen=True)
class Prepared:
    """One replay ready to run: its model, initial state, controls and reference."""

    fast: FastModel
    state0: np.ndarray
    control: np.ndarray  # (steps + 1, nu); the last row (the last held) serves only the final
    # sensor reading
    reference: ReferenceMotion
    torque: np.ndarray  # the feedforward torques at the reference's nodes, (K, n)
    order: np.ndarray  # qpos indices of the base and arm joints, in the Replay's order
    spatial: bool  # the base is a free joint
    arm_dofs: np.ndarray  # qvel indices of the arm joints
    moments: np.ndarray  # (n_motors + n_ramps + n_feedback, n_arm): each force's torques


def prepare(problem, lam: np.ndarray, options, robot) -> Prepared:
    """Model, feedforward torques, controls and initial state of one fast replay.

    Raises
    ------
    ValueError
        A torque above ``options.torque_limit`` (the message names the joint and the time).
    """
    h = options.timestep
    steps = options.steps_for(problem.T)
    fast = fast_model(robot, problem.y_d, h, options.integrator, options.constraints)
    model = fast.model
    reference = reference_motion(problem, lam, options.record_interval)
    momentum = options.linear_momentum, robot.angular_momentum_vector  # (p, L)
    torque = arm_torques(model, robot, reference, *momentum)
    tau_half, grid = half_step_torques(model, robot, problem, lam, momentum, reference, torque, h)
    check_torque_limit(tau_half, h / 2, options.torque_limit, robot.arm_joints)
    qpos0 = qpos_of_states(model, robot, reference.x[:1])[0]
    H = arm_inertia(model, robot, qpos0)
    stiffness, directions = np.linalg.eigh(H)
    for l, address in enumerate(fast.tendons):  # tendon l: the length c_lᵀ θ
        model.wrap_prm[address:address + H.shape[0]] = directions[:, l]
    model.actuator_biasprm[fast.feedback, 1] = -options.kp * stiffness
    model.actuator_biasprm[fast.feedback, 2] = -options.kd * stiffness
    first = orientation_size(robot.spatial)  # θ's place in x
    # the feedback's reference part H (k_p θ_d + k_d θ'_d)
    aimed = (options.kp * grid.x[:, first:] + options.kd * grid.xdot[:, first:]) @ H
    if grid.t.size != tau_half.shape[0]:
        aimed = CubicSpline(grid.t, aimed)(np.arange(tau_half.shape[0]) * (h / 2))
    motor, slope = rk4_hold(tau_half + aimed, h)
    control = np.zeros((steps + 1, model.nu))
    control[:steps, fast.motors] = motor
    control[:steps, fast.ramps] = slope
    # the last row serves only the reading at T: the last command held (zeros would read the
    # feedback's bias alone, a pull of θ towards 0, as the force commanded and applied at T)
    control[steps] = control[steps - 1]
    data = mujoco.MjData(model)
    data.qpos[:] = qpos0
    data.qvel[:] = initial_velocities(model, robot, qpos0,
                                      reference.xdot[0, orientation_size(robot.spatial):],
                                      *momentum)
    data.act[:] = 0.0
    state0 = np.empty(mujoco.mj_stateSize(model, _STATE))
    mujoco.mj_getState(model, data, state0, _STATE)
    order = joint_qpos(model, (*robot.base_joints, *robot.arm_joints))
    # the torque at arm joint j of a unit force of each actuator: a motor's gear, a ramp's 1,
    # feedback tendon l's coefficient c_l[j]
    n = H.shape[0]
    moments = np.vstack([np.diag(model.actuator_gear[fast.motors, 0]), np.eye(n),
                         directions.T])
    return Prepared(fast=fast, state0=state0, control=control, reference=reference,
                    torque=torque, order=order, spatial=robot.spatial,
                    arm_dofs=joint_dofs(model, robot.arm_joints), moments=moments)


def arm_inertia(model, robot, qpos0: np.ndarray, data=None) -> np.ndarray:
    """The arm's free-floating inertia H = M_aa − M_ab M_bb⁻¹ M_ba at ``qpos0`` (n_arm, n_arm):
    the joint torques' inertia once the base moves freely (``data``: an ``MjData`` of ``model``
    to work in, else a new one)."""
    data = mujoco.MjData(model) if data is None else data
    data.qpos[:] = qpos0
    mujoco.mj_fwdPosition(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    b, a = joint_dofs(model, robot.base_joints), joint_dofs(model, robot.arm_joints)
    H = M[np.ix_(a, a)] - M[np.ix_(a, b)] @ np.linalg.solve(M[np.ix_(b, b)], M[np.ix_(b, a)])
    return 0.5 * (H + H.T)


def check_torque_limit(tau: np.ndarray, dt: float, limit: float | None, joints) -> None:
    """ValueError when |τ| exceeds ``limit`` [N m] anywhere (``tau`` sampled every ``dt``)."""
    if limit is None:
        return
    worst = np.unravel_index(int(np.argmax(np.abs(tau))), tau.shape)
    peak = float(abs(tau[worst]))
    if peak > limit:
        raise ValueError(f"the plan needs {peak:.4g} N m at joint {label(joints[worst[1]])!r} "
                         f"(t = {worst[0] * dt:.4g} s), above --torque-limit {limit:g} N m")


def run(prepared: list[Prepared], threads: int | None = None) -> list[dict]:
    """Roll every prepared replay out (in ``threads`` threads, default one per core) and
    return, per replay, its recordings every ``record_interval``."""
    if not prepared:
        return []
    groups: dict[int, list[int]] = {}
    for i, p in enumerate(prepared):
        groups.setdefault(p.control.shape[0], []).append(i)
    out: list[dict | None] = [None] * len(prepared)
    for nstep, members in groups.items():
        models = [prepared[i].fast.model for i in members]
        count = threads or min(len(members), os.cpu_count() or 1)
        datas = [mujoco.MjData(models[0]) for _ in range(max(1, count))]
        states, sensors = mujoco.rollout.rollout(
            models, datas, np.stack([prepared[i].state0 for i in members]),
            np.stack([prepared[i].control for i in members]))
        for j, i in enumerate(members):
            out[i] = _recordings(prepared[i], states[j], sensors[j])
    return out


def _recordings(p: Prepared, states: np.ndarray, sensordata: np.ndarray) -> dict:
    """Recordings at the reference's nodes. ``sensordata[k]`` is read at the start of step k,
    at t_k; ``states[k]`` is the state after it, at t_{k+1}."""
    model = p.fast.model
    ref = p.reference
    every = round((ref.t[1] - ref.t[0]) / model.opt.timestep)
    nodes = np.arange(ref.t.size) * every
    qpos_all = np.vstack([p.state0[1:1 + model.nq][None], states[:, 1:1 + model.nq]])
    qpos_all = qpos_all[:, p.order]
    qvel_start = 1 + model.nq  # the state: time, qpos, qvel, …
    qvel = np.vstack([p.state0[None, qvel_start:qvel_start + model.nv],
                      states[nodes[1:] - 1, qvel_start:qvel_start + model.nv]])[:, p.arm_dofs]
    adr = {name: slice(a, a + d) for name, (a, d) in p.fast.sensors.items()}
    total = float(model.body_subtreemass[0])
    readings = sensordata[nodes]
    kept = slice(0, position_size(p.spatial))  # a planar robot's motion is in xy
    return {"qpos": qpos_all[nodes], "t": ref.t.copy(),
            "linear_momentum": readings[:, adr["linvel"]][:, kept] * total,
            "angular_momentum": readings[:, adr["angmom"]][:, slice(0, 3) if p.spatial else 2],
            "ee_base": readings[:, adr["ee"]][:, kept], "torque": p.torque,
            "qvel": qvel, "applied_torque": readings[:, p.fast.applied],
            "commanded_torque": readings[:, p.fast.forces] @ p.moments,
            "ncon": np.rint(sensordata[:, adr["contacts"]][:, 0]).astype(int),
            "finite": bool(np.all(np.isfinite(states)))}
