"""What the plant's momentum law is, learnt from the measured motion (SRC-type robots).

A free-floating robot conserves its angular momentum, K(x)·x' = a3 (model (17): K = (F, G, H)
with F = I + B + C + 2D cos θ2, G = B + C + 2D cos θ2, H = C + D cos θ2). K is linear in the
robot's inertial coefficients, so each measured state and rate gives one linear equation

    I φ' + B (φ' + θ1') + C (φ' + θ1' + θ2') + D cos θ2 (2φ' + 2θ1' + θ2') − a3 = 0

in π = (I, B, C, D, a3). A plant with a payload at the end effector and scaled links is still a
robot of this form (the payload makes link 2 heavier and moves its centre of mass; the first
joint stays at the base's centre of mass), with other coefficients. Scaling π changes neither
f = a3 K/|K|² nor g of (17), so the plant's motion fixes π up to scale only: the base's
inertia I is held at its nominal value and (B, C, D, a3) are found by least squares over every
sample so far. The learnt model is used once the samples determine a3 to 1 % (its standard
error from the residual, σ² (ΦᵀΦ)⁻¹): early in a motion the rates keep nearly fixed ratios and
the equations are close to dependent, so the nominal model serves until then. (A ridge toward
the nominal values was tried: it biased exactly the weakly excited directions and made the
plans worse.) The controller replans with the learnt model; it never reads the plant's
parameters.

How well the law fits is measured against what the measurement noise alone would leave
(:meth:`MomentumIdentifier.fit`). A residual r = K(x)·x' − a3 of the noisy measurement has,
to first order, the variance

    σ_r² |K(x)|² + σ_θ² (D sin θ2 (2φ' + 2θ1' + θ2'))²

(σ_r on each measured rate, σ_θ on θ2, the only angle in K); the fit ratio
χ = (Σ r² / Σ variance)^½ is about 1 when model (17) explains the motion up to the noise, and
well above it when the plant does something (17) has no term for: base drag, which takes
momentum away, a payload off the link's axis, which adds a sin θ2 term. (A floor of
(1e-5 |a3|)² per sample stands for the simulation's own error when there is no noise: the
closed loop on issue 14's plant without noise leaves 6e-7 |a3|.) χ above :data:`FIT_RATIO`
is reported (:mod:`gljmpa.validation.diagnosis`); the law is still used.

Only a model whose reduced form is (17) can be learnt this way (``supports``); any other robot
(an MJCF's or a URDF's tree, the SRC's own MJCF among them) is learnt through its momentum's
barycentric regressor (:mod:`gljmpa.validation.tree_identification`), of which this is the
special case: on the same data the tree's learnt model, read as (17)'s coefficients, gives
these numbers (a test).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["FIT_RATIO", "MomentumIdentifier", "supports"]

#: χ above which the learnt law does not explain the motion. With N ≈ 2·10⁴
#: samples (1 kHz over 20 s) a residual that is only noise gives χ = 1 ± (2N)^-½ ≈ 1 ± 0.005,
#: and the first-order variance is good to a few per cent at σ ≤ 1e-3; twice is no noise.
FIT_RATIO = 2.0


def supports(system) -> bool:
    """Whether ``system`` is model (17) of an SRC-type robot (its parameters (I, B, C, D, a3,
    l1, l2))."""
    robot = getattr(system, "model", None)
    return getattr(robot, "kind", None) == "src" and np.asarray(system.params).size == 7


class MomentumIdentifier:
    """Least squares for (B, C, D, a3) of model (17) from measured states and rates (module
    docstring)."""

    def __init__(self, system, *, angle_noise: float = 0.0, rate_noise: float = 0.0):
        if not supports(system):
            raise ValueError("momentum identification needs an SRC-type model (17)")
        self.angle_noise, self.rate_noise = float(angle_noise), float(rate_noise)
        self.sums = np.zeros(4)  # Σ 1, Σ cos θ2, Σ cos² θ2, Σ (sin θ2 (2φ' + 2θ1' + θ2'))²
        self.system = system
        self.nominal = np.asarray(system.params, dtype=float).copy()
        I, B, C, D, a3 = self.nominal[:5]
        self.scale = np.array([abs(B), abs(C), abs(D), max(abs(a3), 1e-3 * abs(I))])
        self.normal = np.zeros((4, 4))  # Σ rowᵀ row, in scaled unknowns
        self.rhs = np.zeros(4)
        self.rr = 0.0  # Σ (right-hand side)²
        self.samples = 0

    def add(self, x: np.ndarray, xdot: np.ndarray) -> None:
        """One measured state x = (φ, θ1, θ2) and rate x'."""
        phi_r, t1_r, t2_r = (float(v) for v in xdot)
        c2 = math.cos(float(x[2]))
        I = self.nominal[0]
        # B (φ' + θ1') + C (φ' + θ1' + θ2') + D c2 (2φ' + 2θ1' + θ2') − a3 = −I φ'
        row = np.array([phi_r + t1_r, phi_r + t1_r + t2_r, c2 * (2 * phi_r + 2 * t1_r + t2_r),
                        -1.0]) * self.scale
        self.normal += np.outer(row, row)
        self.rhs += row * (-I * phi_r)
        self.rr += (I * phi_r) ** 2
        self.samples += 1
        self.sums += (1.0, c2, c2 * c2,
                      (math.sin(float(x[2])) * (2 * phi_r + 2 * t1_r + t2_r)) ** 2)

    def coefficients(self) -> np.ndarray:
        """(I, B, C, D, a3, l1, l2): the least-squares parameters (the nominal ones while the
        samples do not determine them)."""
        out = self.nominal.copy()
        if self.samples <= 4:
            return out
        z, *_ = np.linalg.lstsq(self.normal, self.rhs, rcond=None)
        out[1:5] = z * self.scale
        return out

    def relative_error(self) -> float:
        """The standard error of the learnt a3 relative to it, from the least-squares residual
        (σ² (ΦᵀΦ)⁻¹); inf before the samples determine it."""
        if self.samples <= 8:
            return math.inf
        try:
            z = np.linalg.solve(self.normal, self.rhs)
            covariance = np.linalg.inv(self.normal)
        except np.linalg.LinAlgError:
            return math.inf
        residual = max(float(z @ self.normal @ z - 2.0 * z @ self.rhs + self.rr), 0.0)
        variance = residual / (self.samples - 4)
        a3 = z[3]
        return math.sqrt(max(variance * covariance[3, 3], 0.0)) / abs(a3) if a3 != 0 else math.inf

    def fit(self) -> dict | None:
        """How the learnt law fits the samples (module docstring): ``residual`` the RMS of
        K(x)·x' − a3 [kg m²/s], ``relative`` it over |a3|, ``noise`` the RMS the measurement
        noise alone would leave, ``ratio`` χ, ``coefficients`` (B, C, D, a3) learnt,
        ``nominal`` theirs in the planner's model, ``moved`` the relative change of each and
        ``moved_max`` the largest; None before the samples determine the law."""
        if self.samples <= 8:
            return None
        z = np.linalg.lstsq(self.normal, self.rhs, rcond=None)[0]
        ssr = max(float(z @ self.normal @ z - 2.0 * z @ self.rhs + self.rr), 0.0)
        I = self.nominal[0]
        B, C, D, a3 = z * self.scale
        u, v, w = I + B + C, B + C, C  # K = (u + 2Dc, v + 2Dc, w + Dc)
        n, sc, scc, sq = self.sums
        k2 = n * (u * u + v * v + w * w) + 2 * D * (2 * u + 2 * v + w) * sc + 9 * D * D * scc
        variance = (self.rate_noise ** 2 * k2 + (self.angle_noise * D) ** 2 * sq
                    + n * (1e-5 * a3) ** 2)
        learnt = np.array([B, C, D, a3])
        nominal = self.nominal[1:5]
        moved = (learnt - nominal) / np.where(nominal != 0, np.abs(nominal), 1.0)
        residual = math.sqrt(ssr / self.samples)
        return {"samples": self.samples, "residual": residual,
                "relative": residual / abs(a3) if a3 != 0 else math.inf,
                "noise": math.sqrt(variance / self.samples),
                "ratio": math.sqrt(ssr / variance) if variance > 0 else math.inf,
                "coefficients": dict(zip("BCD", learnt[:3].tolist(), strict=True))
                | {"a3": float(a3)},
                "nominal": dict(zip("BCD", nominal[:3].tolist(), strict=True))
                | {"a3": float(nominal[3])},
                "moved": dict(zip("BCD", moved[:3].tolist(), strict=True))
                | {"a3": float(moved[3])},
                "moved_max": float(np.max(np.abs(moved)))}

    def momentum_of(self, system) -> tuple:
        """The momentum ``system`` (of model (17)) assumes: (a3,)."""
        return (float(system.params[4]),)

    def learnt_system(self, trust: float = 0.01):
        """The nominal system with the learnt parameters, once a3 is known to ``trust``
        (relative standard error, :meth:`relative_error`); until then the nominal system.
        A law that does not fit (:meth:`fit`) is still used: setting it aside for the nominal
        model was tried and ended further off (base drag 0.5 N s/m, seed 1: 2e-2 and 8e-2 rad
        against 1.9e-3 and 1.3e-3), the learnt law being the nearer of the two."""
        if not self.relative_error() <= trust:
            return self.system
        return dataclasses.replace(self.system, params=self.coefficients())
