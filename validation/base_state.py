"""Where a free-floating robot's reduced state sits in MuJoCo, for either kind of base.

A planar base is three joints (slide, slide, hinge): the reduced state x = (φ, θ) is the
hinge's and the arm's qpos. A spatial base is one free joint, qpos (position, unit quaternion
(w, x, y, z)) and qvel (linear velocity in the world frame, angular velocity ω in the base
frame): x = (q, θ) is the free joint's quaternion and the arm's qpos. The base's position is
cyclic (no force or quantity of the reduced model depends on it), so it is set to 0.

The replay records, as a :class:`~gljmpa.validation.replay_result.Replay`'s ``qpos``, the base
joints' and then the arm joints' qpos: planar (x, y, φ, θ…), spatial (x, y, z, q, θ…); the
reduced state is their last ``n`` columns. The output y = k(x) is (orientation, end effector):
planar (φ, x_e, y_e), spatial (rotation vector, x_e, y_e, z_e).

**Base rows of the momentum.** With MuJoCo's ``cdof`` (each dof's motion axis, rotation then
translation, about the centre of mass c of the robot's tree), the kinetic energy's conjugate
momentum of a base dof j is (M q')_j = cdof_j · (L_c, p): every body moves with the base's dofs
alike, so their momenta add up to the robot's spatial momentum about c (angular L_c, linear p).
This serves for any base (slides and a hinge along any axes, or a free joint).
"""

from __future__ import annotations

import numpy as np

from gljmpa.models.joint_addresses import joint_dofs, joint_qpos  # noqa: F401  (re-exported)


def orientation_size(spatial: bool) -> int:
    """Coordinates of the base's orientation at the start of x: 4 (quaternion) or 1 (φ)."""
    return 4 if spatial else 1


def position_size(spatial: bool) -> int:
    """Coordinates of a position, 3 or 2 (a planar robot moves in xy): the base position's qpos
    columns before x in a recorded ``qpos``, and the recorded end effector's and linear
    momentum's."""
    return 3 if spatial else 2


def base_angle(spatial: bool, x: np.ndarray) -> np.ndarray:
    """The base angle φ of states x (K, n), or the angle a spatial base has turned from the
    identity [rad]."""
    if spatial:
        return quaternion_angle(x[:, :4], np.array([1.0, 0.0, 0.0, 0.0]))
    return x[:, 0]


def ee_part(spatial: bool, y: np.ndarray) -> np.ndarray:
    """The end effector in the base frame from outputs y (…, r): y[…, 3:6] or y[…, 1:3]."""
    return y[..., 3:6] if spatial else y[..., 1:3]


def qpos_of_states(model, robot, x: np.ndarray) -> np.ndarray:
    """MuJoCo's qpos (K, nq) of reduced states x (K, n); the base's position 0, the quaternion
    normalised (as MuJoCo's kinematics normalise it)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    qpos = np.zeros((x.shape[0], model.nq))
    arm = joint_qpos(model, robot.arm_joints)
    if robot.spatial:
        free = joint_qpos(model, robot.base_joints)
        q = x[:, :4]
        qpos[:, free[3:7]] = q / np.linalg.norm(q, axis=1, keepdims=True)
        qpos[:, arm] = x[:, 4:]
    else:
        qpos[:, joint_qpos(model, robot.base_joints[2:])] = x[:, :1]
        qpos[:, arm] = x[:, 1:]
    return qpos


def assumed_momentum(robot):
    """The angular momentum a replay of ``robot`` is audited against: a3 (planar), L
    (spatial, (3,))."""
    return robot.angular_momentum_vector if robot.spatial else robot.angular_momentum


def angular_momentum_of(spatial: bool, momentum) -> np.ndarray:
    """The world-frame angular momentum L (3,) of a momentum as a reduced model states it: L
    (spatial, three numbers) or (a3,) (planar, about z)."""
    values = np.atleast_1d(np.asarray(momentum, dtype=float))
    return values.copy() if spatial else np.array([0.0, 0.0, float(values[0])])


def base_rows(model, data, base_dofs: np.ndarray, p: np.ndarray, L: np.ndarray) -> np.ndarray:
    """The base rows of M q' for the momentum (p, L about the centre of mass), world frame, at
    the configuration of ``data`` (``mj_comPos`` done: cdof current); module docstring."""
    return data.cdof[base_dofs] @ np.concatenate([L, p])


def quaternion_angle(qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
    """The angle [rad] of the rotation between unit quaternions (…, 4), in [0, π]: either sign
    of a quaternion is the same rotation. From the relative quaternion q̄a ⊗ qb = (w, v),
    2 atan2(|v|, |w|), accurate at small angles (1 − w² is not)."""
    qa = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    wa, va, wb, vb = qa[..., :1], qa[..., 1:], qb[..., :1], qb[..., 1:]
    w = np.sum(qa * qb, axis=-1)
    v = wa * vb - wb * va - np.cross(va, vb)
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def quaternion_of_rotation_vector(r: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of the rotation vector r (3,) (axis · angle):
    (cos(a/2), sin(a/2)/a · r), a = |r|."""
    r = np.asarray(r, dtype=float)
    angle = float(np.linalg.norm(r))
    return np.array([np.cos(angle / 2), *(0.5 * np.sinc(angle / (2 * np.pi)) * r)])


def orientation_deviation(spatial: bool, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """How far apart the base orientations of states xa, xb (K, n) are [rad]: |φa − φb|, or
    the angle of the rotation between the quaternions."""
    if spatial:
        return quaternion_angle(xa[:, :4], xb[:, :4])
    return np.abs(xa[:, 0] - xb[:, 0])


def orientation_to_target(spatial: bool, x: np.ndarray, y_d: np.ndarray) -> float:
    """How far the base orientation of the state x (n,) is from the target's, y_d[0] (φ_d) or
    y_d[0:3] (a rotation vector) [rad]."""
    if spatial:
        return float(quaternion_angle(x[:4], quaternion_of_rotation_vector(y_d[:3])))
    return float(abs(x[0] - y_d[0]))
