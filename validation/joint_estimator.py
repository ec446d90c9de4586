"""The arm's joint angles estimated from both sensors: the encoder's angle and the measured
rate, fused by a Kalman filter per joint.

The controller measures every control period Δt the angle z_k = θ_k + n_θ (σ_θ) and the rate
ω_k = θ'_k + n_ω (σ_ω), independent white noises (:mod:`gljmpa.validation.plant`). The rate
drives the angle, θ_k = θ_{k−1} + Δt (ω_{k−1} + ω_k)/2 (the trapezoid, whose own error
Δt³ θ'''/12 is negligible beside the noise), so each joint is a scalar random walk with
process noise Q = (Δt σ_ω)² per period (successive trapezoids share a rate, and over many
periods their noises add to Δt Σ n_ω: Δt² σ_ω² a period) and measurement noise R = σ_θ².
The Kalman filter is then

    θ⁻ = θ̂_{k−1} + Δt (ω_{k−1} + ω_k)/2,  P⁻ = P + Q,
    K = P⁻ / (P⁻ + R),  θ̂_k = θ⁻ + K (z_k − θ⁻),  P = (1 − K) P⁻,                (KF)

from θ̂_0 = z_0, P = R. Its variance settles at P_∞ = M R / (M + R) with
M = (Q + √(Q² + 4 Q R)) / 2 (the Riccati equation's fixed point, :func:`settled_sigma`): with
σ_θ = σ_ω = 1e-4 at 1 kHz, √P_∞ = 3.2e-6 rad, 31× below the encoder's noise, which is what
the feedback's gains then have to tolerate (:mod:`gljmpa.validation.torque_budget`). With no
angle noise the estimate is the measured angle; with no rate noise the rates are integrated
exactly and the angle measurement is weighted ever less.

The base's orientation and every rate are used as measured, and the identification reads the
raw measurements (its noise model is white noise).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["JointEstimator", "settled_sigma"]


def settled_sigma(angle_noise: float, rate_noise: float, dt: float) -> float:
    """√P_∞ of (KF) (module docstring) [rad]: the estimate's settled standard deviation."""
    Q, R = (dt * rate_noise) ** 2, angle_noise ** 2
    if R == 0 or Q == 0:
        return 0.0
    M = 0.5 * (Q + math.sqrt(Q * Q + 4.0 * Q * R))
    return math.sqrt(M * R / (M + R))


class JointEstimator:
    """(KF) for every arm joint at once (module docstring)."""

    def __init__(self, angle_noise: float, rate_noise: float, dt: float):
        self.Q, self.R, self.dt = (dt * rate_noise) ** 2, angle_noise ** 2, float(dt)
        self.theta: np.ndarray | None = None  # θ̂
        self.rate: np.ndarray | None = None  # the last measured rate
        self.P = self.R

    def update(self, angle: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """θ̂_k from this period's measured angles and rates (a copy)."""
        angle, rate = np.asarray(angle, dtype=float), np.asarray(rate, dtype=float)
        if self.theta is None or self.R == 0:
            self.theta = angle.copy()
        else:
            predicted = self.theta + 0.5 * self.dt * (self.rate + rate)
            P_minus = self.P + self.Q
            K = P_minus / (P_minus + self.R)
            self.theta = predicted + K * (angle - predicted)
            self.P = (1.0 - K) * P_minus
        self.rate = rate.copy()
        return self.theta.copy()
