"""One Monte Carlo task of ``gljmpa execute``: a plan run open loop and closed loop on one
seeded plant, as a row of the journal (a module-level function, so Dask workers import it).

The payload is plain data (JSON-ready): the problem as :meth:`PlanningProblem.to_dict` gives
it, the plan λ, the inverse, the perturbation, the seed and the execution options; nothing
read back from it can run code.
"""

from __future__ import annotations

import numpy as np

from .replanning import LEARNT_FAILED

#: The columns of a row, after the engine's own (key, status, error). Errors are None when a
#: run diverged; saturation: seconds the commanded torque exceeded the limit, peaks [N m],
#: seconds the feedback was scaled to the limits, the gains' scale r, the plant's friction at
#: the plan's peak rates in the motors' limits (gljmpa.validation.torque_budget); the plant's
#: joints' smallest distance to their ranges [rad] (< 0: beyond) and largest rate over its
#: limit (None: the problem has no such limit);
#: ``rejected_reasons`` counts the closed loop's rejected replans by status; ``identification``
#: the learnt law's fit (:meth:`~gljmpa.validation.identification.MomentumIdentifier.fit`).
COLUMNS = ("inverse", "plant", "seed", "run_status", "message", "open_ee_error",
           "open_phi_error", "closed_ee_error", "closed_phi_error", "replans", "rejected",
           "rejected_reasons", "replan_seconds_median", "sweeps", "plant_momentum",
           "payload_mass", "torque_limit", "plan_peak_feedforward", "open_saturated_seconds",
           "closed_saturated_seconds", "open_peak_torque", "closed_peak_torque",
           "closed_peak_applied", "max_switch_step", "identification", "angle_noise",
           "skipped_replans", "replan_latency_median", "learnt_fallbacks", "plan_over_limit",
           "open_scaled_seconds", "closed_scaled_seconds", "gain_scale", "friction_over_limit",
           "open_joint_margin", "closed_joint_margin", "open_rate_ratio", "closed_rate_ratio")


def payload(problem, lam, inverse: str, perturbation, seed: int, options, *,
            plant: str = "plant") -> dict:
    """The task's payload (module docstring); ``plant`` labels the perturbation in the rows."""
    return {"problem": problem.to_dict(), "lam": [float(v) for v in lam], "inverse": inverse,
            "perturbation": perturbation.to_dict(), "plant": plant, "seed": int(seed),
            "options": options.to_dict()}


def run_pair(problem, lam, inverse: str, perturbation, seed: int, options):
    """(open loop, closed loop) :class:`~gljmpa.validation.execution.Execution` of one plant."""
    from .execution import execute

    return (execute(problem, lam, inverse, perturbation, seed, options, closed_loop=False),
            execute(problem, lam, inverse, perturbation, seed, options, closed_loop=True))


def row_of(inverse: str, seed: int, open_run, closed_run, *, plant: str = "plant",
           angle_noise: float = 0.0) -> dict:
    """The journal row of one plant's pair of runs (strict-JSON values: a non-finite number is
    None)."""
    from .diagnosis import finite_or_none

    seconds = [r.seconds for r in closed_run.replans]
    latencies = [r.latency for r in closed_run.replans if r.applied_t is not None]
    reasons: dict[str, int] = {}
    for r in closed_run.replans:
        if not r.accepted:
            key = r.status.split(":")[0]  # "failed: <error>" counts as "failed"
            reasons[key] = reasons.get(key, 0) + 1
    diverged = [run for run in (open_run, closed_run) if run.status != "ok"]
    sat_open, sat_closed = open_run.saturation, closed_run.saturation
    return finite_or_none({
        "inverse": inverse, "plant": plant, "seed": int(seed),
        "run_status": "diverged" if diverged else "ok",
        "message": "; ".join(f"{'replanned' if run.closed_loop else 'open loop'}: "
                             f"{run.message}" for run in diverged),
        "open_ee_error": open_run.ee_error,
        "open_phi_error": open_run.phi_error, "closed_ee_error": closed_run.ee_error,
        "closed_phi_error": closed_run.phi_error, "replans": len(closed_run.replans),
        "rejected": sum(not r.accepted for r in closed_run.replans),
        "rejected_reasons": reasons,
        "replan_seconds_median": float(np.median(seconds)) if seconds else 0.0,
        "sweeps": sum(r.sweeps for r in closed_run.replans),
        "plant_momentum": [float(v) for v in closed_run.plant_momentum],
        "payload_mass": float(closed_run.payload_mass),
        "torque_limit": sat_closed["limit"],
        "plan_peak_feedforward": sat_closed["plan_peak_feedforward"],
        "open_saturated_seconds": sat_open["seconds"],
        "closed_saturated_seconds": sat_closed["seconds"],
        "open_peak_torque": sat_open["peak_commanded"],
        "closed_peak_torque": sat_closed["peak_commanded"],
        "closed_peak_applied": sat_closed["peak_applied"],
        "max_switch_step": max((r.switch_step for r in closed_run.replans), default=0.0),
        "identification": closed_run.identification, "angle_noise": float(angle_noise),
        "skipped_replans": int(closed_run.skipped_replans),
        "plan_over_limit": int(bool(sat_closed.get("plan_over_limit"))),
        "open_scaled_seconds": sat_open["scaled_seconds"],
        "closed_scaled_seconds": sat_closed["scaled_seconds"],
        "gain_scale": sat_closed["gain_scale"],
        "friction_over_limit": sat_closed["friction_over_limit"],
        "open_joint_margin": open_run.joint_audit.get("joint_margin"),
        "closed_joint_margin": closed_run.joint_audit.get("joint_margin"),
        "open_rate_ratio": open_run.joint_audit.get("rate_ratio"),
        "closed_rate_ratio": closed_run.joint_audit.get("rate_ratio"),
        "learnt_fallbacks": sum(LEARNT_FAILED in r.status for r in closed_run.replans),
        "replan_latency_median": float(np.median(latencies)) if latencies else 0.0})


def run_execution(task: dict) -> dict:
    """The row of the task ``task`` (:func:`payload`)."""
    from gljmpa.models.robot import problem_from_dict

    from .execution import ExecuteOptions
    from .plant import Perturbation

    problem = problem_from_dict(task["problem"])
    options = dict(task["options"])
    options["linear_momentum"] = tuple(options["linear_momentum"])
    options = ExecuteOptions(**options)
    perturbation = Perturbation.from_dict(task["perturbation"])
    lam = np.asarray(task["lam"], dtype=float)
    open_run, closed_run = run_pair(problem, lam, task["inverse"], perturbation, task["seed"],
                                    options)
    return row_of(task["inverse"], task["seed"], open_run, closed_run, plant=task["plant"],
                  angle_noise=perturbation.angle_noise)
