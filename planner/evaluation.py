"""What the iteration (13) needs at one λ, from one sweep: the error e and the Jacobian J.

    e = k(x_λ(T)) − y_d,        J = C(x_λ(T)) Z_λ(T)                              (2), (5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .smallmath import matmul, norm2
from .sweep import SweepResult


@dataclass(frozen=True)
class Evaluation:
    """One iterate λ with its sweep.

    lam : (s,) array      the iterate
    sweep : SweepResult   x(T), Z(T), W, length, energy at λ
    e : (r,) array        e = k(x(T)) − y_d
    J : (r, s) array      J = C(T) Z(T), eq. (5)
    """

    lam: np.ndarray
    sweep: SweepResult
    e: np.ndarray
    J: np.ndarray

    @property
    def e_norm(self) -> float:
        """‖e‖₂."""
        return float(norm2(self.e))


def evaluation(problem, lam: np.ndarray, sw: SweepResult) -> Evaluation | None:
    """e and J of ``problem`` from a sweep at λ; None when any of it is not finite."""
    system = problem.system
    if not (np.all(np.isfinite(sw.x_T)) and np.all(np.isfinite(sw.Z_T))
            and np.all(np.isfinite(sw.W)) and math.isfinite(sw.length)):
        return None
    e = system.k(sw.x_T) - problem.y_d  # e = k(x(T)) − y_d
    J = matmul(system.C(sw.x_T), sw.Z_T)  # J = C(T) Z(T), eq. (5)
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(J))):
        return None
    return Evaluation(lam=lam, sweep=sw, e=e, J=J)
