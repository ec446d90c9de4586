"""Source of the compiled kernels, instantiated per system by :mod:`gljmpa.planner.kernels`.

This file is a template, not a module to import for its functions: the names bound in the
block below are replaced, for each system, by the system's compiled functions and its
dimensions (compile-time constants, so numba unrolls the small loops). Everything after the
``KERNEL SOURCE`` marker is the kernel text; see :mod:`gljmpa.planner.sweep` for the notation and
the equations.
"""

# Bound per system by gljmpa.planner.kernels (placeholders so that this file parses and lints).
f = g = dfgu = k = dk = basis = wupdate = None  # compiled f(x,p), g(x,p), A(x,u,p), k, C, P_b, Ω
stage = None  # the system's fused f, g, A into buffers, if it has one (else _stage_separate)
stagews = None  # the stage's workspace maker, if it takes one: stage(x, u, p, f, g, A, ws)
n = m = nb = 1  # state, control, basis-functions-per-input dimensions
LEAN = False  # the loop without reference counting (a fused stage, no Ω function)
CACHE = False  # numba on-disk cache, on when every bound function is importable

# ---- KERNEL SOURCE ----
import math  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

s = m * nb
nm = n + m


@numba.njit(cache=CACHE, nogil=True)
def _fg_separate(x, p, fx, gx):
    """f(x), g(x) into buffers (also the sweep without sensitivities)."""
    fx[:] = f(x, p)
    gx[:, :] = g(x, p)


@numba.njit(cache=CACHE, nogil=True)
def _stage_separate(x, u, p, fx, gx, Ax):
    """f(x), g(x), A(x, u) into buffers, from the system's three functions."""
    _fg_separate(x, p, fx, gx)
    Ax[:, :] = dfgu(x, u, p)


if stage is None:
    stage = _stage_separate
HAS_WS = stagews is not None  # a constant: numba prunes the branches it decides


@numba.njit(cache=CACHE, nogil=True, inline="always")
def _stage(x, u, p, fx, gx, Ax, ws):
    """The system's stage, with its workspace if it takes one."""
    if HAS_WS:
        stage(x, u, p, fx, gx, Ax, ws)
    else:
        stage(x, u, p, fx, gx, Ax)


@numba.njit(cache=CACHE, nogil=True)
def basis_table(basis_params, T, N, c):
    """P_b at every RK stage time t = (step + c_i) h of an N-step sweep, (N · stages, nb): the
    same values the sweep computes at each stage, once for all sweeps with N steps."""
    stages = c.size
    h = T / N
    table = np.empty((N * stages, nb))
    phi = np.empty(nb)
    for step in range(N):
        t = step * h
        for i in range(stages):
            basis(t + c[i] * h, basis_params, phi)
            table[step * stages + i, :] = phi
    return table


@numba.njit(cache=CACHE, nogil=True)
def sweep(p, basis_params, lam, x0, T, N, a, b, c, wkind, omega, alpha, with_sens, record, xs,
          eps, grads, q_zero, s_zero, phis):
    """One fixed-step RK pass of x, Z, W, ℓ, E and (``grads``) the length gradients
    (gljmpa.planner.sweep). ``q_zero``, ``s_zero``: the constant Q, S are zero (skipped).
    ``phis``: :func:`basis_table` for this N, or an empty (0, nb) array to compute P_b here."""
    return sweep_recorded(p, basis_params, lam, x0, T, N, a, b, c, wkind, omega, alpha,
                          with_sens, record, xs, np.empty((0, n, s)), eps, grads, q_zero,
                          s_zero, phis)


@numba.njit(cache=CACHE, nogil=True)
def sweep_recorded(p, basis_params, lam, x0, T, N, a, b, c, wkind, omega, alpha, with_sens,
                   record, xs, Zs, eps, grads, q_zero, s_zero, phis):
    """:func:`sweep`, recording Z(t_k) into ``Zs`` (N + 1, n, s) as well as x(t_k) into ``xs``
    when ``record`` and ``Zs`` is not empty (the constraints' samples,
    gljmpa.planner.constraints)."""
    stages = b.size
    x = x0.copy()
    Z = np.zeros((n, s))
    W = np.zeros((s, s))
    smooth_grad = np.zeros(s)
    kinetic_grad = np.zeros(s)
    adm = np.array([np.inf, 0.0, np.inf, 0.0, np.inf, 0.0, 0.0])
    ws = stagews(p) if HAS_WS else 0  # the stage's workspace, made once per sweep
    work = (np.zeros((stages, n)), np.zeros((stages, n, s)), np.empty(n), np.zeros((n, s)),
            np.empty(nb), np.empty(m), np.zeros((nm, nm)), np.empty((nm, s)), np.empty((n, s)),
            np.empty((s, m)), np.empty(n), np.empty((n, m)), np.empty((n, n)))
    length, energy, smooth, kinetic = _sweep_loop(
        p, basis_params, lam, T, N, a, b, c, wkind, omega, alpha, with_sens, record, xs, Zs,
        eps, grads, q_zero, s_zero, phis, x, Z, W, smooth_grad, kinetic_grad, adm, ws, *work)
    return x, Z, W, length, energy, adm, smooth, smooth_grad, kinetic, kinetic_grad


# The loop allocates nothing. When everything it calls allocates nothing too (LEAN: a fused
# stage, no Ω function), it is compiled without reference counting (_nrt=False): each array
# handed to a helper otherwise costs an atomic increment and decrement at every RK stage, a
# quarter of the SRC sweep's time. The stage and its helpers must be lean themselves (inlined,
# or compiled with _nrt=False): numba reuses a function's first compiled version, whatever the
# flags of a later caller.
@numba.njit(cache=CACHE, nogil=True, _nrt=not LEAN)
def _sweep_loop(p, basis_params, lam, T, N, a, b, c, wkind, omega, alpha, with_sens, record, xs,
                Zs, eps, grads, q_zero, s_zero, phis, x, Z, W, smooth_grad, kinetic_grad, adm, ws,
                kx, kZ, xi, Zi, phi, u, Om, OY, QZ, SZ, fx, gx, A):
    """The sweep's RK loop over preallocated buffers (x, Z, W, the gradients and ``adm``
    updated in place); returns (ℓ, E, smoothed ℓ, kinetic)."""
    stages = b.size
    h = T / N
    length = 0.0
    energy = 0.0
    smooth = 0.0  # ∫ √(‖x'‖² + ε²) dt
    kinetic = 0.0  # ∫ ‖x'‖² dt
    if wkind == 0:
        for q in range(nm):
            for j in range(nm):
                Om[q, j] = omega[q, j]
    # Z_i's rows read whatever A is: all with a Q, S or Ω function (else only through A)
    every_row = wkind == 2 or (wkind == 0 and not (q_zero and s_zero))
    record_z = record and with_sens and Zs.shape[0] > 0
    if record:
        for q in range(n):
            xs[0, q] = x[q]
    if record_z:
        for q in range(n):
            for col in range(s):
                Zs[0, q, col] = Z[q, col]
    for step in range(N):
        t = step * h
        for i in range(stages):
            ti = t + c[i] * h
            # stage state x_i = x + h Σ_j a_ij k_j (and the same for Z)
            for q in range(n):
                xi[q] = x[q]
            for j in range(i):
                ha = h * a[i, j]
                if ha != 0.0:
                    for q in range(n):
                        xi[q] += ha * kx[j, q]
            # u = P(t_i) λ  (11)
            if phis.shape[0] > 0:
                for l in range(nb):
                    phi[l] = phis[step * stages + i, l]
            else:
                basis(ti, basis_params, phi)
            usq = 0.0
            for kk in range(m):
                acc = 0.0
                for l in range(nb):
                    acc += phi[l] * lam[kk * nb + l]
                u[kk] = acc
                usq += acc * acc
            # f(x_i), g(x_i), A(x_i, u_i); one call site, so that an inlined stage is compiled
            # once (without sensitivities A is not used)
            if with_sens or LEAN:
                _stage(xi, u, p, fx, gx, A, ws)
            else:
                _fg_separate(xi, p, fx, gx)
            if with_sens:
                # Z_i = Z + h Σ_j a_ij kZ_j, only the rows something reads: without Q, S or an
                # Ω function, row j only through A[:, j] (a zero column of a robot's A, e.g.
                # the base angle's, leaves its row unread and uncomputed)
                for j in range(n):
                    needed = every_row
                    for q in range(n):
                        if A[q, j] != 0.0:
                            needed = True
                    if not needed:
                        continue
                    for col in range(s):
                        Zi[j, col] = Z[j, col]
                    for jj in range(i):
                        ha = h * a[i, jj]
                        if ha != 0.0:
                            for col in range(s):
                                Zi[j, col] += ha * kZ[jj, j, col]
            speed_sq = 0.0
            for q in range(n):
                acc = fx[q]
                for kk in range(m):
                    acc += gx[q, kk] * u[kk]
                kx[i, q] = acc
                speed_sq += acc * acc
            wb = h * b[i]
            speed = math.sqrt(speed_sq)
            length += wb * speed
            smooth_speed = math.sqrt(speed_sq + eps * eps) if eps > 0.0 else speed
            smooth += wb * smooth_speed
            kinetic += wb * speed_sq
            energy += wb * usq
            if not with_sens:
                continue
            # Z' = A Z + B P  (4), written straight into the stage slope kZ[i]; the zero
            # entries of A and B (most of them, in robot models) are skipped
            for q in range(n):
                for col in range(s):
                    kZ[i, q, col] = 0.0
                for j in range(n):
                    aqj = A[q, j]
                    if aqj != 0.0:
                        for col in range(s):
                            kZ[i, q, col] += aqj * Zi[j, col]
                for kk in range(m):
                    bqk = gx[q, kk]
                    if bqk != 0.0:
                        for l in range(nb):
                            kZ[i, q, kk * nb + l] += bqk * phi[l]
            if wb == 0.0:
                continue  # a stage the quadrature weighs 0 (DOP853 has four): only its slopes
            if grads:
                # ∂x'/∂λ = A Z + B P = Z': gradients of ∫√(‖x'‖² + ε²) and ∫‖x'‖² here
                inv = wb / smooth_speed if smooth_speed > 0.0 else 0.0
                for col in range(s):
                    acc = 0.0
                    for q in range(n):
                        acc += kx[i, q] * kZ[i, q, col]
                    smooth_grad[col] += inv * acc
                    kinetic_grad[col] += 2.0 * wb * acc
            if wkind == 3:
                continue  # no weights: W is not computed
            if wkind == 1:
                # GLJI(AB) family, Ω = [[αAᵀA, αAᵀB], [αBᵀA, BᵀB]]:
                # [Z; P]ᵀ Ω [Z; P] = α Z'ᵀ Z' + (1 − α) (B P)ᵀ (B P)   (α = 1: GLJI(AB))
                for r1 in range(s):
                    for r2 in range(r1, s):
                        acc = 0.0
                        for q in range(n):
                            acc += kZ[i, q, r1] * kZ[i, q, r2]
                        W[r1, r2] += wb * alpha * acc
                if alpha != 1.0:
                    for r1 in range(s):
                        k1, l1 = r1 // nb, r1 % nb
                        for r2 in range(r1, s):
                            k2, l2 = r2 // nb, r2 % nb
                            acc = 0.0
                            for q in range(n):
                                acc += gx[q, k1] * gx[q, k2]
                            W[r1, r2] += wb * (1.0 - alpha) * acc * phi[l1] * phi[l2]
                continue
            if wkind == 0:
                # constant Ω by blocks: [Z; P]ᵀ Ω [Z; P] = Zᵀ Q Z + Zᵀ S P + Pᵀ Sᵀ Z + Pᵀ R P
                # (upper triangle; zero Q or S skipped)
                if not q_zero:
                    for q in range(n):
                        for col in range(s):
                            QZ[q, col] = 0.0
                        for j in range(n):
                            oqj = Om[q, j]
                            if oqj != 0.0:
                                for col in range(s):
                                    QZ[q, col] += oqj * Zi[j, col]
                if not s_zero:
                    for r1 in range(s):
                        for kk in range(m):
                            SZ[r1, kk] = 0.0
                    for q in range(n):
                        for kk in range(m):
                            sqk = Om[q, n + kk]
                            if sqk != 0.0:
                                for r1 in range(s):
                                    SZ[r1, kk] += Zi[q, r1] * sqk
                for k1 in range(m):
                    for l1 in range(nb):
                        r1 = k1 * nb + l1
                        for k2 in range(k1, m):
                            for l2 in range(l1 if k2 == k1 else 0, nb):
                                r2 = k2 * nb + l2
                                acc = Om[n + k1, n + k2] * phi[l1] * phi[l2]
                                if not q_zero:
                                    for q in range(n):
                                        acc += Zi[q, r1] * QZ[q, r2]
                                if not s_zero:
                                    acc += SZ[r1, k2] * phi[l2] + SZ[r2, k1] * phi[l1]
                                W[r1, r2] += wb * acc
                continue
            wupdate(ti, xi, u, A, gx, Om, adm)  # Ω(t, x, u, A, B), admissibility tracked
            # Ω Y with Y = [Z; P]:  (Ω Y)[:, k·nb + l] = Ω[:, :n] Z[:, k·nb + l] + Ω[:, n + k] φ_l
            for q in range(nm):
                for kk in range(m):
                    for l in range(nb):
                        col = kk * nb + l
                        acc = Om[q, n + kk] * phi[l]
                        for j in range(n):
                            acc += Om[q, j] * Zi[j, col]
                        OY[q, col] = acc
            # W' = Yᵀ Ω Y (upper triangle)
            for k1 in range(m):
                for l1 in range(nb):
                    r1 = k1 * nb + l1
                    for r2 in range(r1, s):
                        acc = phi[l1] * OY[n + k1, r2]
                        for q in range(n):
                            acc += Zi[q, r1] * OY[q, r2]
                        W[r1, r2] += wb * acc
        for i in range(stages):
            hb = h * b[i]
            if hb == 0.0:
                continue
            for q in range(n):
                x[q] += hb * kx[i, q]
            if with_sens:
                for q in range(n):
                    for col in range(s):
                        Z[q, col] += hb * kZ[i, q, col]
        if record:
            for q in range(n):
                xs[step + 1, q] = x[q]
        if record_z:
            for q in range(n):
                for col in range(s):
                    Zs[step + 1, q, col] = Z[q, col]
    for r1 in range(s):
        for r2 in range(r1):
            W[r1, r2] = W[r2, r1]
    return length, energy, smooth, kinetic
