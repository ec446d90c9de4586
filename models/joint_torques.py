"""A free-floating robot's joint torques along a plan, with their exact gradients in λ.

The arm's torques τ(t) that make the robot follow θ(t) with its momentum (zero gravity, no
force on the base) are those of the recursive Newton–Euler algorithm (Featherstone, *Rigid Body
Dynamics Algorithms*, 2008, ch. 5 and 9) on the tree MuJoCo compiled, in the base's own frame:

    v_i = X_i v_p + S_i θ'_i,   a_i = X_i a_p + S_i θ''_i + v_i ×ₘ S_i θ'_i
    f_i = I_i a_i + v_i ×_f I_i v_i,   f_p += X_iᵀ f_i,   τ_i = S_iᵀ f_i + armature_i θ''_i  (RNEA)

The robot is at rest as a whole (zero momentum: the reduced model's drift is zero, so θ' = u and
θ'' = u' exactly). The base's velocity v_b = S_b ν is the one that keeps the momentum zero,
S_bᵀ (I^c_b S_b ν + h⁰) = 0, I^c_b the whole robot's composite inertia, h⁰ the momentum of the
arm's motion with the base held; its acceleration a_b = S_b α makes the base's wrench vanish,
S_bᵀ (f⁰_b + I^c_b S_b α) = 0, f⁰_b the RNEA's base wrench with a_b = 0. S_b spans the base's
motions: all six for a free joint, rotation about the hinge and translation across it for a
planar base. τ is then the RNEA with (v_b, a_b). MuJoCo's own inverse dynamics gives the same
(the tests compare with :func:`gljmpa.validation.feedforward.arm_torques`).

**Gradients.** Every quantity is carried with its derivative in λ (forward-mode
differentiation: a value and its tangent, :class:`Dual`), from θ's ∂θ/∂λ = Z(t) (the sweep's),
θ' = u's P(t), θ'' = u''s Ṗ(t): the chain rule applied to each operation, exact to round-off.
(With momentum, θ'' holds d/dt of the drift, whose λ-derivative needs the reduced model's second
derivatives: torques are then checked, not planned.)
"""

from __future__ import annotations

import numpy as np

from .floating_kinematics import quat_to_mat


class Dual:
    """A batch of arrays v (K, …) with their tangents t (K, …, s) (None: constant)."""

    __slots__ = ("v", "t")

    def __init__(self, v, t=None):
        self.v, self.t = np.asarray(v, dtype=float), t

    def __add__(self, o):
        o = _dual(o)
        return Dual(self.v + o.v, _tsum(self.t, o.t))

    def __sub__(self, o):
        o = _dual(o)
        return Dual(self.v - o.v, _tsum(self.t, None if o.t is None else -o.t))

    def __neg__(self):
        return Dual(-self.v, None if self.t is None else -self.t)

    def __matmul__(self, o):
        """A batched matrix product (…, a, b) @ (…, b, c) or matrix–vector (…, a, b) @ (…, b)."""
        o = _dual(o)
        vec = o.v.ndim == self.v.ndim - 1
        spec = "kab,kb->ka" if vec else "kab,kbc->kac"
        tspec = ("kabs,kb->kas", "kab,kbs->kas") if vec else ("kabs,kbc->kacs",
                                                              "kab,kbcs->kacs")
        t = None
        if self.t is not None:
            t = np.einsum(tspec[0], self.t, o.v)
        if o.t is not None:
            t = _tsum(t, np.einsum(tspec[1], self.v, o.t))
        return Dual(np.einsum(spec, self.v, o.v), t)

    @property
    def T(self):
        """The transpose of the last two axes (of the value; the tangent's before its own)."""
        return Dual(np.swapaxes(self.v, -1, -2),
                    None if self.t is None else np.swapaxes(self.t, -2, -3))


def _dual(o) -> Dual:
    return o if isinstance(o, Dual) else Dual(o)


def _tsum(a, b):
    return b if a is None else a if b is None else a + b


def _c(a: np.ndarray, K: int) -> Dual:
    """The constant array a, batched K times."""
    a = np.asarray(a, dtype=float)
    return Dual(np.broadcast_to(a, (K, *a.shape)))


def _solve(A: Dual, b: Dual) -> Dual:
    """A⁻¹ b for batched square A (K, d, d) and b (K, d): d(A⁻¹b) = A⁻¹ (db − dA A⁻¹ b)."""
    x = np.linalg.solve(A.v, b.v[..., None])[..., 0]
    rhs = None if b.t is None else b.t
    if A.t is not None:
        rhs = _tsum(rhs, -np.einsum("kabs,kb->kas", A.t, x))
    t = None if rhs is None else np.linalg.solve(A.v, rhs)
    return Dual(x, t)


def _skew(w: np.ndarray) -> np.ndarray:
    """[w×] (…, 3, 3) of w (…, 3)."""
    z = np.zeros(w.shape[:-1])
    return np.stack([np.stack([z, -w[..., 2], w[..., 1]], -1),
                     np.stack([w[..., 2], z, -w[..., 0]], -1),
                     np.stack([-w[..., 1], w[..., 0], z], -1)], -2)


def _axis_rotation(axis: np.ndarray, angle: Dual) -> Dual:
    """R(axis, θ) (K, 3, 3) = I + sin θ [a×] + (1 − cos θ) [a×]² and its tangent."""
    A = _skew(axis)
    A2 = A @ A
    s, c = np.sin(angle.v), np.cos(angle.v)
    R = np.eye(3) + s[:, None, None] * A + (1 - c)[:, None, None] * A2
    t = None
    if angle.t is not None:
        t = (c[:, None, None, None] * A[None, :, :, None]
             + s[:, None, None, None] * A2[None, :, :, None]) * angle.t[:, None, None, :]
    return Dual(R, t)


def _plucker(E: Dual, r: Dual) -> Dual:
    """X (K, 6, 6) from a parent's coordinates to a child's: E the child's axes in the parent
    (columns), r its origin there; X = [[Eᵀ, 0], [−Eᵀ [r×], Eᵀ]] (motion vectors (ω; v))."""
    Et = E.T
    rx = Dual(_skew(r.v), None if r.t is None else np.moveaxis(_skew(np.moveaxis(r.t, -1, 1)),
                                                                1, -1))
    low = -(Et @ rx)
    K = E.v.shape[0]
    v = np.zeros((K, 6, 6))
    v[:, :3, :3], v[:, 3:, 3:], v[:, 3:, :3] = Et.v, Et.v, low.v
    t = None
    if Et.t is not None or low.t is not None:
        s = (Et.t if Et.t is not None else low.t).shape[-1]
        t = np.zeros((K, 6, 6, s))
        if Et.t is not None:
            t[:, :3, :3], t[:, 3:, 3:] = Et.t, Et.t
        if low.t is not None:
            t[:, 3:, :3] = low.t
    return Dual(v, t)


def _cross_motion(v: Dual) -> Dual:
    """[v×ₘ] (K, 6, 6) = [[ω×, 0], [u×, ω×]] of motion vectors v = (ω; u) (K, 6)."""
    def block(x):
        w, u = _skew(x[..., :3]), _skew(x[..., 3:])
        out = np.zeros(x.shape[:-1] + (6, 6))
        out[..., :3, :3], out[..., 3:, 3:], out[..., 3:, :3] = w, w, u
        return out
    t = None if v.t is None else np.moveaxis(block(np.moveaxis(v.t, -1, 1)), 1, -1)
    return Dual(block(v.v), t)


def at_rest(robot) -> bool:
    """Whether ``robot``'s momentum is zero (its torques can be planned: module docstring)."""
    return not np.any(np.asarray(robot.angular_momentum_vector, dtype=float))


class JointTorques:
    """τ(t) and ∂τ/∂λ of ``robot``'s arm joints (module docstring), from its compiled MuJoCo
    model ``mj_model`` (one hinge per moving arm body; bodies without joints are welded), for
    the arm joints ``index`` (positions in ``robot.arm_joints``; the
    :class:`~gljmpa.planner.constraints.TorqueFunction` of their torque rows)."""

    def __init__(self, robot, mj_model, index=None):
        import mujoco

        from .joint_addresses import joint_dofs

        m = mj_model
        self.spatial = bool(robot.spatial)
        self.n = len(robot.arm_joints)
        if not at_rest(robot):
            raise ValueError("torque limits are planned for a robot at rest (zero momentum)")
        self.index = np.arange(self.n) if index is None else np.asarray(index, dtype=int)
        self.orientation = 4 if self.spatial else 1  # x = (base orientation, θ)
        root = int(m.body(robot.base_body).id)
        arm_ids = [int(m.joint(ref).id) for ref in robot.arm_joints]
        self.armature = m.dof_armature[joint_dofs(m, robot.arm_joints)].copy()
        # the bodies of the robot below the base, parents first (MuJoCo orders them so)
        bodies = [b for b in range(root + 1, m.nbody) if self._below(m, b, root)]
        self.parent, self.pos, self.rot, self.joint, self.axis, self.anchor = \
            [], [], [], [], [], []
        index = {root: -1}
        for b in bodies:
            jnts = [j for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])]
            if len(jnts) > 1 or (jnts and int(m.jnt_type[jnts[0]]) != mujoco.mjtJoint.mjJNT_HINGE):
                raise ValueError(f"torque limits are planned for arms of one hinge per body; "
                                 f"body {m.body(b).name or b} has another joint")
            index[b] = len(self.parent)
            self.parent.append(index[int(m.body_parentid[b])])
            self.pos.append(m.body_pos[b].copy())
            self.rot.append(quat_to_mat(m.body_quat[b]))
            j = jnts[0] if jnts else None
            self.joint.append(arm_ids.index(j) if j is not None else None)
            self.axis.append(m.jnt_axis[j].copy() if j is not None else None)
            self.anchor.append(m.jnt_pos[j].copy() if j is not None else None)
        self.inertia = [self._spatial_inertia(m, b) for b in [root, *bodies]]
        # the base's motion subspace S_b in its own frame
        if self.spatial:
            self.S_b = np.eye(6)
        else:
            hinge = [j for j in robot.base_joints if int(m.joint(j).type[0])
                     == mujoco.mjtJoint.mjJNT_HINGE]
            a = m.jnt_axis[int(m.joint(hinge[0]).id)].copy()
            a = a / np.linalg.norm(a)
            e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(a, e1)
            self.S_b = np.zeros((6, 3))
            self.S_b[:3, 0], self.S_b[3:, 1], self.S_b[3:, 2] = a, e1, e2

    def torques(self, xs, Zs, u, du, udot, dudot):
        """(τ (K, c), ∂τ/∂λ (K, c, s) or None) of the joints ``index`` (the protocol's)."""
        o = self.orientation
        tau = self.along(Dual(xs[:, o:], None if Zs is None else Zs[:, o:, :]),
                         Dual(u, du), Dual(udot, dudot))
        return tau.v[:, self.index], None if tau.t is None else tau.t[:, self.index]

    @staticmethod
    def _below(m, b: int, root: int) -> bool:
        while b > root:
            b = int(m.body_parentid[b])
        return b == root

    @staticmethod
    def _spatial_inertia(m, b: int) -> np.ndarray:
        """I (6, 6) of body b about its origin in its frame: [[Ī + m c×c×ᵀ, m c×], [m c×ᵀ, m]]."""
        R = quat_to_mat(m.body_iquat[b])
        Ic = R @ np.diag(m.body_inertia[b]) @ R.T
        c = _skew(m.body_ipos[b])
        mass = float(m.body_mass[b])
        out = np.zeros((6, 6))
        out[:3, :3] = Ic + mass * c @ c.T
        out[:3, 3:], out[3:, :3], out[3:, 3:] = mass * c, mass * c.T, mass * np.eye(3)
        return out

    def _transforms(self, theta: Dual) -> list[Dual]:
        """X_i (K, 6, 6) of every body from its parent's frame (module docstring)."""
        K = theta.v.shape[0]
        out = []
        for i in range(len(self.parent)):
            E0, r0 = _c(self.rot[i], K), _c(self.pos[i], K)
            if self.joint[i] is None:
                out.append(_plucker(E0, r0))
                continue
            j = self.joint[i]
            angle = Dual(theta.v[:, j], None if theta.t is None else theta.t[:, j])
            Rj = _axis_rotation(self.axis[i], angle)
            p = self.anchor[i]
            E = E0 @ Rj  # the child's axes in the parent's
            # origin: r0 + E0 (p − R(a, θ) p)
            shift = _c(p, K) - Rj @ _c(p, K)
            out.append(_plucker(E, r0 + E0 @ shift))
        return out

    def _S(self, i: int) -> np.ndarray:
        """S_i (6,) of body i's hinge in its frame: (a; p × a)."""
        a, p = self.axis[i], self.anchor[i]
        return np.concatenate([a, np.cross(p, a)])

    def _rnea(self, X, v_b: Dual, a_b: Dual, rate: Dual, accel: Dual):
        """(base wrench (K, 6), τ (K, n) without armature) of (RNEA) with base twist v_b and
        acceleration a_b, joint rates and accelerations (K, n)."""
        nb = len(self.parent)
        v, a, f = [None] * nb, [None] * nb, [None] * nb
        K = v_b.v.shape[0]
        f_b = self._inertial(_c(self.inertia[0], K), a_b, v_b)
        for i in range(nb):
            vp = v_b if self.parent[i] < 0 else v[self.parent[i]]
            ap = a_b if self.parent[i] < 0 else a[self.parent[i]]
            vi, ai = X[i] @ vp, X[i] @ ap
            if self.joint[i] is not None:
                S = self._S(i)
                j = self.joint[i]
                Sq = self._column(S, rate, j)
                vi = vi + Sq
                ai = ai + self._column(S, accel, j) + _cross_motion(vi) @ Sq
            v[i], a[i] = vi, ai
            f[i] = self._inertial(_c(self.inertia[i + 1], K), ai, vi)
        tau_v = np.zeros((v_b.v.shape[0], self.n))
        s = _size(v_b, a_b, rate, accel, *X)
        tau_t = np.zeros((v_b.v.shape[0], self.n, s)) if s else None
        for i in reversed(range(nb)):
            if self.joint[i] is not None:
                S = self._S(i)
                tau_v[:, self.joint[i]] = f[i].v @ S
                if tau_t is not None and f[i].t is not None:
                    tau_t[:, self.joint[i]] = np.einsum("kas,a->ks", f[i].t, S)
            up = X[i].T @ f[i]
            if self.parent[i] < 0:
                f_b = f_b + up
            else:
                f[self.parent[i]] = f[self.parent[i]] + up
        return f_b, Dual(tau_v, tau_t)

    @staticmethod
    def _column(S: np.ndarray, x: Dual, j: int) -> Dual:
        """S x_j (K, 6)."""
        return Dual(np.outer(x.v[:, j], S),
                    None if x.t is None else np.einsum("a,ks->kas", S, x.t[:, j]))

    @staticmethod
    def _inertial(I: Dual, a: Dual, v: Dual) -> Dual:
        """I a + v ×_f I v, with v ×_f = −(v ×ₘ)ᵀ."""
        Iv = I @ v
        return I @ a - _cross_motion(v).T @ Iv

    def _composite(self, X) -> Dual:
        """I^c_b (K, 6, 6): the whole robot's inertia about the base's origin, its frame."""
        nb = len(self.parent)
        K = X[0].v.shape[0]
        Ic = [_c(self.inertia[i + 1], K) for i in range(nb)]
        total = _c(self.inertia[0], K)
        for i in reversed(range(nb)):
            up = X[i].T @ Ic[i] @ X[i]
            if self.parent[i] < 0:
                total = total + up
            else:
                Ic[self.parent[i]] = Ic[self.parent[i]] + up
        return total

    def along(self, theta: Dual, rate: Dual, accel: Dual) -> Dual:
        """τ (K, n) and ∂τ/∂λ (K, n, s) of joint angles, rates and accelerations (K, n) with
        their tangents."""
        K = theta.v.shape[0]
        X = self._transforms(theta)
        Ic = self._composite(X)
        S_b = self.S_b
        M_bb = _c(S_b.T, K) @ Ic @ _c(S_b, K)
        zero = Dual(np.zeros((K, 6)))
        # the momentum of the arm's motion with the base held (the RNEA's velocity pass gives
        # it as the base wrench of I v summed; computed directly here)
        # h⁰ = M_b,θ θ': the RNEA's base wrench at rest with accelerations θ' (M times them)
        h0, _ = self._rnea(X, zero, zero, Dual(np.zeros_like(rate.v)), rate)
        nu = -_solve(M_bb, _c(S_b.T, K) @ h0)  # zero momentum
        v_b = _c(S_b, K) @ nu
        f0, _ = self._rnea(X, v_b, zero, rate, accel)
        alpha = -_solve(M_bb, _c(S_b.T, K) @ f0)
        _, tau = self._rnea(X, v_b, _c(S_b, K) @ alpha, rate, accel)
        armature = Dual(accel.v * self.armature,  # the rotors' inertia, on MuJoCo's diagonal
                        None if accel.t is None else accel.t * self.armature[None, :, None])
        return tau + armature


def _size(*duals) -> int:
    """The tangents' size s (0 when all are constant)."""
    for d in duals:
        if isinstance(d, Dual) and d.t is not None:
            return d.t.shape[-1]
    return 0
