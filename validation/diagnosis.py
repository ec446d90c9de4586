"""What a run on the plant saw, in words: the causes a closed loop that misses its tolerance is
checked for (issue 24: no silent failure).

A journal row (:func:`gljmpa.validation.execution_task.row_of`) carries the measurements; this
turns them into findings, ``{"cause": …, "detail": …}``:

- ``diverged``: MuJoCo's simulation blew up; there are no final errors.
- ``saturation``: the commanded torque exceeded the torque limit for some time (the motors
  gave the limit, not what the controller asked), and ``plan over the limit``: the plan as made
  already needs more feedforward than the limit.
- ``limited feedback``: the feedback was scaled down for some time to keep every motor within
  its limit (:func:`~gljmpa.validation.torque_budget.feedback_scale`); on a miss, ``low gains``:
  the PD gains were lowered so the sensors' noise fits the motors' limits
  (:func:`~gljmpa.validation.torque_budget.gain_scale`), and the joints track more loosely.
- ``friction``: the plant's joint friction at the plan's peak rates needs more than a motor's
  limit: no controller within the limits follows the plan at its speed.
- ``joint limit``, ``rate limit``: the plant's joints left the problem's ranges, or turned
  faster than its rate limits (what the plant did, not what was planned).
- ``rejected replans``: replans that left the plan in charge, counted by status (one whose
  feedforward needs more than the limit is ``over the torque limit``, one whose rates the motors
  would take too long to reach ``switch too slow``, one that would arrive after T
  ``too late``).
- ``learnt model not planned``: replans on the learnt model that failed and were made on the
  nominal model instead.
- ``latency``: replanning instants skipped because the last replan was still being computed
  (``--replan-latency``).
- ``model fit``: the momentum law learnt from the motion leaves a residual more than
  :data:`FIT_RATIO` times what the measurement noise explains
  (:meth:`~gljmpa.validation.identification.MomentumIdentifier.fit` for model (17),
  :meth:`~gljmpa.validation.tree_identification.TreeIdentifier.fit` for any tree): the plant
  does something the law has no term for (drag, a contact with the world, for model (17) a
  payload off the link's axis), and replans that "converged" did so on a wrong model.
- ``nominal model``: a miss with nothing learnt (``--no-identify``, a motion too short, or a
  learnt tree with a body of no positive mass: the reason is given): the replans planned on the
  nominal model.
- ``noise``: :data:`NOISE_SIGMAS` σ of the measured base angle reach the tolerance: the last
  replan starts from a state measured about that far off, and nothing after it corrects that.

A run that misses with none of these is said to (``unexplained``).
"""

from __future__ import annotations

import math

from .identification import FIT_RATIO

__all__ = ["FIT_RATIO", "NOISE_SIGMAS", "findings", "within"]

#: σ of the measured base angle times this reaching the tolerance: noise-limited.
NOISE_SIGMAS = 3.0


def within(row: dict, ee_tol: float, phi_tol: float) -> bool:
    """Whether the closed loop ended within both tolerances (a diverged run did not)."""
    ee, phi = row.get("closed_ee_error"), row.get("closed_phi_error")
    return (row.get("run_status", "ok") == "ok" and ee is not None and phi is not None
            and ee <= ee_tol and phi <= phi_tol)


def _g(value: float) -> str:
    return f"{value:.3g}"


def findings(row: dict, ee_tol: float, phi_tol: float) -> list[dict]:
    """The findings of one row (module docstring); a run within its tolerances that saw
    saturation or rejected replans still says so."""
    out = []
    if row.get("run_status", "ok") != "ok":
        out.append({"cause": "diverged", "detail": row.get("message") or "diverged"})
    limit = row.get("torque_limit")
    for loop in ("open", "closed"):
        seconds = row.get(f"{loop}_saturated_seconds") or 0.0
        if limit is not None and seconds > 0:
            out.append({"cause": "saturation", "detail":
                        f"{'replanned' if loop == 'closed' else 'open loop'}: the commanded "
                        f"torque exceeded the limit {_g(limit)} N m (the tightest motor's) for "
                        f"{_g(seconds)} s, peak {_g(row.get(f'{loop}_peak_torque') or 0.0)} N m "
                        f"(applied: the limit)"})
    for loop in ("open", "closed"):
        seconds = row.get(f"{loop}_scaled_seconds") or 0.0
        if seconds > 0:
            out.append({"cause": "limited feedback", "detail":
                        f"{'replanned' if loop == 'closed' else 'open loop'}: the feedback was "
                        f"scaled down for {_g(seconds)} s to keep every motor within its limit "
                        f"(the commanded acceleration's direction kept, its size cut)"})
    friction = row.get("friction_over_limit") or 0.0
    if friction > 1:
        out.append({"cause": "friction", "detail":
                    f"the plant's joint friction at the plan's peak rates needs {_g(friction)}× "
                    f"a motor's limit: no controller within the limits follows the plan at its "
                    f"speed"})
    for loop in ("open", "closed"):
        run = "replanned" if loop == "closed" else "open loop"
        margin, ratio = row.get(f"{loop}_joint_margin"), row.get(f"{loop}_rate_ratio")
        if margin is not None and margin < 0:
            out.append({"cause": "joint limit", "detail":
                        f"{run}: a joint went {_g(-margin)} rad beyond its range"})
        if ratio is not None and ratio > 1:
            out.append({"cause": "rate limit", "detail":
                        f"{run}: a joint turned at {_g(ratio)}× its rate limit"})
    plan_peak = row.get("plan_peak_feedforward")
    over = row.get("plan_over_limit")
    if over is None:  # a row from before per-motor limits
        over = limit is not None and plan_peak is not None and plan_peak > limit
    if over:
        out.append({"cause": "plan over the limit", "detail":
                    f"the plan as made needs {_g(plan_peak)} N m of feedforward, above the "
                    f"limit {_g(limit)} N m"})
    reasons = row.get("rejected_reasons") or {}
    if reasons:
        total = sum(reasons.values())
        listed = ", ".join(f"{n} {status}" for status, n in reasons.items())
        out.append({"cause": "rejected replans", "detail":
                    f"{total} of {row.get('replans', total)} replans rejected ({listed}); the "
                    f"plan in charge stayed"})
    skipped = row.get("skipped_replans") or 0
    if skipped:
        out.append({"cause": "latency", "detail":
                    f"{skipped} replanning instants skipped while a replan was still being "
                    f"computed (median latency {_g(row.get('replan_latency_median') or 0.0)} "
                    f"s): the plan in charge stayed longer"})
    fallbacks = row.get("learnt_fallbacks") or 0
    if fallbacks:
        out.append({"cause": "learnt model not planned", "detail":
                    f"{fallbacks} replans on the learnt model failed (singular or inaccurate: "
                    f"it asks for a larger correction than the nominal model) and were made on "
                    f"the nominal model: those replans did not use what was learnt"})
    fit = row.get("identification")
    tree = bool(fit) and "rank" in fit  # any tree's identification, else model (17)'s
    if fit and fit.get("ratio") is not None and fit["ratio"] > FIT_RATIO:
        law = (f"the momentum law (its {fit['rank']} identifiable combinations of the inertial "
               f"parameters and momentum)" if tree else "the momentum law (17)")
        out.append({"cause": "model fit", "detail":
                    f"{law} learnt from the motion leaves a residual "
                    f"{_g(fit['ratio'])}× what the measurement noise explains "
                    f"({_g(fit['relative'])} of the momentum), its coefficients moved up to "
                    f"{fit['moved_max']:.0%} from nominal: an effect the model lacks (base "
                    f"drag, a contact, a payload off the link's axis), so the replans, converged "
                    f"or not, planned on a model that is not the plant's"})
    missed = not within(row, ee_tol, phi_tol)
    gain = row.get("gain_scale")
    if missed and gain is not None and gain < 1:
        out.append({"cause": "low gains", "detail":
                    f"the PD gains were lowered to {_g(gain)}² k_p and {_g(gain)} k_d so that "
                    f"the sensors' noise keeps within the motors' limits: the joints track "
                    f"more loosely"})
    if missed and tree and not fit.get("learnt"):
        out.append({"cause": "nominal model", "detail":
                    f"the momentum law was not learnt ({fit.get('reason')}): the replans "
                    f"planned on the nominal model, which is not the plant"})
    if missed and not fit and row.get("run_status", "ok") == "ok":
        out.append({"cause": "nominal model", "detail":
                    "no momentum law was learnt (--no-identify, or too short a motion): the "
                    "replans planned on the nominal model, which is not the plant"})
    sigma = row.get("angle_noise") or 0.0
    if NOISE_SIGMAS * sigma >= phi_tol:
        out.append({"cause": "noise", "detail":
                    f"the measured angles' noise σ = {_g(sigma)} rad: {NOISE_SIGMAS:g} σ reach "
                    f"the tolerance {_g(phi_tol)} rad, and the last replan starts from a state "
                    f"measured so"})
    if missed and not out:
        out.append({"cause": "unexplained", "detail":
                    "missed the tolerance with none of the causes checked (saturation, rejected "
                    "replans, the learnt model's fit, noise)"})
    return out


def finite_or_none(value):
    """``value`` with every non-finite float (recursively) replaced by None: strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value
