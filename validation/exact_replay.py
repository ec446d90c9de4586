"""The exact replay mode: computed torque with PD feedback at every RK4 stage (callback).

MuJoCo's control callback evaluates :class:`~gljmpa.validation.controller.ComputedTorque` from
the measured state at each of RK4's four stages, so the torque is the one of its own time and
state. It runs Python inside MuJoCo's loop: slow (about 2.5 s for the paper's 20 s at 1 ms), but
independent of the fast mode's precomputed torques and hold, which it checks. The model keeps
the MJCF's constraints as ``options.constraints`` says (:mod:`.replay_constraints`): MuJoCo
clips the motor's torque at its own force and control limits.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from gljmpa.models.robot import RobotModel
from gljmpa.models.spec_names import compile_additions

from .base_state import (
    assumed_momentum,
    ee_part,
    joint_dofs,
    joint_qpos,
    orientation_size,
    position_size,
    qpos_of_states,
)
from .controller import ComputedTorque
from .momentum import initial_velocities, momentum_vectors
from .reference import ReferenceMotion, reference_motion
from .replay_constraints import add_contact_sensor, apply_constraints
from .replay_result import Replay


def _ee_in_base_frame(model, data, robot: RobotModel) -> np.ndarray:
    base = model.body(robot.base_body)
    rel = data.site(robot.ee_site).xpos - data.xpos[base.id]
    R = data.xmat[base.id].reshape(3, 3)
    return (R.T @ rel)[:position_size(robot.spatial)]


def exact_replay(problem, lam: np.ndarray, options, robot, name: str, progress=None) -> Replay:
    """One replay in exact mode (see :func:`gljmpa.validation.replay.replay`)."""
    spatial = robot.spatial
    width = position_size(spatial)  # of positions and linear momenta
    h = options.timestep
    steps = options.steps_for(problem.T)
    every = round(options.record_interval / h)
    spec = robot.mjcf_spec(target=problem.y_d, timestep=h, integrator=options.integrator)
    apply_constraints(spec, robot, options.constraints)
    contacts = add_contact_sensor(spec)
    model = compile_additions(spec, f"the exact replay's MuJoCo model of {robot.system.name}")
    contacts = int(model.sensor(contacts).adr[0])
    reference: ReferenceMotion = reference_motion(problem, lam, h / 2)  # RK4 stages at h/2
    data = mujoco.MjData(model)
    qpos0 = qpos_of_states(model, robot, reference.x[:1])[0]
    qvel0 = initial_velocities(model, robot, qpos0, reference.xdot[0, orientation_size(spatial):],
                               options.linear_momentum, robot.angular_momentum_vector)
    data.qpos[:] = qpos0
    data.qvel[:] = qvel0
    data.time = 0.0
    order = joint_qpos(model, (*robot.base_joints, *robot.arm_joints))
    arm_dofs = joint_dofs(model, robot.arm_joints)
    controller = ComputedTorque(model, robot, reference, options.kp, options.kd)
    actuators = controller.actuators
    count = steps // every + 1
    rec = {"t": np.empty(count), "qpos": np.empty((count, order.size)),
           "ee": np.empty((count, width)), "tau": np.empty((count, actuators.size)),
           "p": np.empty((count, width)), "L": np.empty((count, 3) if spatial else count),
           "qvel": np.empty((count, arm_dofs.size)), "applied": np.empty((count, arm_dofs.size))}
    ncon = np.empty(steps + 1)  # contacts at each step's start (sensors: its first stage)
    plan_idx = np.empty(count, dtype=int)

    def record(j: int) -> None:
        p, L = momentum_vectors(model, data)  # mj_forward: also refreshes ctrl (callback)
        rec["t"][j] = data.time
        rec["qpos"][j] = data.qpos[order]
        rec["ee"][j] = _ee_in_base_frame(model, data, robot)
        rec["tau"][j] = data.ctrl[actuators]
        rec["qvel"][j] = data.qvel[arm_dofs]
        rec["applied"][j] = data.qfrc_actuator[arm_dofs]
        rec["p"][j] = p[:width]
        rec["L"][j] = L if spatial else L[2]
        plan_idx[j] = reference.index(data.time)

    started = time.perf_counter()
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(controller)
    try:
        record(0)
        for j in range(1, count):
            for k in range((j - 1) * every, j * every):
                mujoco.mj_step(model, data)
                ncon[k] = data.sensordata[contacts]
            record(j)
            if progress is not None:
                progress(j / (count - 1))
        ncon[steps] = data.sensordata[contacts]  # record's mj_forward, at T
    finally:
        mujoco.set_mjcb_control(previous)
    if not (np.all(np.isfinite(rec["qpos"])) and np.all(np.isfinite(rec["L"]))):
        raise ValueError(f"{name}: the MuJoCo replay became non-finite; try a smaller "
                         "time step or the RK4 integrator")
    return Replay(
        inverse=name, options=options, a3=assumed_momentum(robot), t=rec["t"], qpos=rec["qpos"],
        ee_base=rec["ee"], torque=rec["tau"], linear_momentum=rec["p"],
        angular_momentum=rec["L"], plan_x=reference.x[plan_idx],
        plan_ee=ee_part(spatial, reference.y[plan_idx]), wall_time=time.perf_counter() - started,
        target=problem.y_d.copy(), spatial=spatial, qvel=rec["qvel"],
        applied_torque=rec["applied"], commanded_torque=rec["tau"].copy(),
        ncon=np.rint(ncon).astype(int))
