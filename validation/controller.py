"""Computed torque on the underactuated free-floating robot, from MuJoCo's own dynamics.

With q = (q_b, q_a) (base: x, y, φ or a free joint; arm: θ), mass matrix M and bias forces c
(MuJoCo's ``qM`` via ``mj_fullM`` and ``qfrc_bias``), the equations are M q'' + c = (0, τ): the
base is driven by nothing but the arm's reaction. For a desired arm acceleration

    a* = θ''_d + K_d (θ'_d − θ') + K_p (θ_d − θ)

the base rows give q_b'' = −M_bb⁻¹ (M_ba a* + c_b), and the arm rows the torque
τ = M_ab q_b'' + M_aa a* + c_a. It runs as MuJoCo's control callback, so every RK4 stage gets
the torque of its own time and state.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .base_state import joint_dofs, joint_qpos, orientation_size
from .reference import ReferenceMotion


def motor_limits(robot, model) -> np.ndarray:
    """|τ| the motors can apply to each arm joint of ``robot`` in the compiled ``model`` [N m]
    (inf: unlimited): the torque limits the planner reads from the MJCF
    (:func:`gljmpa.models.limits.limits_of`), the smaller side of each range."""
    from gljmpa.models.limits import limits_of

    torque = limits_of(robot, model).torque
    return np.array([min(abs(torque[ref][0]), abs(torque[ref][1])) if ref in torque
                     else np.inf for ref in robot.arm_joints])


def actuator_indices(model, joints) -> np.ndarray:
    """The actuator driving each of ``joints`` (ValueError naming a joint without one)."""
    out = []
    for name in joints:
        jid = int(model.joint(name).id)
        found = [a for a in range(model.nu) if model.actuator_trntype[a]
                 == mujoco.mjtTrn.mjTRN_JOINT and int(model.actuator_trnid[a, 0]) == jid]
        if not found:
            raise ValueError(f"no actuator drives the arm joint {name!r}")
        out.append(found[0])
    return np.array(out)


class ComputedTorque:
    """``mjcb_control`` callback tracking the reference arm motion (the reduced model's state is
    the base's orientation and then the arm joints)."""

    def __init__(self, model, robot, reference: ReferenceMotion, kp: float, kd: float):
        self.reference = reference
        self.kp, self.kd = float(kp), float(kd)
        self.base = joint_dofs(model, robot.base_joints)
        self.arm = joint_dofs(model, robot.arm_joints)
        self.arm_qpos = joint_qpos(model, robot.arm_joints)
        self.first = orientation_size(robot.spatial)  # where θ starts in x
        self.actuators = actuator_indices(model, robot.arm_joints)
        self.M = np.zeros((model.nv, model.nv))

    def torque(self, model, data) -> np.ndarray:
        k = self.reference.index(data.time)
        theta_d = self.reference.x[k, self.first:]
        rate_d = self.reference.xdot[k, self.first:]
        acc_d = self.reference.xddot[k, self.first:]
        acc_a = (acc_d + self.kd * (rate_d - data.qvel[self.arm])
                 + self.kp * (theta_d - data.qpos[self.arm_qpos]))
        mujoco.mj_fullM(model, data, self.M)
        c = data.qfrc_bias
        b, a = self.base, self.arm
        M_bb, M_ba = self.M[np.ix_(b, b)], self.M[np.ix_(b, a)]
        acc_b = -np.linalg.solve(M_bb, M_ba @ acc_a + c[b])
        return self.M[np.ix_(a, b)] @ acc_b + self.M[np.ix_(a, a)] @ acc_a + c[a]

    def __call__(self, model, data) -> None:
        data.ctrl[self.actuators] = self.torque(model, data)
