"""The starts of the optimizer: given vectors checked, and seeded random ones.

Random starts are λ = √(E/s) L⁻ᵀ ξ with ξ ~ N(0, I_s) and G = L Lᵀ the Gram matrix, so that the
expected control energy E[∫‖u‖² dt] is E, spread equally over the basis functions (independent
of the basis' scaling). E is drawn per start log-uniformly between the smallest and the largest
non-zero control energy λᵀ G λ of the given starts; ``random_scale``, an RMS control σ_u, fixes
E = σ_u² m T instead; E = m T (unit RMS control) when every given start is zero.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..problem import PlanningProblem


def start_vector(problem: PlanningProblem, lam, what: str) -> np.ndarray:
    """``lam`` as a float (s,) array, or a ValueError naming the problem and ``what``."""
    try:
        arr = np.array(lam, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"problem {problem.name!r}: {what} is not a vector of numbers") from None
    if arr.shape != (problem.s,):
        raise ValueError(f"problem {problem.name!r}: {what} must have shape ({problem.s},), "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"problem {problem.name!r}: {what} must be finite, got {arr.tolist()}")
    return arr


def seeded_starts(problem: PlanningProblem, gram: np.ndarray, given: list[np.ndarray],
                   count: int, seed: int, random_scale: float | None
                   ) -> list[tuple[str, np.ndarray]]:
    """``count`` labelled starts λ = √(E/s) L⁻ᵀ ξ, ξ ~ N(0, I_s), G = L Lᵀ, so that
    E[λᵀ G λ] = E (module docstring); seeded by ``seed``."""
    if count == 0:
        return []
    s, m, T = problem.s, problem.system.m, problem.T
    rng = np.random.default_rng(seed)
    xi = rng.standard_normal((count, s))
    if random_scale is not None:
        energies = np.full(count, random_scale**2 * m * T)  # ∫‖u‖² dt, RMS σ_u per input
    else:
        given_energies = [float(lam @ gram @ lam) for lam in given]
        positive = [e for e in given_energies if e > 0]
        low, high = (min(positive), max(positive)) if positive else (m * T, m * T)
        # log E uniform on [log E_min, log E_max]
        energies = np.exp(rng.uniform(math.log(low), math.log(high), size=count))
    L = np.linalg.cholesky(gram)
    lams = np.linalg.solve(L.T, xi.T).T * np.sqrt(energies / s)[:, None]
    return [(f"random {i}", lams[i].copy()) for i in range(count)]




def given_starts(problem: PlanningProblem, starts: Mapping | Sequence,
                 branch_starts: Mapping | None) -> list[tuple[str, np.ndarray]]:
    """Labelled starts: the problem's λ0, then ``starts`` (labelled by key or ``"start <i>"``),
    then ``branch_starts`` (``"branch <name>"``), each checked."""
    given = [("lambda0", problem.lambda0.copy())]
    items = (starts.items() if isinstance(starts, Mapping)
             else ((f"start {i}", lam) for i, lam in enumerate(starts)))
    given += [(str(label), start_vector(problem, lam, f"start {str(label)!r}"))
              for label, lam in items]
    given += [(f"branch {b}", start_vector(problem, lam, f"branch start {b!r}"))
              for b, lam in (branch_starts or {}).items()]
    return given
