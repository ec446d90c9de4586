"""Choosing the sweep's fixed step count N from an accuracy target.

Step doubling: for a scheme of order p, the error of the N-step end values is about
``‖y_N − y_2N‖ · 2^p / (2^p − 1)``. N is doubled from ``N_MIN`` until that estimate for the
N-step solution is below the target. The measure is the largest of: the absolute errors of
x(T) and Z(T), the error of W relative to max(1, max|W|), and the error of the length ℓ relative
to max(1, ℓ) divided by ``LENGTH_SLACK``. The length is a reported figure, not an input to the
iteration, and converges more slowly (‖x'‖ is not smooth where x' nears 0): a relative 1e-8 is
far below the precision it is printed with.
"""

from __future__ import annotations

import warnings

import numpy as np

from .names import N_MIN
from .smallmath import norm2
from .sweep import SweepResult, run_sweep
from .tableau import Tableau


class SweepNotFiniteError(ValueError):
    """The sweep is not finite at this λ with any step count (the state escapes before T)."""


class SweepAccuracyError(ValueError):
    """The sweep cannot reach its accuracy target within the step cap."""


N_MAX = 2**16
LENGTH_SLACK = 100.0
N_GIVE_UP = 2**10  # a sweep still non-finite at this many steps is not an accuracy problem
#: From this many steps on, a doubling that shrinks the estimate by less than STAGNATION
#: (an order-p scheme should give 2^p) means round-off, not truncation, dominates.
N_STAGNATION = 2**8
STAGNATION = 2.0


def end_value_difference(a: SweepResult, b: SweepResult) -> float:
    """Largest of |Δx(T)|, |ΔZ(T)|, |ΔW|/max(1, |W|), |Δℓ|/(100 max(1, ℓ)) of two sweeps."""
    w_scale = max(1.0, float(np.max(np.abs(b.W))))
    return float(max(np.max(np.abs(a.x_T - b.x_T)), np.max(np.abs(a.Z_T - b.Z_T)),
                     np.max(np.abs(a.W - b.W)) / w_scale,
                     abs(a.length - b.length) / (LENGTH_SLACK * max(1.0, abs(b.length)))))


def richardson_error(coarse: SweepResult, fine: SweepResult, order: int) -> float:
    """Estimated error of the coarse (N-step) end values, given the 2N-step ones."""
    factor = 2.0**order
    return end_value_difference(coarse, fine) * factor / (factor - 1.0)


def choose_steps(problem, weights, lam: np.ndarray, tableau: Tableau, target: float,
                 max_steps: int = N_MAX) -> tuple[int, float, int]:
    """Smallest N = N_MIN · 2^j whose estimated end-value error at λ is ≤ target.

    Returns
    -------
    steps, estimated_error, sweeps_used

    Raises
    ------
    SweepNotFiniteError
        The sweep is not finite at λ even with many steps (e.g. a finite escape time before T).
    SweepAccuracyError
        ``target`` cannot be reached with N ≤ ``max_steps`` (the message gives the estimate).
    """
    return refine_steps(problem, weights, lam, tableau, target, N_MIN, max_steps)


def refine_steps(problem, weights, lam: np.ndarray, tableau: Tableau, target: float,
                 steps: int, max_steps: int = N_MAX) -> tuple[int, float, int]:
    """Like :func:`choose_steps`, starting from ``steps`` (the result is never smaller), with
    at most ``max_steps`` steps.

    When doubling N no longer shrinks the estimate (by less than :data:`STAGNATION`, from
    :data:`N_STAGNATION` steps on) the error is at its round-off floor: more steps cannot
    reach ``target``. The N with the smallest estimate is then returned with that estimate
    (above ``target``) and a ``RuntimeWarning`` saying so, instead of doubling on to N_MAX.
    """
    coarse = run_sweep(problem, weights, lam, steps=steps, tableau=tableau)
    sweeps = 1
    estimate = np.inf
    best = (np.inf, steps)
    while steps <= max_steps:  # the estimate for N needs one more sweep with 2N steps
        fine = run_sweep(problem, weights, lam, steps=2 * steps, tableau=tableau)
        sweeps += 1
        estimate = richardson_error(coarse, fine, tableau.order)
        if np.isfinite(estimate) and estimate <= target:
            return steps, estimate, sweeps
        if not np.isfinite(estimate) and steps >= N_GIVE_UP:
            break  # still not finite with many steps: the solution itself blows up
        if np.isfinite(estimate) and steps >= N_STAGNATION and estimate > best[0] / STAGNATION:
            floor, at = min(best, (estimate, steps))
            warnings.warn(f"{problem.name}: the sweep's estimated error stagnates at "
                          f"{floor:.3g} (round-off, ‖λ‖ = {norm2(lam):.3g}) above the "
                          f"target {target:g}; continuing with N = {at} steps", RuntimeWarning,
                          stacklevel=3)
            return at, floor, sweeps
        best = min(best, (estimate, steps))
        steps, coarse = 2 * steps, fine
    if not np.isfinite(estimate):
        raise SweepNotFiniteError(f"the sweep is not finite at this λ even with N = {2 * steps} "
                                  "steps (does the state escape before T?); check x0, lambda0, "
                                  "T and the system")
    advice = "raise sweep_tol" + (" or use integrator='dop853'" if tableau.name != "dop853" else "")
    raise SweepAccuracyError(f"the sweep cannot reach an accuracy of {target:g} with "
                             f"{tableau.name} and N <= {max_steps} steps (estimated error "
                             f"{estimate:.3g}); {advice}")
