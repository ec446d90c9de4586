"""The arm torques that make a free-floating robot follow a planned motion (inverse dynamics).

With q = (q_b, q_a) (base, arm), MuJoCo's mass matrix M and bias forces c, the equations of
motion are M q'' + c = (0, τ): nothing drives the base. Given the planned arm motion
(θ, θ', θ'') and the base angle, the base's velocities follow from the momentum the robot
carries (linear p = (a1, a2), angular a3 about the centre of mass: the base rows of M q' are
the linear momentum and the angular momentum about the base joint's origin O,
L_O = a3 + (c − O) × p), its accelerations from the base rows with zero force,
q_b'' = −M_bb⁻¹ (M_ba θ'' + c_b), and the torque from the arm rows,

    τ = M_ab q_b'' + M_aa θ'' + c_a.

These are the computed-torque equations of :mod:`gljmpa.validation.controller` evaluated on the
plan instead of the measured state. Everything comes from MuJoCo's own model (``mj_fwdPosition``,
``mj_fullM``, ``mj_comVel``, ``mj_rne``), so the torques are the physics' own.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .momentum import dof_indices, qpos_indices
from .reference import ReferenceMotion


def arm_torques(model, robot, reference: ReferenceMotion, momentum: tuple[float, float, float]
                ) -> np.ndarray:
    """τ(t_k) at every node of ``reference``, (K, n_arm).

    Two passes over the nodes call MuJoCo (mass matrices and centre of mass, then bias forces
    at the base velocities the momentum gives); the linear algebra runs batched over nodes.

    Parameters
    ----------
    model : mujoco.MjModel
    robot : RobotModel           names the base, arm and state joints
    reference : ReferenceMotion  the plan's states, rates and accelerations on its grid
    momentum : (a1, a2, a3)      the robot's linear momentum and angular momentum about its
                                 centre of mass
    """
    data = mujoco.MjData(model)
    base = dof_indices(model, robot.base_joints)
    arm = dof_indices(model, robot.arm_joints)
    state = qpos_indices(model, robot.state_joints)
    a1, a2, a3 = (float(v) for v in momentum)
    nodes = reference.t.size
    qpos = np.zeros((nodes, model.nq))  # the base's position does not enter the dynamics
    qpos[:, state] = reference.x
    M = np.zeros((nodes, model.nv, model.nv))
    com = np.empty((nodes, 3))
    for k in range(nodes):
        data.qpos[:] = qpos[k]
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_fullM(model, data, M[k])
        com[k] = data.subtree_com[0]
    M_bb, M_ba = M[:, base][:, :, base], M[:, base][:, :, arm]
    M_ab, M_aa = M[:, arm][:, :, base], M[:, arm][:, :, arm]
    rates, accel = reference.xdot[:, 1:], reference.xddot[:, 1:]
    # base rows of M q' are (p_x, p_y, L_O), L_O = a3 + (c − O) × p about the origin O = 0
    momenta = np.column_stack([np.full(nodes, a1), np.full(nodes, a2),
                               a3 + com[:, 0] * a2 - com[:, 1] * a1])
    qvel = np.zeros((nodes, model.nv))
    qvel[:, arm] = rates
    qvel[:, base] = np.linalg.solve(M_bb, (momenta - np.einsum("kij,kj->ki", M_ba, rates))
                                    [..., None])[..., 0]
    bias = np.empty((nodes, model.nv))
    for k in range(nodes):
        data.qpos[:] = qpos[k]
        data.qvel[:] = qvel[k]
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_rne(model, data, 0, bias[k])  # c(q, q'): Coriolis, centrifugal (no gravity)
    base_accel = -np.linalg.solve(
        M_bb, (np.einsum("kij,kj->ki", M_ba, accel) + bias[:, base])[..., None])[..., 0]
    return (np.einsum("kij,kj->ki", M_ab, base_accel) + np.einsum("kij,kj->ki", M_aa, accel)
            + bias[:, arm])
