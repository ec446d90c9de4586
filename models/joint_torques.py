"""A free-floating robot's joint torques along a plan, with their exact gradients in λ.

The arm's torques τ(t) that make the robot follow θ(t) with its momentum (zero gravity, no
force on the base) are those of the recursive Newton–Euler algorithm (Featherstone, *Rigid Body
Dynamics Algorithms*, 2008, ch. 5 and 9) on the tree MuJoCo compiled, in the base's own frame:

    v_i = X_i v_p + S_i θ'_i,   a_i = X_i a_p + S_i θ''_i + v_i ×ₘ S_i θ'_i
    f_i = I_i a_i + v_i ×_f I_i v_i,   f_p += X_iᵀ f_i,   τ_i = S_iᵀ f_i + armature_i θ''_i  (RNEA)

**The motion.** The reduced model gives θ' = f_θ(x) + u (its drift moves the joints too: f =
M#(x) a, the least-norm velocity with the momentum a; :mod:`~gljmpa.models.floating_kinematics`)
and θ'' = d/dt f_θ(x(t)) + u'. Here f comes from the same tree by the composite-rigid-body
algorithm: I^c_b, the whole robot's inertia about the base's origin in its frame, and the
columns M_b,θ (X_i…ᵀ I^c_i S_i) of the arm's momentum; with c the centre of mass, the angular
momentum about it is A ν = [1, −c×] [I^c_b S_b | M_b,θ] ν restricted to ν = (base rotation
rate, θ'), and f = Aᵀ (A Aᵀ)⁻¹ a_b, a_b the momentum in the base frame (spatial R(q)ᵀ L;
planar a3). d/dt f_θ(x(t)) is a complex step (Squire & Trapp, SIAM Rev. 40, 1998): f_θ(x + i h ẋ)
= f_θ(x) + i h D f_θ(x)[ẋ] + O(h²), exact to round-off for h = 1e-30, and analytic, so the
forward-mode tangents below carry its λ-derivative too (the reduced model's second derivatives,
without writing them). A robot at rest as a whole (zero momentum) has f = 0: θ' = u, θ'' = u'.

**The base** moves with the momentum: its velocity v_b = S_b ν solves S_bᵀ (I^c_b S_b ν + h⁰)
= S_bᵀ (a_b; 0), h⁰ = M_b,θ θ' (the linear momentum is zero, as the reduced model assumes); its
acceleration a_b = S_b α makes the base's wrench vanish, S_bᵀ (f⁰_b + I^c_b S_b α) = 0, f⁰_b
the RNEA's base wrench with a_b = 0. S_b spans the base's motions: all six for a free joint,
rotation about the hinge and translation across it for a planar base. τ is then the RNEA with
(v_b, a_b). MuJoCo's own inverse dynamics gives the same (the tests compare with
:func:`gljmpa.validation.feedforward.arm_torques`), and f the compiled reduced model's drift.

**Gradients.** Every quantity is carried with its derivative in λ (forward-mode
differentiation: a value and its tangent, :class:`Dual`), from x's ∂x/∂λ = Z(t) (the sweep's),
u's P(t), u''s Ṗ(t): the chain rule applied to each operation, exact to round-off.
"""

from __future__ import annotations

import numpy as np

from .floating_kinematics import quat_to_mat
from .rnea_kernel import torques_at_rest


class Dual:
    """A batch of arrays v (K, …) with their tangents t (K, …, s) (None: constant)."""

    __slots__ = ("v", "t")

    def __init__(self, v, t=None):
        v = np.asarray(v)
        self.v, self.t = (v if np.iscomplexobj(v) else v.astype(float, copy=False)), t

    def __getitem__(self, index):
        """The value's entries ``index`` (leading axes only: no Ellipsis) with their tangents."""
        return Dual(self.v[index], None if self.t is None else self.t[index])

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
        # batched matmul throughout (several times faster than einsum on small blocks); the
        # tangent's axis s is moved or folded so that each product is one matmul
        if o.v.ndim == self.v.ndim - 1:  # (K, a, b) @ (K, b)
            t = None if self.t is None else (o.v[:, None, None, :] @ self.t)[:, :, 0, :]
            if o.t is not None:
                t = _tsum(t, self.v @ o.t)
            return Dual((self.v @ o.v[..., None])[..., 0], t)
        t = None  # (K, a, b) @ (K, b, c)
        if self.t is not None:
            t = np.swapaxes(np.swapaxes(self.t, -1, -2) @ o.v[:, None], -1, -2)
        if o.t is not None:
            K, b, c, s = o.t.shape
            t = _tsum(t, (self.v @ o.t.reshape(K, b, c * s)).reshape(K, -1, c, s))
        return Dual(self.v @ o.v, t)

    @property
    def T(self):
        """The transpose of the last two axes (of the value; the tangent's before its own)."""
        return Dual(np.swapaxes(self.v, -1, -2),
                    None if self.t is None else np.swapaxes(self.t, -2, -3))


def _stack(parts: list[Dual]) -> Dual:
    """The Duals ``parts`` (K, a) side by side as columns (K, a, len(parts))."""
    v = np.stack([d.v for d in parts], -1)
    if all(d.t is None for d in parts):
        return Dual(v)
    s = next(d.t.shape[-1] for d in parts if d.t is not None)
    t = np.stack([np.zeros(d.v.shape + (s,), dtype=d.v.dtype) if d.t is None else d.t
                  for d in parts], -2)
    return Dual(v, t)


def _join(a: Dual, b: Dual) -> Dual:
    """[a, b] along the last value axis (before the tangent's)."""
    v = np.concatenate([a.v, b.v], -1)
    if a.t is None and b.t is None:
        return Dual(v)
    s = (a.t if a.t is not None else b.t).shape[-1]
    ta, tb = (np.zeros(d.v.shape + (s,), dtype=v.dtype) if d.t is None else d.t
              for d in (a, b))
    return Dual(v, np.concatenate([ta, tb], -2))


def _bilinear(B: np.ndarray, a: Dual, b: Dual) -> Dual:
    """c_k = Σ_ij B_kij a_i b_j (K, …) of batched vectors a (K, i), b (K, j)."""
    spec = "...ij,ki,kj->k..."
    t = None
    if a.t is not None:
        t = np.einsum("...ij,kis,kj->k...s", B, a.t, b.v)
    if b.t is not None:
        t = _tsum(t, np.einsum("...ij,ki,kjs->k...s", B, a.v, b.t))
    return Dual(np.einsum(spec, B, a.v, b.v), t)


def _quat_forms() -> tuple[np.ndarray, np.ndarray]:
    """(Q (3, 3, 4, 4), E (4, 4, 3)): R(q) = qᵀ Q q / (q·q), the rotation of the quaternion
    q = (w, x, y, z) normalised, and q' = ½ q ⊗ (0, ω) = Σ E_:ij q_i ω_j."""
    Q = np.zeros((3, 3, 4, 4))
    w, x, y, z = range(4)
    for a, b, terms in [(0, 0, [(w, w, 1), (x, x, 1), (y, y, -1), (z, z, -1)]),
                        (1, 1, [(w, w, 1), (x, x, -1), (y, y, 1), (z, z, -1)]),
                        (2, 2, [(w, w, 1), (x, x, -1), (y, y, -1), (z, z, 1)]),
                        (0, 1, [(x, y, 2), (w, z, -2)]), (1, 0, [(x, y, 2), (w, z, 2)]),
                        (0, 2, [(x, z, 2), (w, y, 2)]), (2, 0, [(x, z, 2), (w, y, -2)]),
                        (1, 2, [(y, z, 2), (w, x, -2)]), (2, 1, [(y, z, 2), (w, x, 2)])]:
        for i, j, c in terms:
            Q[a, b, i, j] += c
    E = np.zeros((4, 4, 3))
    for i in range(4):  # E(q) of floating_kinematics._quat_rate, column by column in q
        q = np.eye(4)[i]
        E[:, i, :] = 0.5 * np.array([[-q[1], -q[2], -q[3]], [q[0], -q[3], q[2]],
                                     [q[3], q[0], -q[1]], [-q[2], q[1], q[0]]])
    return Q, E


QUAT_ROTATION, QUAT_RATE = _quat_forms()

#: The complex step h of the drift's time derivative (module docstring): its O(h²) error is
#: below round-off for any rate a plan reaches.
COMPLEX_STEP = 1e-30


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
    out = np.zeros(w.shape[:-1] + (3, 3), dtype=w.dtype)
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    return out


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
    v = np.zeros((K, 6, 6), dtype=np.result_type(Et.v, low.v))
    v[:, :3, :3], v[:, 3:, 3:], v[:, 3:, :3] = Et.v, Et.v, low.v
    t = None
    if Et.t is not None or low.t is not None:
        s = (Et.t if Et.t is not None else low.t).shape[-1]
        t = np.zeros((K, 6, 6, s), dtype=v.dtype)
        if Et.t is not None:
            t[:, :3, :3], t[:, 3:, 3:] = Et.t, Et.t
        if low.t is not None:
            t[:, 3:, :3] = low.t
    return Dual(v, t)


def _cross_motion(v: Dual) -> Dual:
    """[v×ₘ] (K, 6, 6) = [[ω×, 0], [u×, ω×]] of motion vectors v = (ω; u) (K, 6)."""
    def block(x):
        w, u = _skew(x[..., :3]), _skew(x[..., 3:])
        out = np.zeros(x.shape[:-1] + (6, 6), dtype=x.dtype)
        out[..., :3, :3], out[..., 3:, 3:], out[..., 3:, :3] = w, w, u
        return out
    t = None if v.t is None else np.moveaxis(block(np.moveaxis(v.t, -1, 1)), 1, -1)
    return Dual(block(v.v), t)


def at_rest(robot) -> bool:
    """Whether ``robot``'s momentum is zero (its drift vanishes: θ' = u, module docstring)."""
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
        self.at_rest = at_rest(robot)
        momentum = np.asarray(robot.angular_momentum_vector, dtype=float)  # L, world frame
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
        self.mass = float(sum(I[3, 3] for I in self.inertia))
        # the base's motion subspace S_b in its own frame; the momentum a_b of the reduced
        # model in it (spatial: R(q)ᵀ L, per sample; planar: L along the hinge's world axis)
        self.L = momentum
        if self.spatial:
            self.S_b = np.eye(6)
            self.rows = np.eye(3)  # A's rows: L about the centre of mass, base frame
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
            self.rows = a[None, :]
            self.a_b = float((quat_to_mat(m.body_quat[root]) @ a) @ momentum)
        self.rotations = self.rows.shape[0]  # the base's rotation rates in ν
        # the tree as the compiled kernel's arrays (rnea_kernel.torques_at_rest)
        nb = len(self.parent)
        jointed = [i for i in range(nb) if self.joint[i] is not None]
        axis, anchor, S = np.zeros((nb, 3)), np.zeros((nb, 3)), np.zeros((nb, 6))
        for i in jointed:
            axis[i], anchor[i], S[i] = self.axis[i], self.anchor[i], self._S(i)
        self._packed = (np.array(self.parent, dtype=np.int64),
                        np.array([-1 if j is None else j for j in self.joint], dtype=np.int64),
                        np.array(self.rot, dtype=float).reshape(nb, 3, 3),
                        np.array(self.pos, dtype=float).reshape(nb, 3), axis, anchor, S,
                        np.array(self.inertia, dtype=float), np.ascontiguousarray(self.S_b),
                        np.asarray(self.armature, dtype=float))
    def torques(self, xs, Zs, u, du, udot, dudot):
        """(τ (K, c), ∂τ/∂λ (K, c, s) or None) of the joints ``index`` (the protocol's); a
        robot at rest without gradients on the compiled kernel
        (:mod:`~gljmpa.models.rnea_kernel`)."""
        if self.at_rest and Zs is None and du is None and dudot is None:
            tau = torques_at_rest(np.ascontiguousarray(xs[:, self.orientation:], dtype=float),
                                  np.ascontiguousarray(u, dtype=float),
                                  np.ascontiguousarray(udot, dtype=float), *self._packed)
            return tau[:, self.index], None
        tau = self.along(Dual(xs, Zs), Dual(u, du), Dual(udot, dudot))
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

    def _inertias(self, X, columns: bool):
        """(I^c_b (K, 6, 6), M_b,θ (K, 6, n) or None): the whole robot's inertia about the
        base's origin and the momentum of each joint's unit rate with the base held, its frame
        (the composite-rigid-body algorithm: I^c_i of each subtree, the columns X…ᵀ I^c_i S_i
        carried to the base)."""
        nb = len(self.parent)
        K = X[0].v.shape[0]
        Ic = [_c(self.inertia[i + 1], K) for i in range(nb)]
        total = _c(self.inertia[0], K)
        cols = [None] * self.n
        for i in reversed(range(nb)):  # children come after their parents
            if columns and self.joint[i] is not None:
                F, k = Ic[i] @ _c(self._S(i), K), i
                while k >= 0:
                    F, k = X[k].T @ F, self.parent[k]
                cols[self.joint[i]] = F
            up = X[i].T @ Ic[i] @ X[i]
            if self.parent[i] < 0:
                total = total + up
            else:
                Ic[self.parent[i]] = Ic[self.parent[i]] + up
        return total, (_stack(cols) if columns else None)

    def _momentum(self, x: Dual) -> Dual:
        """a_b (K, r) of the states x: the momentum in the base frame (module docstring)."""
        K = x.v.shape[0]
        if not self.spatial:
            return _c(np.array([self.a_b]), K)
        R = _bilinear(QUAT_ROTATION, x[:, :4], x[:, :4])  # qᵀ Q q
        n = _bilinear(np.eye(4), x[:, :4], x[:, :4])  # q·q
        RtL = R.T @ _c(self.L, K)
        t = None if RtL.t is None else (RtL.t * n.v[:, None, None]
                                        - RtL.v[:, :, None] * n.t[:, None, :]) \
            / (n.v ** 2)[:, None, None]
        return Dual(RtL.v / n.v[:, None], t)

    def _drift(self, x: Dual, inertias=None) -> Dual:
        """f (K, r + n) = Aᵀ (A Aᵀ)⁻¹ a_b, the reduced model's drift in ν = (base rotation
        rate, θ') (module docstring); ``inertias`` :meth:`_inertias` of x when known."""
        K = x.v.shape[0]
        if inertias is None:
            inertias = self._inertias(self._transforms(x[:, self.orientation:]), columns=True)
        Ic, M_bt = inertias
        full = _join(Ic @ _c(self.S_b, K), M_bt)  # (K, 6, base + n): the momentum about o_b
        cx = Ic[:, :3, 3:]  # m [c×]
        L_c = full[:, :3, :] - Dual(cx.v / self.mass, None if cx.t is None
                                    else cx.t / self.mass) @ full[:, 3:, :]
        keep = np.r_[np.arange(self.rotations), self.S_b.shape[1] + np.arange(self.n)]
        A = _c(self.rows, K) @ L_c[:, :, keep]
        y = _solve(A @ A.T, self._momentum(x))
        return A.T @ y

    def _state_rate(self, x: Dual, nu: Dual, rate: Dual) -> Dual:
        """ẋ (K, n_x) from the base's velocity ν (its first ``rotations`` entries) and θ'."""
        if self.spatial:
            return _join(_bilinear(QUAT_RATE, x[:, :4], nu[:, :3]), rate)
        return _join(nu[:, :1], rate)

    def along(self, x: Dual, u: Dual, udot: Dual) -> Dual:
        """τ (K, n) and ∂τ/∂λ (K, n, s) of states x (K, n_x), controls u and their rates
        u' (K, n), with their tangents."""
        K = x.v.shape[0]
        theta = x[:, self.orientation:]
        X = self._transforms(theta)
        S_b = _c(self.S_b, K)
        zero = Dual(np.zeros((K, 6)))
        if self.at_rest:  # θ' = u, θ'' = u'; h⁰ = M_b,θ θ', the RNEA's base wrench at rest
            rate, accel = u, udot  # with accelerations θ'
            Ic, _ = self._inertias(X, columns=False)
            M_bb = S_b.T @ Ic @ S_b
            h0, _ = self._rnea(X, zero, zero, Dual(np.zeros_like(rate.v)), rate)
            nu = -_solve(M_bb, S_b.T @ h0)  # zero momentum
        else:
            Ic, M_bt = self._inertias(X, columns=True)
            rate = self._drift(x, (Ic, M_bt))[:, self.rotations:] + u  # θ' = f_θ(x) + u
            M_bb = S_b.T @ Ic @ S_b
            a_b = self._momentum(x)
            h_b = _join(a_b, Dual(np.zeros((K, self.S_b.shape[1] - self.rotations))))
            nu = _solve(M_bb, h_b - S_b.T @ (M_bt @ rate))  # the momentum law
            xdot = self._state_rate(x, nu, rate)
            # θ'' = d/dt f_θ(x(t)) + u', by the complex step (module docstring)
            h = COMPLEX_STEP
            step = Dual(x.v + 1j * h * xdot.v,
                        _tsum(x.t, None if xdot.t is None else 1j * h * xdot.t))
            f = self._drift(step)[:, self.rotations:]
            accel = Dual(f.v.imag / h, None if f.t is None else f.t.imag / h) + udot
        v_b = S_b @ nu
        f0, _ = self._rnea(X, v_b, zero, rate, accel)
        alpha = -_solve(M_bb, S_b.T @ f0)
        _, tau = self._rnea(X, v_b, S_b @ alpha, rate, accel)
        armature = Dual(accel.v * self.armature,  # the rotors' inertia, on MuJoCo's diagonal
                        None if accel.t is None else accel.t * self.armature[None, :, None])
        return tau + armature


def _size(*duals) -> int:
    """The tangents' size s (0 when all are constant)."""
    for d in duals:
        if isinstance(d, Dual) and d.t is not None:
            return d.t.shape[-1]
    return 0
