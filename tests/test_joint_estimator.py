"""The joints' Kalman estimate (gljmpa.validation.joint_estimator): its settled variance against
scipy's Riccati solver, and against the spread of its errors on simulated sensors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from gljmpa.validation.joint_estimator import JointEstimator, settled_sigma

DT = 1e-3


@pytest.mark.parametrize("angle_noise,rate_noise", [(1e-4, 1e-4), (1e-3, 1e-5), (1e-5, 1e-2)])
def test_the_settled_variance_is_the_riccati_equations(angle_noise, rate_noise):
    """The random walk θ_k = θ_{k−1} + Δt ω (A = C = 1, Q = (Δt σ_ω)², R = σ_θ²): scipy's DARE
    gives the prior variance M, and the posterior is M R / (M + R)."""
    Q, R = (DT * rate_noise) ** 2, angle_noise ** 2
    M = solve_discrete_are(np.eye(1), np.eye(1), Q * np.eye(1), R * np.eye(1))[0, 0]
    assert settled_sigma(angle_noise, rate_noise, DT) == pytest.approx(
        np.sqrt(M * R / (M + R)), rel=1e-9)


def _run(angle_noise, rate_noise, seconds, joints, seed=0):
    """Errors of the estimate on θ(t) = sin(t + j): measured angles and rates with the noise."""
    rng = np.random.default_rng(seed)
    phase = np.arange(joints, dtype=float)
    estimator = JointEstimator(angle_noise, rate_noise, DT)
    errors = []
    for k in range(round(seconds / DT)):
        t = k * DT
        theta, rate = np.sin(t + phase), np.cos(t + phase)
        got = estimator.update(theta + rng.normal(scale=angle_noise, size=joints),
                               rate + rng.normal(scale=rate_noise, size=joints))
        errors.append(got - theta)
    return np.array(errors)


def test_the_estimates_errors_have_the_settled_spread():
    """200 joints for 20 s: the errors are correlated over about √(R/Q) Δt = 1 s, so each joint
    gives some 10 independent samples after the first 2 s, 3600 in all: the spread's relative
    error is about 1/√(2 · 3600) = 1.2 %; 6 % is five of it. The estimate is 31× better than
    the encoder alone."""
    sigma = 1e-4
    errors = _run(sigma, sigma, 20.0, 200)[2000:]
    want = settled_sigma(sigma, sigma, DT)
    assert errors.std() == pytest.approx(want, rel=0.06)
    assert abs(errors.mean()) < 0.1 * want
    assert sigma / want > 30


def test_without_angle_noise_the_estimate_is_the_measurement_and_exact_rates_integrate():
    rng = np.random.default_rng(1)
    estimator = JointEstimator(0.0, 1e-3, DT)
    for _ in range(5):
        z = rng.normal(size=3)
        np.testing.assert_array_equal(estimator.update(z, rng.normal(size=3)), z)
    # exact rates: the trapezoid of sin(t) over a step errs by Δt³/12 · |θ'''| (1e-10), far
    # below the angle noise (1e-4) that the estimate weighs ever less
    errors = _run(1e-4, 0.0, 5.0, 20)
    assert np.abs(errors[-1000:]).max() < 1e-5
