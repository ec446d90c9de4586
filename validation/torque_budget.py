"""The controller within the motors' limits: gains the sensors' noise cannot saturate, and a
feedback that is scaled, not clipped, where a limit binds.

The executor's command is τ = τ_ff + τ_fb with τ_fb = H (k_p (θ_d − θ_m) + k_d (θ'_d − θ'_m))
(:mod:`gljmpa.validation.execution`). Two things go wrong on motors far weaker than the arm's
inertia couplings (SPOT's wrist: 0.0002 N m, against 0.02 N m at the shoulder), both measured
on SPOT with issue 14's plant (docs/conventions.md §19):

- **Noise through stiff gains.** The measured angles carry noise n_θ (σ_θ), the rates n_ω
  (σ_ω), independent per joint and control period. Joint i's feedback then carries

      σ_τ,i = ‖H_i‖ √(k_p² σ_θ² + k_d² σ_ω²)                                     (N)

  (H_i the i-th row of the arm's free-floating inertia). With ω = 100 rad/s and σ = 1e-4 rad
  that is 2000× SPOT's wrist limit: the motor saturated for the whole run. The gains are
  lowered, k_p r², k_d r with one r ∈ (0, 1] for all joints (the damping ratio kept), to the
  largest r with :data:`NOISE_SIGMAS` σ_τ,i within :data:`NOISE_SHARE` of the joint's margin,
  its limit less the plan's peak feedforward, over the plan's configurations. The rest of the
  margin is the feedback's for the model's error. Unlimited motors keep the gains as given.
  σ_θ, σ_ω are the sensors' (their datasheet's), as the identification uses them.
- **Clipping turns the feedback.** MuJoCo clips each motor on its own, so a saturated wrist
  stops taking its share of a correction that the inertia couples across the joints, and the
  arm moves in a direction nobody commanded (its errors grew, and the next replan asked for
  more: 13× the wrist's limit for a whole second). Instead the whole feedback is scaled,
  τ = τ_ff + s τ_fb with the largest s ∈ [0, 1] that keeps every motor within its limit
  (:func:`feedback_scale`): the commanded acceleration keeps its direction, only its size
  is cut. A joint whose feedforward alone exceeds its limit cannot be helped by s and is left
  to MuJoCo's clipping (the run says ``plan over the limit``).
- **A replan the motors cannot switch to.** A replan's plan starts with rates u_new(t) where
  the plan in charge has u(t); the arm reaches them no faster than its motors allow, in
  T_s = max_i |(H Δu)_i| / (limit_i − |τ_ff,i|) (:func:`switch_time`), and meanwhile it does
  not follow the new plan. A replan with T_s above :data:`CATCH_UP_SHARE` of the horizon left
  is not applied (status ``switch too slow``). Measured on SPOT (GLJI_AB, seed 5): the
  replans of its last 2 s, on a 40 s plan's Fourier tail that is nearly degenerate over so short
  a window, stepped λ by 4 and 18 to correct errors of 2e-4 and 1e-3, needed T_s = 16 % and
  35 % of what was left, held the wrist at its limit to the end and left the end effector 1 cm
  off; every earlier replan needed at most 3.4 %.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CATCH_UP_SHARE", "NOISE_SHARE", "NOISE_SIGMAS", "feedback_scale", "gain_scale",
           "switch_time"]

#: The noise's feedback torque counted at this many σ (99.7 % of control periods within).
NOISE_SIGMAS = 3.0
#: The share of each motor's margin (limit − peak feedforward) the noise may take.
NOISE_SHARE = 0.5
#: A replan is not applied when the motors need more than this share of the horizon left to
#: bring the joints to its rates (:func:`switch_time`).
CATCH_UP_SHARE = 0.1


def gain_scale(row_norms: np.ndarray, limits: np.ndarray, peaks: np.ndarray, kp: float,
               kd: float, angle_noise: float, rate_noise: float) -> float:
    """The largest r ∈ (0, 1] with NOISE_SIGMAS σ_τ,i ≤ NOISE_SHARE (limit_i − peak_i) for
    every joint i under the gains k_p r², k_d r (module docstring, (N)).

    ``row_norms`` are max ‖H_i‖ over the plan, ``peaks`` its max |τ_ff,i|; a joint without a
    limit (inf), or whose feedforward alone reaches its limit, sets no bound. 1 when no joint
    bounds it or the sensors have no noise."""
    A = (kp * angle_noise) ** 2  # σ_τ,i² / ‖H_i‖² = A r⁴ + B r²
    B = (kd * rate_noise) ** 2
    z = 1.0  # r²
    for norm, limit, peak in zip(row_norms, limits, peaks, strict=True):
        margin = limit - peak
        if not math.isfinite(limit) or margin <= 0 or norm <= 0 or A + B == 0:
            continue
        b2 = (NOISE_SHARE * margin / (NOISE_SIGMAS * norm)) ** 2  # A z² + B z ≤ b²
        root = b2 / B if A == 0 else (-B + math.sqrt(B * B + 4.0 * A * b2)) / (2.0 * A)
        z = min(z, root)
    return math.sqrt(z)


def switch_time(H: np.ndarray, rate_change: np.ndarray, tau_ff: np.ndarray,
                limits: np.ndarray) -> float:
    """T_s [s] (module docstring): the time the motors need at their limits, beyond the new
    plan's feedforward ``tau_ff``, to change the joints' rates by ``rate_change`` through the
    arm's inertia ``H``; inf when a motor has no margin left, 0 for unlimited motors."""
    need = np.abs(H @ rate_change)
    margin = limits - np.abs(tau_ff)
    with np.errstate(divide="ignore", invalid="ignore"):
        times = np.where(need == 0, 0.0, np.where(margin > 0, need / margin, math.inf))
    return float(np.max(times, initial=0.0))


def feedback_scale(tau_ff: np.ndarray, tau_fb: np.ndarray, limits: np.ndarray) -> float:
    """The largest s ∈ [0, 1] with |τ_ff,i + s τ_fb,i| ≤ limit_i for every joint whose
    feedforward is within its limit (module docstring)."""
    total = tau_ff + tau_fb
    over = (np.abs(total) > limits) & (np.abs(tau_ff) < limits)
    if not np.any(over):
        return 1.0
    room = limits[over] - np.sign(tau_fb[over]) * tau_ff[over]  # > 0: the feedforward fits
    return float(min(1.0, np.min(room / np.abs(tau_fb[over]))))
