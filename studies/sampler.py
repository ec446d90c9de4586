"""Weightings for studies: random admissible constant weights, the AB family, JSON specs.

Admissible weights (Sec. III, :func:`gljmpa.planner.weights.check_admissible`)::

    Q = Qᵀ ≥ 0,    R = Rᵀ > 0,    Q − S R⁻¹ Sᵀ ≥ 0          (⟺ Ω = [[Q, S], [Sᵀ, R]] ≥ 0)

The Jacobian inverse J# = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹ does not change when Ω is multiplied by a positive
number, so only the shape of Ω matters, not its scale.

Three ways to name a weighting, each with a JSON-able spec (:func:`weighting_spec`) that
rebuilds it identically in another process (:func:`weighting_from_spec`):

- ``{"kind": "named", "name": "GLJI2"}`` — Table I;
- ``{"kind": "constant", "name": ..., "Q": [[…]], "S": [[…]], "R": [[…]]}`` — e.g. sampled;
- ``{"kind": "family", "family": "AB", "alpha": 0.5}`` — :func:`family_weights`.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from gljmpa.planner.weights import (
    TABLE_I,
    LagrangianWeights,
    WeightKind,
    ab_weights,
    constant_weights,
    named_weights,
)

#: Eigenvalues of sampled Q and R are log-uniform on [EIG_MIN, EIG_MAX].
EIG_MIN, EIG_MAX = 1e-3, 1e3
#: Probability that a sampled Q gets exactly-zero eigenvalues (Q ≥ 0 singular; all zero is JP).
P_SINGULAR_Q = 0.25
#: Probability that a sampled S is exactly 0.
P_ZERO_S = 0.2
#: The spectral norm of the coupling K is uniform on [0, K_MAX).
K_MAX = 1.0 - 1e-6
#: Redraws allowed when round-off makes a draw fail check_admissible (never observed in 10⁵).
_MAX_REDRAWS = 10

#: Families of state-dependent weightings, by name.
FAMILIES = ("AB",)


# -- random constant weights ------------------------------------------------------------------


def _haar_orthogonal(rng: np.random.Generator, n: int) -> np.ndarray:
    """A Haar-distributed orthogonal (n, n) matrix: QR of a Gaussian, columns' signs fixed so
    that diag(R) > 0 (Mezzadri 2007; without the fix the distribution is not Haar)."""
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.where(np.diag(r) < 0, -1.0, 1.0)


def _log_uniform(rng: np.random.Generator, size: int) -> np.ndarray:
    return 10.0 ** rng.uniform(math.log10(EIG_MIN), math.log10(EIG_MAX), size)


def _psd_with_root(rng: np.random.Generator, n: int, *, singular: bool
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(M, M^{1/2}) with M = V diag(q) Vᵀ, V Haar, q log-uniform; ``singular``: 1 … n of the
    eigenvalues set exactly to 0."""
    q = _log_uniform(rng, n)
    if singular:
        zeros = int(rng.integers(1, n + 1))
        q[rng.permutation(n)[:zeros]] = 0.0
    V = _haar_orthogonal(rng, n)
    M = (V * q) @ V.T
    root = (V * np.sqrt(q)) @ V.T
    return 0.5 * (M + M.T), 0.5 * (root + root.T)


def _draw(rng: np.random.Generator, n: int, m: int
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Q, Q_half = _psd_with_root(rng, n, singular=bool(rng.random() < P_SINGULAR_Q))
    R, R_half = _psd_with_root(rng, m, singular=False)
    if rng.random() < P_ZERO_S:
        return Q, np.zeros((n, m)), R
    K = rng.standard_normal((n, m))
    rho = rng.uniform(0.0, K_MAX)
    K *= rho / max(np.linalg.norm(K, 2), np.finfo(float).tiny)  # ‖K‖₂ = ρ < 1
    # S = Q^{1/2} K R^{1/2}  ⇒  Q − S R⁻¹ Sᵀ = Q^{1/2} (I − K Kᵀ) Q^{1/2} ≥ 0 as ‖K‖ < 1
    return Q, Q_half @ K @ R_half, R


def sample_weights(rng: np.random.Generator, n: int, m: int, count: int, *,
                   prefix: str = "random") -> list[LagrangianWeights]:
    """``count`` random admissible constant weightings covering the admissible cone.

    Construction (each step exact, so every draw is admissible up to round-off):

    - Q = V diag(q) Vᵀ with V Haar-random orthogonal (QR of a Gaussian matrix with the signs of
      diag(R) fixed) and q_i log-uniform on [1e-3, 1e3]; with probability 0.25, between 1 and
      n of the q_i are set exactly to 0 (Q ≥ 0 may be singular; Q = 0 is JP's);
    - R likewise, always with every eigenvalue in [1e-3, 1e3] (R > 0): condition numbers up
      to 1e6 for both;
    - S = 0 with probability 0.2; otherwise S = Q^{1/2} K R^{1/2} with K a Gaussian (n, m)
      matrix rescaled to spectral norm ρ uniform on [0, 1 − 1e-6). Then

          Q − S R⁻¹ Sᵀ = Q^{1/2} Q^{1/2} − Q^{1/2} K R^{1/2} R⁻¹ R^{1/2} Kᵀ Q^{1/2}
                       = Q^{1/2} (I − K Kᵀ) Q^{1/2} ≥ 0,

      since ‖K‖ < 1 gives I − K Kᵀ > 0. Conversely every admissible (Q, S, R) is of this
      form with K = Q^{+1/2} S R^{-1/2}, ‖K‖ ≤ 1 (Ω ≥ 0 forces range S ⊂ range Q), so the
      draws cover the cone, within the eigenvalue range, up to its boundary ‖K‖ = 1.

    Each weighting is checked by :func:`~gljmpa.planner.weights.constant_weights`; a draw that
    round-off pushes past the check's tolerance (not observed in 10⁵ draws) is redrawn.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness; the result is a deterministic function of its state.
    n, m : int
        State and control dimensions (Q is (n, n), S (n, m), R (m, m)).
    count : int
        Number of weightings, ≥ 0.
    prefix : str
        Names are ``f"{prefix}-{k:03d}"``, k = 0 … count − 1.

    Returns
    -------
    list of LagrangianWeights
        Constant weights.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    for what, value, minimum in (("n", n, 1), ("m", m, 1), ("count", count, 0)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
            raise ValueError(f"{what} must be an integer >= {minimum}, got {value!r}")
    out = []
    for k in range(int(count)):
        name = f"{prefix}-{k:03d}"
        for attempt in range(_MAX_REDRAWS + 1):
            Q, S, R = _draw(rng, int(n), int(m))
            try:
                out.append(constant_weights(Q, S, R, name=name))
                break
            except ValueError:
                if attempt == _MAX_REDRAWS:
                    raise
    return out


# -- the AB family ----------------------------------------------------------------------------


def ab_family_function(alpha: float):
    """(t, x, u, A, B) -> (α AᵀA, α AᵀB, BᵀB), compiled by numba with α a constant.

    The AB family as general function weights (:func:`gljmpa.planner.weights.function_weights`):
    a second, independent route to the weights that :func:`family_weights` computes in the
    sweep directly; the tests compare the two.
    """

    @numba.njit
    def ab_family(t, x, u, A, B):
        At = np.ascontiguousarray(A.T)
        return alpha * (At @ A), alpha * (At @ B), np.ascontiguousarray(B.T) @ B

    return ab_family


def _family_key(family, alpha) -> tuple[str, float]:
    if not isinstance(family, str) or family.upper() not in FAMILIES:
        raise ValueError(f"unknown weighting family {family!r}; choose one of "
                         f"{', '.join(FAMILIES)}")
    if isinstance(alpha, bool) or not isinstance(alpha, int | float | np.floating | np.integer):
        raise ValueError(f"family {family}: alpha must be a number, got {alpha!r}")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and 0.0 <= alpha <= 1.0):
        raise ValueError(f"family {family}: alpha must lie in [0, 1] (admissible only there: "
                         f"Q - S R^-1 S^T = alpha A^T (I - alpha Pi_B) A), got {alpha!r}")
    return family.upper(), alpha + 0.0  # + 0.0: −0.0 → 0.0, one cache entry


#: weights object → (family, α), for weighting_spec
_FAMILY_OF: dict[LagrangianWeights, tuple[str, float]] = {}


@functools.cache
def _family_weights_cached(family: str, alpha: float) -> LagrangianWeights:
    weights = ab_weights(alpha, name=f"{family}(alpha={alpha!r})")
    _FAMILY_OF[weights] = (family, alpha)
    return weights


def family_weights(family: str, alpha: float) -> LagrangianWeights:
    """A member of a family of state-dependent weightings.

    Family ``"AB"``: with A, B of the linearisation (3) along the trajectory,

        Q = α AᵀA,    S = α AᵀB,    R = BᵀB,

    admissible for 0 ≤ α ≤ 1 whenever B has full column rank: with Π_B = B (BᵀB)⁻¹ Bᵀ,

        Q − S R⁻¹ Sᵀ = α AᵀA − α² AᵀB (BᵀB)⁻¹ BᵀA = α Aᵀ (I − α Π_B) A ≥ 0,

    as I − α Π_B has eigenvalues 1 and 1 − α. α = 0 is JP with the control measured by
    ‖B u‖ = ‖g(x) u‖ (Q = S = 0); α = 1 is GLJI(AB) (Table I, J_4).

    The sweep computes these weights directly (:func:`gljmpa.planner.weights.ab_weights`: W' =
    α Z'ᵀZ' + (1 − α)(BP)ᵀ(BP)), so every α shares the compiled kernel; objects are cached
    per (family, α). :func:`ab_family_function` is the same family as general function
    weights, for cross-checks.

    Parameters
    ----------
    family : str
        ``"AB"``.
    alpha : float
        α in [0, 1].

    Returns
    -------
    LagrangianWeights
        Weights of the AB kind named ``"AB(alpha=0.5)"`` (admissible by construction).

    Raises
    ------
    ValueError
        Unknown family, or α not a finite number in [0, 1].
    """
    return _family_weights_cached(*_family_key(family, alpha))


# -- JSON specs -------------------------------------------------------------------------------


def _matches_named(w: LagrangianWeights) -> bool:
    if w.name not in TABLE_I:
        return False
    if w.name == "GLJI_AB":
        return w.kind == WeightKind.AB and w.alpha == 1.0
    if w.kind != WeightKind.CONSTANT:
        return False
    n, m = w.S.shape
    try:
        ref = named_weights(w.name, n, m)
    except ValueError:
        return False
    return all(np.array_equal(getattr(w, key), getattr(ref, key)) for key in "QSR")


def weighting_spec(w: LagrangianWeights) -> dict:
    """A JSON-able description of ``w`` that :func:`weighting_from_spec` rebuilds identically.

    Returns
    -------
    dict
        ``{"kind": "named", "name": …}`` (plus ``"n"``, ``"m"`` when not 3, 2) for Table I
        weights; ``{"kind": "constant", "name", "Q", "S", "R"}`` (nested lists, exact floats)
        for other constant weights; ``{"kind": "family", "family", "alpha"}`` for
        :func:`family_weights`.

    Raises
    ------
    ValueError
        Function weights not built by :func:`family_weights` (their code cannot be described).
    """
    if not isinstance(w, LagrangianWeights):
        raise TypeError(f"expected LagrangianWeights, got {type(w).__name__}")
    if _matches_named(w):
        spec: dict = {"kind": "named", "name": w.name}
        if w.kind == WeightKind.CONSTANT and w.S.shape != (3, 2):
            spec.update(n=int(w.S.shape[0]), m=int(w.S.shape[1]))
        return spec
    if w.kind == WeightKind.CONSTANT:
        return {"kind": "constant", "name": w.name, "Q": w.Q.tolist(), "S": w.S.tolist(),
                "R": w.R.tolist()}
    if w in _FAMILY_OF:
        family, alpha = _FAMILY_OF[w]
        return {"kind": "family", "family": family, "alpha": alpha}
    raise ValueError(f"weights {w.name!r} ({w.kind.name.lower()}) have no spec: only Table I, "
                     "constant and family_weights weightings can be described")


_SPEC_KEYS = {
    "named": ({"kind", "name"}, {"n", "m"}),
    "constant": ({"kind", "name", "Q", "S", "R"}, set()),
    "family": ({"kind", "family", "alpha"}, set()),
}


def weighting_from_spec(spec: dict) -> LagrangianWeights:
    """Rebuild the weighting described by ``spec`` (see :func:`weighting_spec`).

    Raises
    ------
    ValueError
        Not a dict, unknown kind, missing or unknown keys, or values the builders reject
        (unknown Table I name, inadmissible matrices, α ∉ [0, 1]).
    """
    if not isinstance(spec, dict):
        raise ValueError(f"weighting spec must be a dict, got {type(spec).__name__}")
    kind = spec.get("kind")
    if kind not in _SPEC_KEYS:
        raise ValueError(f"weighting spec: unknown kind {kind!r}; expected one of "
                         f"{', '.join(_SPEC_KEYS)}")
    required, optional = _SPEC_KEYS[kind]
    missing = required - spec.keys()
    unknown = spec.keys() - required - optional
    if missing or unknown:
        raise ValueError(f"weighting spec of kind {kind!r}: missing keys {sorted(missing)}, "
                         f"unknown keys {sorted(unknown)}")
    if kind == "named":
        return named_weights(spec["name"], int(spec.get("n", 3)), int(spec.get("m", 2)))
    if kind == "constant":
        return constant_weights(spec["Q"], spec["S"], spec["R"], name=str(spec["name"]))
    return family_weights(spec["family"], spec["alpha"])
