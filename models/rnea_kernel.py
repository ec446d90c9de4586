"""The joint torques of a free-floating robot at rest as a whole, compiled: no gradients.

The same recursions as :mod:`gljmpa.models.joint_torques` (Featherstone's RNEA and composite
inertias on the tree MuJoCo compiled, in the base's frame), for the case its module docstring
calls *at rest* (zero momentum: θ' = u, θ'' = u') and without the λ-derivatives: a plan's final
check of its torque rows at 2001 instants, where the batched arrays of
:class:`~gljmpa.models.joint_torques.Dual` spend most of their time on 6 × 6 products of
numpy's per-matrix overhead (a replan's time, :mod:`gljmpa.validation.replanning`). Per
instant, with X_i the body's transform from its parent (its hinge at θ):

    I^c_b = Σ X…ᵀ I_i X…            M_bb = S_bᵀ I^c_b S_b
    h⁰ = RNEA(v_b = 0, a_b = 0, θ' = 0, θ'' = u)'s base wrench     ν = −M_bb⁻¹ S_bᵀ h⁰
    f⁰ = RNEA(S_b ν, 0, u, u')'s base wrench                        α = −M_bb⁻¹ S_bᵀ f⁰
    τ = RNEA(S_b ν, S_b α, u, u')'s joint torques + armature u'

The tree is data (one kernel for every robot, compiled once and cached by numba).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _mv(M, v, out):
    """out = M v (small dense loops: numba's ``@`` calls BLAS, slow at 6 × 6)."""
    for r in range(M.shape[0]):
        acc = 0.0
        for c in range(M.shape[1]):
            acc += M[r, c] * v[c]
        out[r] = acc


@numba.njit(cache=True, nogil=True)
def _mtv(M, v, out):
    """out = Mᵀ v."""
    for c in range(M.shape[1]):
        acc = 0.0
        for r in range(M.shape[0]):
            acc += M[r, c] * v[r]
        out[c] = acc


@numba.njit(cache=True, nogil=True)
def _cross_motion_add(v, w, out):
    """out += v ×ₘ w of motion vectors (ω; u): (ω × w_ω; u × w_ω + ω × w_u)."""
    out[0] += v[1] * w[2] - v[2] * w[1]
    out[1] += v[2] * w[0] - v[0] * w[2]
    out[2] += v[0] * w[1] - v[1] * w[0]
    out[3] += v[4] * w[2] - v[5] * w[1] + v[1] * w[5] - v[2] * w[4]
    out[4] += v[5] * w[0] - v[3] * w[2] + v[2] * w[3] - v[0] * w[5]
    out[5] += v[3] * w[1] - v[4] * w[0] + v[0] * w[4] - v[1] * w[3]


@numba.njit(cache=True, nogil=True)
def _cross_force_add(v, f, out):
    """out += v ×_f f = −(v ×ₘ)ᵀ f of a motion v = (ω; u), a force f = (n; f):
    (ω × n + u × f; ω × f)."""
    out[0] += v[1] * f[2] - v[2] * f[1] + v[4] * f[5] - v[5] * f[4]
    out[1] += v[2] * f[0] - v[0] * f[2] + v[5] * f[3] - v[3] * f[5]
    out[2] += v[0] * f[1] - v[1] * f[0] + v[3] * f[4] - v[4] * f[3]
    out[3] += v[1] * f[5] - v[2] * f[4]
    out[4] += v[2] * f[3] - v[0] * f[5]
    out[5] += v[0] * f[4] - v[1] * f[3]


@numba.njit(cache=True, nogil=True)
def _transforms(theta, joint, E0, r0, axis, anchor, X):
    """X_i (nb, 6, 6) = [[Eᵀ, 0], [−Eᵀ [r×], Eᵀ]], E = E0 R(a, θ), r = r0 + E0 (p − R p),
    R(a, θ) = I + sin θ [a×] + (1 − cos θ) [a×]²."""
    R = np.empty((3, 3))
    E = np.empty((3, 3))
    r = np.empty(3)
    q = np.empty(3)
    for i in range(joint.size):
        j = joint[i]
        if j >= 0:
            a, p = axis[i], anchor[i]
            s, c = np.sin(theta[j]), np.cos(theta[j])
            for m in range(3):
                for n in range(3):
                    R[m, n] = (1.0 - c) * a[m] * a[n]
                R[m, m] += c  # [a×]² = a aᵀ − I for a unit axis
            R[0, 1] -= s * a[2]
            R[0, 2] += s * a[1]
            R[1, 0] += s * a[2]
            R[1, 2] -= s * a[0]
            R[2, 0] -= s * a[1]
            R[2, 1] += s * a[0]
            for m in range(3):
                q[m] = p[m] - (R[m, 0] * p[0] + R[m, 1] * p[1] + R[m, 2] * p[2])
            for m in range(3):
                r[m] = r0[i, m] + E0[i, m, 0] * q[0] + E0[i, m, 1] * q[1] + E0[i, m, 2] * q[2]
                for n in range(3):
                    E[m, n] = E0[i, m, 0] * R[0, n] + E0[i, m, 1] * R[1, n] \
                        + E0[i, m, 2] * R[2, n]
        else:
            E[:, :] = E0[i]
            r[:] = r0[i]
        X[i, :, :] = 0.0
        for m in range(3):
            for n in range(3):
                X[i, m, n] = E[n, m]
                X[i, 3 + m, 3 + n] = E[n, m]
        # −Eᵀ [r×]: row m is −(E[:, m] × r)ᵀ... entry (m, n) = −Σ_l E[l, m] [r×]_{l n}
        for m in range(3):
            e0, e1, e2 = E[0, m], E[1, m], E[2, m]
            X[i, 3 + m, 0] = -(e1 * r[2] - e2 * r[1])
            X[i, 3 + m, 1] = -(e2 * r[0] - e0 * r[2])
            X[i, 3 + m, 2] = -(e0 * r[1] - e1 * r[0])


@numba.njit(cache=True, nogil=True)
def _rnea(X, parent, joint, S, inertia, v_b, a_b, rate, accel, tau, v, a, f, work):
    """(RNEA) of :mod:`gljmpa.models.joint_torques` with base twist v_b and acceleration a_b:
    the base wrench (returned), τ without armature (into ``tau``); v, a, f (nb, 6) and work
    (6,) are scratch."""
    nb = joint.size
    f_b = np.empty(6)
    _mv(inertia[0], a_b, f_b)
    _mv(inertia[0], v_b, work)
    _cross_force_add(v_b, work, f_b)
    for i in range(nb):
        vp = v_b if parent[i] < 0 else v[parent[i]]
        ap = a_b if parent[i] < 0 else a[parent[i]]
        _mv(X[i], vp, v[i])
        _mv(X[i], ap, a[i])
        j = joint[i]
        if j >= 0:
            for m in range(6):
                v[i, m] += S[i, m] * rate[j]
                a[i, m] += S[i, m] * accel[j]
                work[m] = S[i, m] * rate[j]
            _cross_motion_add(v[i], work, a[i])
        _mv(inertia[i + 1], a[i], f[i])
        _mv(inertia[i + 1], v[i], work)
        _cross_force_add(v[i], work, f[i])
    for i in range(nb - 1, -1, -1):
        j = joint[i]
        if j >= 0:
            acc = 0.0
            for m in range(6):
                acc += S[i, m] * f[i, m]
            tau[j] = acc
        _mtv(X[i], f[i], work)
        target = f_b if parent[i] < 0 else f[parent[i]]
        for m in range(6):
            target[m] += work[m]
    return f_b


@numba.njit(cache=True, nogil=True)
def _base_motion(L, S_b, wrench, out):
    """out = S_b (−M_bb⁻¹ S_bᵀ w), the base's motion that cancels S_bᵀ w, with M_bb = L Lᵀ
    (its Cholesky factor, :func:`_cholesky`)."""
    nbase = S_b.shape[1]
    y = np.empty(nbase)
    for r in range(nbase):  # S_bᵀ w, then L y = ·
        acc = 0.0
        for m in range(6):
            acc += S_b[m, r] * wrench[m]
        for c in range(r):
            acc -= L[r, c] * y[c]
        y[r] = acc / L[r, r]
    for r in range(nbase - 1, -1, -1):  # Lᵀ z = y
        acc = y[r]
        for c in range(r + 1, nbase):
            acc -= L[c, r] * y[c]
        y[r] = acc / L[r, r]
    for m in range(6):
        acc = 0.0
        for r in range(nbase):
            acc -= S_b[m, r] * y[r]
        out[m] = acc


@numba.njit(cache=True, nogil=True)
def _cholesky(total, S_b, L):
    """L, the Cholesky factor of M_bb = S_bᵀ I^c_b S_b (symmetric positive definite: the
    robot's inertia in the base's motions)."""
    nbase = S_b.shape[1]
    IS = np.empty((6, nbase))
    for m in range(6):
        for c in range(nbase):
            acc = 0.0
            for l in range(6):
                acc += total[m, l] * S_b[l, c]
            IS[m, c] = acc
    for r in range(nbase):
        for c in range(r + 1):
            acc = 0.0
            for m in range(6):
                acc += S_b[m, r] * IS[m, c]
            for l in range(c):
                acc -= L[r, l] * L[c, l]
            L[r, c] = np.sqrt(acc) if r == c else acc / L[c, c]


@numba.njit(cache=True, nogil=True)
def torques_at_rest(theta, u, udot, parent, joint, E0, r0, axis, anchor, S, inertia, S_b,
                    armature):
    """τ (K, n) of the joint angles θ, rates u and accelerations u' (K, n) (module docstring).
    The tree: per body its parent's index (−1: the base), its joint (−1: welded), E0 and r0
    its frame in its parent's at θ = 0, the hinge's axis and anchor, S_i = (a; p × a); the
    spatial inertias (base first) about each origin; S_b the base's motion subspace."""
    K, n = u.shape
    nb = joint.size
    X = np.zeros((nb, 6, 6))
    out = np.empty((K, n))
    tau = np.zeros(n)
    zero_rate = np.zeros(n)
    zero = np.zeros(6)
    v, a, f = np.zeros((nb, 6)), np.zeros((nb, 6)), np.zeros((nb, 6))
    work = np.zeros(6)
    Ic = np.empty((nb, 6, 6))
    total = np.empty((6, 6))
    XtI = np.empty((6, 6))
    L = np.zeros((S_b.shape[1], S_b.shape[1]))
    v_b, a_b = np.empty(6), np.empty(6)
    for k in range(K):
        _transforms(theta[k], joint, E0, r0, axis, anchor, X)
        total[:, :] = inertia[0]
        Ic[:, :, :] = inertia[1:]
        for i in range(nb - 1, -1, -1):  # children come after their parents: X_iᵀ I^c_i X_i
            for r in range(6):
                for c in range(6):
                    acc = 0.0
                    for m in range(6):
                        acc += X[i, m, r] * Ic[i, m, c]
                    XtI[r, c] = acc
            target = total if parent[i] < 0 else Ic[parent[i]]
            for r in range(6):
                for c in range(6):
                    acc = 0.0
                    for m in range(6):
                        acc += XtI[r, m] * X[i, m, c]
                    target[r, c] += acc
        _cholesky(total, S_b, L)
        h0 = _rnea(X, parent, joint, S, inertia, zero, zero, zero_rate, u[k], tau, v, a, f,
                   work)
        _base_motion(L, S_b, h0, v_b)  # zero momentum
        f0 = _rnea(X, parent, joint, S, inertia, v_b, zero, u[k], udot[k], tau, v, a, f, work)
        _base_motion(L, S_b, f0, a_b)  # no wrench on the base
        _rnea(X, parent, joint, S, inertia, v_b, a_b, u[k], udot[k], tau, v, a, f, work)
        for j in range(n):
            out[k, j] = tau[j] + armature[j] * udot[k, j]
    return out
