"""Control bases: u(t) = P(t) λ with P = blockdiag(P_b, …, P_b), eq. (11).

The paper's basis is the truncated Fourier series
``P_b(t) = (1, sin ωt, cos ωt, …, sin pωt, cos pωt)``, ω = 2π/T. It is used *as listed* by
default (docs/conventions.md §1), so λ0 = (0, 0.04, 0, 0, 0, 0, 0.04, 0, 0, 0) means
u1 = u2 = 0.04 sin ωt. The orthonormal variant scales the functions by 1/√T and √(2/T) so that
∫ P_bᵀ P_b dt = I.

λ is input-major: ``λ[i * size + k]`` multiplies the k-th basis function in control u_i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np


@numba.njit(cache=True)
def fourier_evaluate(t, params, out):
    """Fill ``out`` (size,) with P_b(t); ``params = (ω, c_0, …, c_{size-1})`` (scales)."""
    omega = params[0]
    out[0] = params[1]
    harmonics = (out.size - 1) // 2
    for j in range(1, harmonics + 1):
        angle = j * omega * t
        out[2 * j - 1] = params[2 * j] * math.sin(angle)
        out[2 * j] = params[2 * j + 1] * math.cos(angle)


@dataclass(frozen=True, kw_only=True)
class FourierBasis:
    """Truncated Fourier basis on [0, T] with ``harmonics`` harmonics (size 2·harmonics + 1).

    Parameters
    ----------
    T : float
        Control horizon, > 0. ω = 2π/T.
    harmonics : int
        Number of harmonics p ≥ 0 (the paper: 2, i.e. 5 functions per input).
    orthonormal : bool
        False (default): the paper's functions as listed. True: scaled so ∫ P_bᵀ P_b dt = I.
    """

    T: float
    harmonics: int = 2
    orthonormal: bool = False
    scale: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.T) and self.T > 0):
            raise ValueError(f"FourierBasis: horizon T must be positive and finite, got {self.T!r}")
        if isinstance(self.harmonics, bool) or not isinstance(self.harmonics, int | np.integer):
            raise ValueError(f"FourierBasis: harmonics must be an integer, got {self.harmonics!r}")
        if self.harmonics < 0:
            raise ValueError(f"FourierBasis: harmonics must be >= 0, got {self.harmonics}")
        object.__setattr__(self, "harmonics", int(self.harmonics))
        scale = np.ones(self.size)
        if self.orthonormal:
            scale[0] = 1.0 / math.sqrt(self.T)
            scale[1:] = math.sqrt(2.0 / self.T)
        scale.flags.writeable = False
        object.__setattr__(self, "scale", scale)

    @property
    def size(self) -> int:
        """Number of functions per input, p + 1 in the paper's notation."""
        return 2 * self.harmonics + 1

    @property
    def omega(self) -> float:
        """Base frequency ω = 2π/T."""
        return 2.0 * math.pi / self.T

    @property
    def kernel(self):
        """The compiled evaluator ``(t, params, out) -> None`` used by the sweep."""
        return fourier_evaluate

    @property
    def kernel_params(self) -> np.ndarray:
        return np.concatenate(([self.omega], self.scale))

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        """P_b at time(s) t: (size,) for a scalar, (len(t), size) for an array (time-major)."""
        t_arr = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t_arr)[:, None]
        j = np.arange(1, self.harmonics + 1)[None, :]
        values = np.empty((tt.shape[0], self.size))
        values[:, 0] = 1.0
        values[:, 1::2] = np.sin(j * self.omega * tt)
        values[:, 2::2] = np.cos(j * self.omega * tt)
        values *= self.scale
        return values[0] if t_arr.ndim == 0 else values

    def derivative(self, t: float | np.ndarray) -> np.ndarray:
        """dP_b/dt at time(s) t, same shapes as :meth:`evaluate`."""
        t_arr = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t_arr)[:, None]
        jw = np.arange(1, self.harmonics + 1)[None, :] * self.omega
        values = np.zeros((tt.shape[0], self.size))
        values[:, 1::2] = jw * np.cos(jw * tt)
        values[:, 2::2] = -jw * np.sin(jw * tt)
        values *= self.scale
        return values[0] if t_arr.ndim == 0 else values

    def P(self, t: float, m: int) -> np.ndarray:
        """P(t) = blockdiag(P_b(t), …, P_b(t)), (m, m·size) — eq. (11)."""
        return np.kron(np.eye(m), self.evaluate(float(t))[None, :])

    def controls(self, lam: np.ndarray, t: np.ndarray, m: int) -> np.ndarray:
        """u(t) = P(t) λ on a time grid: (len(t), m), time-major."""
        lam = np.asarray(lam, dtype=float).reshape(m, self.size)
        return self.evaluate(np.atleast_1d(t)) @ lam.T

    def control_rates(self, lam: np.ndarray, t: np.ndarray, m: int) -> np.ndarray:
        """u'(t) = P'(t) λ on a time grid: (len(t), m), time-major."""
        lam = np.asarray(lam, dtype=float).reshape(m, self.size)
        return self.derivative(np.atleast_1d(t)) @ lam.T

    def gram(self) -> np.ndarray:
        """∫_0^T P_bᵀ P_b dt, (size, size): diag(T, T/2, …) as listed, I when orthonormal."""
        diagonal = np.full(self.size, self.T / 2.0)
        diagonal[0] = self.T
        return np.diag(diagonal * self.scale**2)

    def to_dict(self) -> dict:
        return {"kind": "fourier", "T": self.T, "harmonics": self.harmonics,
                "orthonormal": self.orthonormal}


@numba.njit(cache=True)
def tail_evaluate(t, params, out):
    """P_b(t + t0) of a Fourier basis; ``params = (t0, ω, c_0, …)`` (:class:`TailBasis`)."""
    fourier_evaluate(t + params[0], params[1:], out)


@dataclass(frozen=True)
class TailBasis:
    """The part of ``basis`` on [start, basis.T], as a basis on [0, basis.T − start]: P(t) is
    ``basis``'s P(start + t), so the coefficients λ of a plan on the whole horizon describe the
    same controls on its tail. Replanning from a measured state at time ``start`` warm-starts
    from the current plan's λ this way (gljmpa.validation.replanning)."""

    basis: FourierBasis
    start: float

    def __post_init__(self) -> None:
        if not isinstance(self.basis, FourierBasis):
            raise ValueError(f"TailBasis: the basis must be a FourierBasis, got "
                             f"{type(self.basis).__name__}")
        if not (math.isfinite(self.start) and 0.0 <= self.start < self.basis.T):
            raise ValueError(f"TailBasis: start must lie in [0, T) = [0, {self.basis.T:g}), "
                             f"got {self.start!r}")

    @property
    def T(self) -> float:
        return self.basis.T - self.start

    @property
    def size(self) -> int:
        return self.basis.size

    @property
    def kernel(self):
        return tail_evaluate

    @property
    def kernel_params(self) -> np.ndarray:
        return np.concatenate(([self.start], self.basis.kernel_params))

    def evaluate(self, t: float | np.ndarray) -> np.ndarray:
        return self.basis.evaluate(np.asarray(t, dtype=float) + self.start)

    def derivative(self, t: float | np.ndarray) -> np.ndarray:
        return self.basis.derivative(np.asarray(t, dtype=float) + self.start)

    def P(self, t: float, m: int) -> np.ndarray:
        return self.basis.P(float(t) + self.start, m)

    def controls(self, lam: np.ndarray, t: np.ndarray, m: int) -> np.ndarray:
        return self.basis.controls(lam, np.atleast_1d(t) + self.start, m)

    def control_rates(self, lam: np.ndarray, t: np.ndarray, m: int) -> np.ndarray:
        return self.basis.control_rates(lam, np.atleast_1d(t) + self.start, m)

    def gram(self) -> np.ndarray:
        """∫_0^T' P_bᵀ P_b dt over the tail (size, size), T' = T − start: Gauss–Legendre with
        32 + 4·size nodes, exact to round-off for these trigonometric polynomials (of degree
        2K in ωt, over at most a period: a rule of n nodes integrates them to e^{-n} and
        better once n exceeds about πK)."""
        nodes, weights = np.polynomial.legendre.leggauss(32 + 4 * self.size)
        half = 0.5 * self.T
        P = np.atleast_2d(self.evaluate(half * (nodes + 1.0)))
        return half * (P.T * weights) @ P

    def to_dict(self) -> dict:
        return {"kind": "fourier_tail", "start": self.start, **self.basis.to_dict()}
