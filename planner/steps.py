"""Choosing the sweep's fixed step count N from an accuracy target.

Step doubling: for a scheme of order p, the error of the N-step end values is about
``‖y_N − y_2N‖ · 2^p / (2^p − 1)``. N is doubled from ``N_MIN`` until that estimate for the
N-step solution is below the target, in the max-norm over x(T) and Z(T).
"""

from __future__ import annotations

import numpy as np

from .sweep import SweepResult, run_sweep
from .tableau import Tableau

N_MIN = 8
N_MAX = 2**16


def end_value_difference(a: SweepResult, b: SweepResult) -> float:
    """max |Δx(T)|, |ΔZ(T)| between two sweeps at the same λ."""
    return float(max(np.max(np.abs(a.x_T - b.x_T)), np.max(np.abs(a.Z_T - b.Z_T))))


def richardson_error(coarse: SweepResult, fine: SweepResult, order: int) -> float:
    """Estimated error of the coarse (N-step) end values, given the 2N-step ones."""
    factor = 2.0**order
    return end_value_difference(coarse, fine) * factor / (factor - 1.0)


def choose_steps(problem, weights, lam: np.ndarray, tableau: Tableau, target: float
                 ) -> tuple[int, float, int]:
    """Smallest N = N_MIN · 2^j whose estimated end-value error at λ is ≤ target.

    Returns
    -------
    steps, estimated_error, sweeps_used

    Raises
    ------
    ValueError
        ``target`` cannot be reached with N ≤ N_MAX (the message gives the best estimate).
    """
    steps = N_MIN
    coarse = run_sweep(problem, weights, lam, steps=steps, tableau=tableau)
    sweeps = 1
    estimate = np.inf
    while steps < N_MAX:
        fine = run_sweep(problem, weights, lam, steps=2 * steps, tableau=tableau)
        sweeps += 1
        estimate = richardson_error(coarse, fine, tableau.order)
        if np.isfinite(estimate) and estimate <= target:
            return steps, estimate, sweeps
        steps, coarse = 2 * steps, fine
    raise ValueError(f"the sweep cannot reach an accuracy of {target:g} with {tableau.name} and "
                     f"N <= {N_MAX} steps (estimated error {estimate:.3g}); raise sweep_tol or "
                     "use method='dop853'")
