"""The joint torques a plan needs, against the robot's torque limits, by MuJoCo.

The planner imposes torque limits through its own dynamics (:mod:`gljmpa.models.joint_torques`)
and this module checks every plan's torques apart from it. Along the plan λ on a grid of
:data:`TORQUE_INSTANTS` + 1 instants, the arm torques τ(t) that make the robot follow it
are MuJoCo's inverse dynamics (:func:`gljmpa.validation.feedforward.arm_torques`, the
replay's feedforward), and each joint's ratio to its bound on the side τ lies,

    ρ_j(t) = τ_j / hi_j  (τ_j ≥ 0),        ρ_j(t) = τ_j / lo_j  (τ_j < 0),

lo_j < 0 < hi_j (an asymmetric range is handled per side). A side whose bound leaves no room
(hi_j ≤ 0 for τ_j > 0, lo_j ≥ 0 for τ_j < 0) gives ρ = ∞ there. The plan keeps its torque
limits where max ρ ≤ 1.

The momentum is the reduced model's: L the robot's angular momentum about its centre of mass,
p = 0 (a uniform drift of the centre of mass changes no torque).
"""

from __future__ import annotations

import math

import numpy as np

#: Intervals of the torque check on [0, T] (the instants of the constraints' fine check).
TORQUE_INSTANTS = 2000


def torque_ratios(tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """ρ (K, n) of the module docstring for torques ``tau`` (K, n) and bounds lo, hi (n,)."""
    tau = np.asarray(tau, dtype=float)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        upper = np.where(hi > 0, tau / np.where(hi > 0, hi, 1.0), np.inf)
        lower = np.where(lo < 0, tau / np.where(lo < 0, lo, 1.0), np.inf)
    ratio = np.where(tau > 0, upper, np.where(tau < 0, lower, 0.0))
    return ratio


def planned_torques(problem, lam: np.ndarray, instants: int = TORQUE_INSTANTS):
    """(t (K,), τ (K, n_arm)) of the plan λ of ``problem``'s robot on ``instants`` + 1 instants."""
    from .feedforward import arm_torques
    from .reference import reference_motion

    robot = problem.system.model
    model = robot.mujoco_model(target=problem.y_d)
    reference = reference_motion(problem, np.asarray(lam, dtype=float), problem.T / instants)
    tau = arm_torques(model, robot, reference, np.zeros(3), robot.angular_momentum_vector)
    return reference.t, tau


def max_torque_ratio(problem, lam: np.ndarray, limits) -> dict | None:
    """The largest ρ of the module docstring over the plan λ and the torque-limited joints of
    ``limits`` (a :class:`~gljmpa.models.limits.RobotLimits`): ``{"ratio", "joint", "t",
    "torque", "instants"}`` (``ratio`` None where a bound leaves no room for the torque's sign,
    ρ = ∞); None when ``limits`` has no torque limits or the system is not a robot."""
    if limits is None or not limits.torque or problem.system.model is None:
        return None
    arm = list(problem.system.model.arm_joints)
    joints = [ref for ref in arm if ref in limits.torque]
    columns = [arm.index(ref) for ref in joints]
    lo = np.array([limits.torque[ref][0] for ref in joints])
    hi = np.array([limits.torque[ref][1] for ref in joints])
    t, tau = planned_torques(problem, lam)
    ratio = torque_ratios(tau[:, columns], lo, hi)
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    value = float(ratio[k, j])
    return {"ratio": value if math.isfinite(value) else None, "joint": str(joints[j]),
            "t": float(t[k]), "torque": float(tau[k, columns[j]]),
            "instants": int(t.size)}


def with_torque_check(problem, result):
    """``result`` (a :class:`~gljmpa.planner.result.PlanResult`) with its plan's torques checked
    into its ``constraints``: ``max_torque_ratio``, ``max_torque_joint``, ``max_torque_t``
    (None without torque limits) and, above the limit, a violation line. The plan's status and
    ``admissible`` (the planned constraints', torques among them) are left as they are. A
    result without constraints is returned as it is."""
    import dataclasses

    from gljmpa.models.robot_constraints import limits_from_dict

    c = result.constraints
    if c is None:
        return result
    stored = c.get("limits")  # the RobotLimits the plan was made with
    limits = limits_from_dict(problem, stored) if stored is not None else None
    found = max_torque_ratio(problem, result.lam, limits)
    c = {**c, "max_torque_ratio": None, "max_torque_joint": None, "max_torque_t": None}
    if found is None:
        return dataclasses.replace(result, constraints=c)
    c.update(max_torque_ratio=found["ratio"], max_torque_joint=found["joint"],
             max_torque_t=found["t"])
    note = "(MuJoCo's inverse dynamics)"
    if found["ratio"] is None:
        lo, hi = limits.torque[next(r for r in limits.torque if str(r) == found["joint"])]
        c["violations"] = [*c["violations"], f"torque limit {found['joint']}: τ = "
                           f"{found['torque']:.3g} N m outside [{lo:g}, {hi:g}] N m at "
                           f"t = {found['t']:.4g} s {note}"]
    elif found["ratio"] > 1.0:
        c["violations"] = [*c["violations"], f"torque limit {found['joint']}: "
                           f"{found['ratio']:.3g} × the limit at t = {found['t']:.4g} s {note}"]
    return dataclasses.replace(result, constraints=c)
