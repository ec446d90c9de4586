"""Lagrangian weights (Q, S, R) of the optimal control problem (8), and the inverses of Table I.

The integrand of (8) is ``[ξ; v]ᵀ Ω [ξ; v]`` with ``Ω = [[Q, S], [Sᵀ, R]]``, (n+m) × (n+m).
Admissible weights (Sec. III): ``Q = Qᵀ ≥ 0``, ``R = Rᵀ > 0``, ``Q − S R⁻¹ Sᵀ ≥ 0``.

Three kinds:

- constant matrices, checked once on construction;
- GLJI(AB): ``Q = AᵀA, S = AᵀB, R = BᵀB`` with A, B of the linearisation (3), admissible by
  construction whenever B has full column rank (then ``Q − S R⁻¹ Sᵀ = Aᵀ(I − Π_B)A ≥ 0``);
- a function ``(t, x, u, A, B) -> (Q, S, R)`` compiled with numba, checked along the sweep.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from .names import LABELS, TABLE_I

#: Plot labels in the paper's notation.

#: Relative slack of the eigenvalue tests (round-off in Q − S R⁻¹ Sᵀ, exactly 0 for GLJI2/3).
ADMISSIBILITY_RTOL = 1e-10


class WeightKind(enum.IntEnum):
    """How the sweep computes W (the kernel's ``wkind``); NONE: no weights, W is skipped."""

    CONSTANT = 0
    AB = 1
    FUNCTION = 2
    NONE = 3


def check_admissible(Q: np.ndarray, S: np.ndarray, R: np.ndarray, where: str = "") -> None:
    """Raise ``ValueError`` unless Q = Qᵀ ≥ 0, R = Rᵀ > 0 and Q − S R⁻¹ Sᵀ ≥ 0.

    The message names the violated condition and the offending eigenvalue.
    """
    at = f" {where}" if where else ""
    scale = max(1.0, float(np.max(np.abs(np.block([[Q, S], [S.T, R]])))))
    slack = ADMISSIBILITY_RTOL * scale
    for name, mat in (("Q", Q), ("R", R)):
        if not np.all(np.isfinite(mat)):
            raise ValueError(f"inadmissible weights{at}: {name} is not finite")
        asym = float(np.max(np.abs(mat - mat.T))) if mat.size else 0.0
        if asym > slack:
            raise ValueError(f"inadmissible weights{at}: {name} is not symmetric "
                             f"(max |{name} - {name}ᵀ| = {asym:.3g})")
    if not np.all(np.isfinite(S)):
        raise ValueError(f"inadmissible weights{at}: S is not finite")
    q_min = float(np.linalg.eigvalsh(Q)[0])
    if q_min < -slack:
        raise ValueError(f"inadmissible weights{at}: Q >= 0 fails, smallest eigenvalue of Q "
                         f"is {q_min:.6g}")
    r_min = float(np.linalg.eigvalsh(R)[0])
    if r_min <= slack:
        raise ValueError(f"inadmissible weights{at}: R > 0 fails, smallest eigenvalue of R "
                         f"is {r_min:.6g}")
    schur = Q - S @ np.linalg.solve(R, S.T)
    s_min = float(np.linalg.eigvalsh(0.5 * (schur + schur.T))[0])
    if s_min < -slack:
        raise ValueError(f"inadmissible weights{at}: Q - S R^-1 S^T >= 0 fails, smallest "
                         f"eigenvalue is {s_min:.6g}")


@numba.njit(cache=True)
def _no_weight_function(t, x, u, A, B):  # the function of constant and GLJI(AB) weights
    return np.zeros((x.size, x.size)), np.zeros((x.size, u.size)), np.zeros((u.size, u.size))


@numba.njit(cache=True)
def no_weight_update(t, x, u, A, B, Om, adm):
    """The sweep's Ω update for constant and GLJI(AB) weights: nothing to do."""


def weight_update(function: Callable) -> Callable:
    """The sweep's Ω update for ``function(t, x, u, A, B) -> (Q, S, R)``: fills Ω and tracks
    admissibility in ``adm`` = (min eig Q, its t, min eig R, its t, min eig of
    Q − S R⁻¹ Sᵀ, its t, max asymmetry). Kept out of the kernel proper: it needs LAPACK, whose
    function pointers would stop numba from caching kernels that never use it."""

    @numba.njit
    def update(t, x, u, A, B, Om, adm):
        n = x.size
        Qt, St, Rt = function(t, x, u, A, B)
        Om[:n, :n] = Qt
        Om[:n, n:] = St
        Om[n:, :n] = St.T
        Om[n:, n:] = Rt
        asym = max(np.max(np.abs(Qt - Qt.T)), np.max(np.abs(Rt - Rt.T)))
        adm[6] = max(adm[6], asym)
        Qs = 0.5 * (Qt + Qt.T)
        Rs = 0.5 * (Rt + Rt.T)
        qmin = np.linalg.eigvalsh(Qs)[0]
        rmin = np.linalg.eigvalsh(Rs)[0]
        if qmin < adm[0]:
            adm[0] = qmin
            adm[1] = t
        if rmin < adm[2]:
            adm[2] = rmin
            adm[3] = t
        if rmin > 0.0:
            schur = Qs - St @ np.linalg.solve(Rs, np.ascontiguousarray(St.T))
            smin = np.linalg.eigvalsh(0.5 * (schur + schur.T))[0]
            if smin < adm[4]:
                adm[4] = smin
                adm[5] = t

    return update


@dataclass(frozen=True, eq=False)
class LagrangianWeights:
    """One choice of (Q, S, R), i.e. one Jacobian inverse of the GLJI family.

    Build with :func:`named_weights`, :func:`constant_weights` or :func:`function_weights`.
    """

    name: str
    kind: WeightKind
    Q: np.ndarray | None = None  # (n, n), constant kind only
    S: np.ndarray | None = None  # (n, m)
    R: np.ndarray | None = None  # (m, m)
    function: Callable = _no_weight_function  # (t, x, u, A, B) -> (Q, S, R), function kind only
    update: Callable = no_weight_update  # the sweep's Ω update (see weight_update)
    label: str = ""
    alpha: float = 1.0  # AB kind: Q = α AᵀA, S = α AᵀB, R = BᵀB, α in [0, 1] (1: GLJI(AB))

    @functools.cached_property
    def omega(self) -> np.ndarray:
        """Ω = [[Q, S], [Sᵀ, R]], (n+m, n+m), for constant weights (zeros(0, 0) otherwise)."""
        if self.kind != WeightKind.CONSTANT:
            return np.zeros((0, 0))
        return np.ascontiguousarray(np.block([[self.Q, self.S], [self.S.T, self.R]]))

    def check_dimensions(self, n: int, m: int) -> None:
        """Raise ``ValueError`` if constant weights do not fit a system with these n, m, or if
        the AB family meets more inputs than states (R = BᵀB of the n × m input matrix B has
        rank ≤ n < m, so it is never positive definite)."""
        if self.kind == WeightKind.AB and m > n:
            raise ValueError(f"inadmissible weights {self.name!r}: R = B^T B is singular for "
                             f"a system with m = {m} inputs and n = {n} states (rank B <= n); "
                             "the AB family needs m <= n")
        if self.kind != WeightKind.CONSTANT:
            return
        want = {"Q": (n, n), "S": (n, m), "R": (m, m)}
        for key, shape in want.items():
            got = getattr(self, key).shape
            if got != shape:
                raise ValueError(f"weights {self.name!r}: {key} has shape {got}, the system "
                                 f"needs {shape} (n = {n}, m = {m})")

    def to_dict(self) -> dict:
        out: dict = {"name": self.name, "kind": self.kind.name.lower()}
        if self.kind == WeightKind.CONSTANT:
            out.update(Q=self.Q.tolist(), S=self.S.tolist(), R=self.R.tolist())
        if self.kind == WeightKind.AB:
            out["alpha"] = self.alpha
        return out


def _as_matrix(value, name: str) -> np.ndarray:
    mat = np.array(value, dtype=float, ndmin=2)
    if mat.ndim != 2:
        raise ValueError(f"weights: {name} must be a 2-D matrix, got {mat.ndim} dimensions")
    return mat


def constant_weights(Q, S, R, *, name: str = "custom", label: str | None = None
                     ) -> LagrangianWeights:
    """Constant weights, checked for admissibility now.

    Parameters
    ----------
    Q : (n, n) array_like
    S : (n, m) array_like
    R : (m, m) array_like

    Raises
    ------
    ValueError
        Inconsistent shapes, or an admissibility condition fails (named in the message).
    """
    Q, S, R = _as_matrix(Q, "Q"), _as_matrix(S, "S"), _as_matrix(R, "R")
    n, m = Q.shape[0], R.shape[0]
    if Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"weights {name!r}: Q and R must be square, got {Q.shape} and {R.shape}")
    if S.shape != (n, m):
        raise ValueError(f"weights {name!r}: S must be {n} x {m} to match Q {Q.shape} and "
                         f"R {R.shape}, got {S.shape}")
    check_admissible(Q, S, R, where=f"{name!r}")
    for mat in (Q, S, R):
        mat.flags.writeable = False
    return LagrangianWeights(name=name, kind=WeightKind.CONSTANT, Q=Q, S=S, R=R,
                             label=label if label is not None else name)


def function_weights(function: Callable, *, name: str = "custom",
                     label: str | None = None) -> LagrangianWeights:
    """Weights that depend on (t, x, u, A, B); admissibility is checked along every sweep.

    ``function(t, x, u, A, B) -> (Q, S, R)`` must be numba-compilable (plain numpy code);
    it is compiled here if it is not a numba dispatcher already.
    """
    if not callable(function):
        raise TypeError(f"weights {name!r}: function must be callable")
    if not isinstance(function, numba.core.registry.CPUDispatcher):
        function = numba.njit(function)
    return LagrangianWeights(name=name, kind=WeightKind.FUNCTION, function=function,
                             update=weight_update(function),
                             label=label if label is not None else name)


def ab_weights(alpha: float = 1.0, *, name: str | None = None) -> LagrangianWeights:
    """GLJI(AB) (Table I, J_4) and its family: Q = α AᵀA, S = α AᵀB, R = BᵀB.

    Then [Z; P]ᵀ Ω [Z; P] = α Z'ᵀ Z' + (1 − α) (B P)ᵀ (B P), with Z' = A Z + B P, which the
    sweep computes directly. Admissible for 0 ≤ α ≤ 1 (B of full column rank): with
    Π_B = B (BᵀB)⁻¹ Bᵀ, Q − S R⁻¹ Sᵀ = α Aᵀ (I − α Π_B) A ≥ 0. α = 1 is GLJI(AB).

    Raises
    ------
    ValueError
        α is not a finite number in [0, 1].
    """
    if isinstance(alpha, bool) or not isinstance(alpha, int | float | np.floating | np.integer):
        raise ValueError(f"AB weights: alpha must be a number, got {alpha!r}")
    alpha = float(alpha) + 0.0
    if not (math.isfinite(alpha) and 0.0 <= alpha <= 1.0):
        raise ValueError(f"AB weights: alpha must lie in [0, 1] (admissible only there: "
                         f"Q - S R^-1 S^T = alpha A^T (I - alpha Pi_B) A), got {alpha!r}")
    if name is None:
        name = "GLJI_AB" if alpha == 1.0 else f"AB(alpha={alpha!r})"
    return LagrangianWeights(name=name, kind=WeightKind.AB, alpha=alpha,
                             label=LABELS["GLJI_AB"] if name == "GLJI_AB" else name)


def named_weights(name: str, n: int = 3, m: int = 2) -> LagrangianWeights:
    """One of the inverses of Table I by name, for a system with n states and m inputs.

    ``JP`` and ``LJI`` fit any (n, m); ``GLJI_AB`` needs n ≥ m to be admissible (R = BᵀB > 0,
    refused when it is planned with, :meth:`LagrangianWeights.check_dimensions`); ``GLJI1``
    needs n ≥ m (S = [I_m; 0]); ``GLJI2`` and ``GLJI3`` are defined by the paper for
    n = 3, m = 2 only.
    """
    key = name.upper()
    if key not in TABLE_I:
        raise ValueError(f"unknown inverse {name!r}; choose one of {', '.join(TABLE_I)}")
    label = LABELS[key]
    eye_n, eye_m = np.eye(n), np.eye(m)
    if key == "GLJI_AB":
        return ab_weights()
    if key == "JP":
        return constant_weights(np.zeros((n, n)), np.zeros((n, m)), eye_m, name=key, label=label)
    if key == "LJI":
        return constant_weights(eye_n, np.zeros((n, m)), eye_m, name=key, label=label)
    if key == "GLJI1":
        if n < m:
            raise ValueError(f"GLJI1 needs n >= m (S = [I_m; 0]), got n = {n}, m = {m}")
        return constant_weights(eye_n, np.eye(n, m), eye_m, name=key, label=label)
    if (n, m) != (3, 2):
        raise ValueError(f"{key} is defined in Table I for n = 3, m = 2 only, got n = {n}, m = {m}")
    if key == "GLJI2":
        Q = np.array([[1.0, 0, 1], [0, 1, 0], [1, 0, 1]])
        S = np.array([[1.0, 0], [0, 1], [1, 0]])
    else:  # GLJI3
        Q = np.array([[1.0, 0, 0], [0, 1, 1], [0, 1, 1]])
        S = np.array([[1.0, 0], [0, 1], [0, 1]])
    return constant_weights(Q, S, eye_m, name=key, label=label)


def defined_inverses(n: int, m: int) -> list[str]:
    """The inverses of Table I defined for a system with n states and m inputs, in Table I's
    order (:func:`named_weights` says which need what)."""
    return [name for name in TABLE_I
            if not (name in ("GLJI1", "GLJI_AB") and n < m)
            and not (name in ("GLJI2", "GLJI3") and (n, m) != (3, 2))]


def resolve_weights(inverse: str | LagrangianWeights, n: int, m: int) -> LagrangianWeights:
    """Accept a Table I name or a :class:`LagrangianWeights`, and check it fits (n, m)."""
    weights = named_weights(inverse, n, m) if isinstance(inverse, str) else inverse
    if not isinstance(weights, LagrangianWeights):
        raise TypeError(f"inverse must be a Table I name or LagrangianWeights, got "
                        f"{type(inverse).__name__}")
    weights.check_dimensions(n, m)
    return weights
