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
        # −Eᵀ [r×]: its row m is −(e_m × r)ᵀ, e_m = E[:, m]
        for m in range(3):
            e0, e1, e2 = E[0, m], E[1, m], E[2, m]
            X[i, 3 + m, 0] = -(e1 * r[2] - e2 * r[1])
            X[i, 3 + m, 1] = -(e2 * r[0] - e0 * r[2])
            X[i, 3 + m, 2] = -(e0 * r[1] - e1 * r[0])


@numba.njit(cache=True, nogil=True)
def _spatial(inertia, ri, V, rv, A, ra, F, rf, work):
    """F[rf] = I A[ra] + V[rv] ×_f (I V[rv]), I = inertia[ri]: a body's wrench (rows of
    2-D arrays, indexed rather than sliced: a view costs more than the 6 × 6 product here).
    v ×_f f = −(v ×ₘ)ᵀ f = (ω × n + u × f; ω × f) for v = (ω; u), f = (n; f)."""
    for r in range(6):
        acc, acc_v = 0.0, 0.0
        for c in range(6):
            acc += inertia[ri, r, c] * A[ra, c]
            acc_v += inertia[ri, r, c] * V[rv, c]
        F[rf, r] = acc
        work[r] = acc_v
    w0, w1, w2, u0, u1, u2 = V[rv, 0], V[rv, 1], V[rv, 2], V[rv, 3], V[rv, 4], V[rv, 5]
    F[rf, 0] += w1 * work[2] - w2 * work[1] + u1 * work[5] - u2 * work[4]
    F[rf, 1] += w2 * work[0] - w0 * work[2] + u2 * work[3] - u0 * work[5]
    F[rf, 2] += w0 * work[1] - w1 * work[0] + u0 * work[4] - u1 * work[3]
    F[rf, 3] += w1 * work[5] - w2 * work[4]
    F[rf, 4] += w2 * work[3] - w0 * work[5]
    F[rf, 5] += w0 * work[4] - w1 * work[3]


@numba.njit(cache=True, nogil=True)
def _rnea(X, parent, joint, S, inertia, rate, accel, tau, V, A, F, work):
    """(RNEA) of :mod:`gljmpa.models.joint_torques`: row 0 of V, A (nb + 1, 6) holds the
    base's twist and acceleration, row i + 1 body i's; the base's wrench ends in F[0] and the
    joints' torques (without armature) in ``tau``."""
    nb = joint.size
    _spatial(inertia, 0, V, 0, A, 0, F, 0, work)
    for i in range(nb):
        b, p = i + 1, parent[i] + 1
        for r in range(6):  # v_i = X_i v_p, a_i = X_i a_p
            acc_v, acc_a = 0.0, 0.0
            for c in range(6):
                acc_v += X[i, r, c] * V[p, c]
                acc_a += X[i, r, c] * A[p, c]
            V[b, r], A[b, r] = acc_v, acc_a
        j = joint[i]
        if j >= 0:  # + S θ', + S θ'' + v_i ×ₘ S θ'
            q, qa = rate[j], accel[j]
            for r in range(6):
                V[b, r] += S[i, r] * q
                A[b, r] += S[i, r] * qa
            s0, s1, s2 = S[i, 0] * q, S[i, 1] * q, S[i, 2] * q
            s3, s4, s5 = S[i, 3] * q, S[i, 4] * q, S[i, 5] * q
            w0, w1, w2, u0, u1, u2 = V[b, 0], V[b, 1], V[b, 2], V[b, 3], V[b, 4], V[b, 5]
            A[b, 0] += w1 * s2 - w2 * s1
            A[b, 1] += w2 * s0 - w0 * s2
            A[b, 2] += w0 * s1 - w1 * s0
            A[b, 3] += u1 * s2 - u2 * s1 + w1 * s5 - w2 * s4
            A[b, 4] += u2 * s0 - u0 * s2 + w2 * s3 - w0 * s5
            A[b, 5] += u0 * s1 - u1 * s0 + w0 * s4 - w1 * s3
        _spatial(inertia, b, V, b, A, b, F, b, work)
    for i in range(nb - 1, -1, -1):  # τ_i = S_iᵀ f_i, f_p += X_iᵀ f_i
        b, p = i + 1, parent[i] + 1
        j = joint[i]
        if j >= 0:
            acc = 0.0
            for r in range(6):
                acc += S[i, r] * F[b, r]
            tau[j] = acc
        for c in range(6):
            acc = 0.0
            for r in range(6):
                acc += X[i, r, c] * F[b, r]
            F[p, c] += acc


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
    V, A, F = np.zeros((nb + 1, 6)), np.zeros((nb + 1, 6)), np.zeros((nb + 1, 6))
    work = np.zeros(6)
    Ic = np.empty((nb, 6, 6))
    total = np.empty((6, 6))
    XtI = np.empty((6, 6))
    L = np.zeros((S_b.shape[1], S_b.shape[1]))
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
        V[0, :] = 0.0
        A[0, :] = 0.0
        _rnea(X, parent, joint, S, inertia, zero_rate, u[k], tau, V, A, F, work)
        _base_motion(L, S_b, F[0], V[0])  # zero momentum: h⁰ = F[0]
        _rnea(X, parent, joint, S, inertia, u[k], udot[k], tau, V, A, F, work)
        _base_motion(L, S_b, F[0], A[0])  # no wrench on the base: f⁰ = F[0]
        _rnea(X, parent, joint, S, inertia, u[k], udot[k], tau, V, A, F, work)
        for j in range(n):
            out[k, j] = tau[j] + armature[j] * udot[k, j]
    return out
