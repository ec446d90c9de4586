"""Source of the compiled iteration (13), appended per system to the kernel template.

:mod:`gljmpa.planner.kernels` binds this text, after :mod:`gljmpa.planner.kernel_template`, into
one generated module, where ``sweep``, the output map ``k`` and its Jacobian ``dk`` are the
system's own. :func:`euler_chunk` runs up to ``chunk`` iterations of the Euler iteration (13),
step-count control included, exactly as :mod:`gljmpa.planner.iteration` and
:mod:`gljmpa.planner.grid` do in Python (the same operations in the same order, the same
compiled helpers), so that Python runs once per chunk instead of once per sweep; the caller is
:mod:`gljmpa.planner.compiled_iteration`.

Weights that are functions of the state stay with the Python loop (their admissibility is
checked after every sweep). State carried between chunks (modified in place)::

    ist : int64 [iteration, steps, checked_iteration, at_floor, automatic, sweeps, count,
                 stop_iteration, refine_code, floor_steps, last_steps]
    fst : float64 [travelled, accuracy, e0, e_norm, detail1, detail2, lambda_norm,
                   last_length, last_energy]
    lam (s,), checked_at (s,)
    the last recorded iterate: last_lam (s,), last_e (r,), last_x (n,), last_Z (n, s),
    last_W (s, s)
"""

# Bound per system by gljmpa.planner.kernels, or defined by the kernel template's text before
# this one (placeholders so that this file parses and lints).
import math  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

sweep = basis_table = k = dk = None
n = nb = 1
CACHE = False

# ---- KERNEL SOURCE ----
from gljmpa.planner.glji import _singular_values, glji_direction  # noqa: E402
from gljmpa.planner.smallmath import matmul, norm2  # noqa: E402

# euler_chunk's return codes
CONTINUE = 0
CONVERGED = 1
MAX_ITER = 2
SINGULAR = 3  # M singular: fst[4] = rcond
SINGULAR_W = 4  # W not positive definite
DIVERGED_SWEEP = 5  # a non-finite sweep or output
DIVERGED_GROWTH = 6  # ‖e‖ grew past divergence × ‖e0‖
INACCURATE_CAP = 7  # N would exceed max_steps: fst[4] = the estimate
INACCURATE_REFINE = 8  # refinement failed: ist[8] = 1 not finite, 2 cannot reach; fst[4] = est

# ist and fst slots
(IT, STEPS, CHECKED_IT, AT_FLOOR, AUTO, SWEEPS, COUNT, STOP_IT, REFINE_CODE, FLOOR_STEPS,
 LAST_STEPS) = range(11)
TRAVELLED, ACCURACY, E0, ENORM, DETAIL1, DETAIL2, LAMNORM, LAST_LENGTH, LAST_ENERGY = range(9)


@numba.njit(cache=CACHE, nogil=True)
def _difference(xa, Za, Wa, la, xb, Zb, Wb, lb, length_slack):
    """end_value_difference of gljmpa.planner.steps for two sweeps' end values."""
    w_scale = max(1.0, np.max(np.abs(Wb)))
    return max(np.max(np.abs(xa - xb)), np.max(np.abs(Za - Zb)),
               np.max(np.abs(Wa - Wb)) / w_scale,
               abs(la - lb) / (length_slack * max(1.0, abs(lb))))


@numba.njit(cache=CACHE, nogil=True)
def _refine(p, bp, lam, x0, T, a, b, c, wkind, omega, alpha, q_zero, s_zero, xs, target,
            steps, max_steps, order, consts):
    """refine_steps of gljmpa.planner.steps: (code, steps, estimate, sweeps), code 0 reached,
    3 round-off floor (the caller warns), 1 not finite with many steps, 2 cannot reach."""
    length_slack, n_give_up, n_stagnation, stagnation = consts[3], consts[4], consts[5], \
        consts[6]
    factor = 2.0**order
    no_table = np.empty((0, nb))
    cx, cZ, cW, cl = sweep(p, bp, lam, x0, T, steps, a, b, c, wkind, omega, alpha, True,
                           False, xs, 0.0, False, q_zero, s_zero, no_table)[:4]
    used = 1
    estimate = np.inf
    best_estimate, best_steps = np.inf, steps
    while steps <= max_steps:
        fx, fZ, fW, fl = sweep(p, bp, lam, x0, T, 2 * steps, a, b, c, wkind, omega, alpha,
                               True, False, xs, 0.0, False, q_zero, s_zero, no_table)[:4]
        used += 1
        estimate = _difference(cx, cZ, cW, cl, fx, fZ, fW, fl, length_slack) * factor / (
            factor - 1.0)
        finite = math.isfinite(estimate)
        if finite and estimate <= target:
            return 0, steps, estimate, used
        if not finite and steps >= n_give_up:
            break
        if finite and steps >= n_stagnation and estimate > best_estimate / stagnation:
            if estimate < best_estimate or (estimate == best_estimate and steps < best_steps):
                return 3, steps, estimate, used
            return 3, best_steps, best_estimate, used
        if estimate < best_estimate or (estimate == best_estimate and steps < best_steps):
            best_estimate, best_steps = estimate, steps
        steps = 2 * steps
        cx, cZ, cW, cl = fx, fZ, fW, fl
    if not math.isfinite(estimate):
        return 1, steps, estimate, used
    return 2, steps, estimate, used


@numba.njit(cache=CACHE, nogil=True)
def euler_chunk(p, bp, x0, T, a, b, c, wkind, omega, alpha, q_zero, s_zero, y_d, gamma, tol,
                max_iter,
                sweep_tol, max_steps, singular_tol, divergence, order, consts, lam, checked_at,
                last_lam, last_e, last_x, last_Z, last_W, ist, fst, hist, chunk):
    """Up to ``chunk`` iterations of (13) from ``lam`` (module docstring); returns a code.

    ``hist`` (chunk, 5) receives, per recorded iterate, ‖e‖, length, energy, σ_min(J) and the
    norm of the step that followed it (0 when none did); ``ist[COUNT]`` says how many.
    ``consts`` = (RECHECK_DISTANCE, RECHECK_EVERY, REFINE_FACTOR, LENGTH_SLACK, N_GIVE_UP,
    N_STAGNATION, STAGNATION, N_MIN).
    """
    recheck_distance, recheck_every, refine_factor = consts[0], consts[1], consts[2]
    length_slack, n_min = consts[3], consts[7]
    factor = 2.0**order
    xs = np.empty((1, n))
    # P_b at the stage times of the current N, of 2N (checks) and N/2 (coarsening)
    table_steps = -1
    table = table2 = table_half = np.empty((0, nb))
    ist[COUNT] = 0
    while ist[COUNT] < chunk:
        iteration = ist[IT]
        steps = ist[STEPS]
        if steps != table_steps:
            table_steps = steps
            table = basis_table(bp, T, steps, c)
            table2 = basis_table(bp, T, 2 * steps, c)
            table_half = basis_table(bp, T, max(1, steps // 2), c)
        x_T, Z_T, W, length, energy = sweep(p, bp, lam, x0, T, steps, a, b, c, wkind, omega,
                                            alpha, True, False, xs, 0.0, False, q_zero,
                                            s_zero, table)[:5]
        ist[SWEEPS] += 1
        if not (np.all(np.isfinite(x_T)) and np.all(np.isfinite(Z_T))
                and np.all(np.isfinite(W)) and math.isfinite(length)):
            ist[STOP_IT] = iteration
            return DIVERGED_SWEEP
        e = k(x_T, p) - y_d  # e = k(x(T)) − y_d
        J = matmul(dk(x_T, p), Z_T)  # J = C(T) Z(T), eq. (5)
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(J))):
            ist[STOP_IT] = iteration
            return DIVERGED_SWEEP
        e_norm = norm2(e)
        converged = e_norm <= tol
        if ist[AUTO] == 1 and (converged or iteration - ist[CHECKED_IT] >= recheck_every
                               or fst[TRAVELLED] > recheck_distance * (1.0 + norm2(checked_at))):
            fx, fZ, fW, fl = sweep(p, bp, lam, x0, T, 2 * steps, a, b, c, wkind, omega, alpha,
                                   True, False, xs, 0.0, False, q_zero, s_zero, table2)[:4]
            ist[SWEEPS] += 1
            accuracy = _difference(x_T, Z_T, W, length, fx, fZ, fW, fl, length_slack) * \
                factor / (factor - 1.0)
            if not math.isfinite(accuracy):
                accuracy = np.inf
            fst[ACCURACY] = accuracy
            checked_at[:] = lam
            ist[CHECKED_IT] = iteration
            fst[TRAVELLED] = 0.0
            if accuracy > refine_factor * sweep_tol and ist[AT_FLOOR] == 0:
                if 2 * steps > max_steps:
                    ist[STOP_IT] = iteration
                    fst[DETAIL1] = accuracy
                    return INACCURATE_CAP
                code, new_steps, estimate, used = _refine(
                    p, bp, lam, x0, T, a, b, c, wkind, omega, alpha, q_zero, s_zero, xs,
                    sweep_tol, 2 * steps, max_steps, order, consts)
                ist[SWEEPS] += used
                fst[LAMNORM] = norm2(lam)
                if code == 1 or code == 2:
                    ist[STOP_IT] = iteration
                    ist[REFINE_CODE] = code
                    ist[FLOOR_STEPS] = new_steps
                    fst[DETAIL1] = estimate
                    return INACCURATE_REFINE
                if code == 3:  # the round-off floor: accepted from now on (Python warns)
                    ist[REFINE_CODE] = 3
                    ist[FLOOR_STEPS] = new_steps
                    fst[DETAIL2] = estimate
                ist[STEPS] = new_steps
                ist[AT_FLOOR] = 1 if estimate > refine_factor * sweep_tol else 0
                continue  # evaluate this iterate again on the finer grid
            if not converged and steps > n_min:
                hx, hZ, hW, hl = sweep(p, bp, lam, x0, T, steps // 2, a, b, c, wkind, omega,
                                       alpha, True, False, xs, 0.0, False, q_zero, s_zero,
                                       table_half)[:4]
                ist[SWEEPS] += 1
                if _difference(hx, hZ, hW, hl, x_T, Z_T, W, length, length_slack) * factor / (
                        factor - 1.0) <= sweep_tol:
                    ist[STEPS] = steps // 2
        row = ist[COUNT]
        hist[row, 0] = e_norm
        hist[row, 1] = length
        hist[row, 2] = energy
        hist[row, 3] = _singular_values(J)[-1]
        hist[row, 4] = 0.0
        ist[COUNT] += 1
        last_lam[:] = lam
        last_e[:] = e
        last_x[:] = x_T
        last_Z[:, :] = Z_T
        last_W[:, :] = W
        ist[LAST_STEPS] = steps
        fst[LAST_LENGTH] = length
        fst[LAST_ENERGY] = energy
        fst[ENORM] = e_norm
        if fst[E0] < 0.0:
            fst[E0] = e_norm
        ist[STOP_IT] = iteration
        if e_norm > divergence * max(fst[E0], tol):
            return DIVERGED_GROWTH
        if converged:
            return CONVERGED
        if iteration >= max_iter:
            return MAX_ITER
        direction, rcond, ok = glji_direction(J, W, e)
        if not ok:
            return SINGULAR_W
        if not rcond >= singular_tol:
            fst[DETAIL1] = rcond
            return SINGULAR
        delta = -gamma * direction
        lam += delta  # (13): λ ← λ − γ W⁻¹ Jᵀ M⁻¹ e
        step_norm = norm2(delta)
        hist[row, 4] = step_norm
        fst[TRAVELLED] += step_norm
        ist[IT] = iteration + 1
    return CONTINUE
