"""Momenta of the MuJoCo robot, and the initial velocities that give prescribed momenta.

Linear momentum p = (total mass) × (velocity of the centre of mass) and the angular momentum L
about the centre of mass (z component) are MuJoCo's own (``mj_subtreeVel``: ``subtree_linvel``
and ``subtree_angmom`` of the world body, whose subtree is the whole robot).
"""

from __future__ import annotations

import mujoco
import numpy as np


def dof_indices(model, names) -> np.ndarray:
    return np.array([int(model.joint(name).dofadr[0]) for name in names])


def qpos_indices(model, names) -> np.ndarray:
    return np.array([int(model.joint(name).qposadr[0]) for name in names])


def momenta(model, data) -> tuple[np.ndarray, float]:
    """(p_x, p_y) and L_z about the centre of mass at the current qpos, qvel.

    Recomputes positions and velocities (``mj_forward``) first.
    """
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    p = data.subtree_linvel[0, :2] * model.body_subtreemass[0]
    return p.copy(), float(data.subtree_angmom[0, 2])


def initial_velocities(model, robot, qpos: np.ndarray, arm_rates: np.ndarray, a1: float,
                       a2: float, a3: float) -> np.ndarray:
    """qvel with the arm joint rates given and base rates (x', y', φ') solved so that the
    linear momentum is (a1, a2) and the angular momentum about the centre of mass is a3.

    ``model`` is the ``mujoco.MjModel``, ``robot`` the :class:`~gljmpa.models.RobotModel`
    naming its base and arm joints.

    Momenta are linear in qvel at fixed qpos; the map is probed with MuJoCo and solved.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    base, arm = dof_indices(model, robot.base_joints), dof_indices(model, robot.arm_joints)

    def h(qvel: np.ndarray) -> np.ndarray:
        data.qvel[:] = qvel
        p, L = momenta(model, data)
        return np.array([p[0], p[1], L])

    qvel = np.zeros(model.nv)
    qvel[arm] = arm_rates
    offset = h(qvel)
    H = np.empty((3, 3))
    for j, dof in enumerate(base):
        probe = np.zeros(model.nv)
        probe[dof] = 1.0
        H[:, j] = h(probe)
    qvel[base] = np.linalg.solve(H, np.array([a1, a2, a3]) - offset)
    return qvel
