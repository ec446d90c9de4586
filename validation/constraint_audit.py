"""The constraints' audit of a MuJoCo replay: what the replayed motion did, by MuJoCo's queries.

Nothing of the planner's is used: the figures come from the replay's recordings and from
MuJoCo's own functions on the robot's compiled model (the one :func:`gljmpa.models.limits.
limits_of` read, whose geom ids ``limits.pairs`` names):

* ``min_clearance`` [m]: min over the allowed pairs of ``mj_geomDistance`` (signed: negative
  is penetration), after ``mj_kinematics`` of the recorded pose, at ``instants`` (≥ 2) times
  evenly over the replay: the recorded instants when there are at least that many, else the
  recording interpolated linearly (the base's quaternion normalised);
* ``joint_margin`` [rad]: min over the limited arm joints and the recorded instants of
  min(θ − lo, hi − θ) (positive inside the range);
* ``max_rate_ratio``: max |θ'_j| / rate_j, θ' MuJoCo's recorded ``qvel`` (central differences
  of the recorded θ for a replay that has none: ``rate_source`` says which);
* ``max_torque_ratio``: max τ_j / hi_j (τ_j ≥ 0) or τ_j / lo_j (τ_j < 0), τ the torque MuJoCo
  applied at the joint (``qfrc_actuator``, after its force limits); ``max_commanded_torque_ratio``
  the same of the torque the actuators asked (above 1: MuJoCo clipped it, the arm saturated);
* ``contacts``: the steps at whose start MuJoCo's collision pipeline found contacts, the most
  at once and the first time (the replay's ``contact`` sensor, in the run with its contacts);
* ``violations``: one line per violated item (clearance below ``limits.clearance``, or below 0
  when none is required; a joint out of its range; a rate or torque ratio above 1; any contact).

Every ratio and margin is None when nothing is limited, every number a plain float.
"""

from __future__ import annotations

import mujoco
import numpy as np

from gljmpa.models.spec_names import label

from .base_state import joint_qpos, orientation_size, position_size
from .replay_result import Replay

#: Instants of the clearance check (≥ 2000 intervals' ends: issue 25).
INSTANTS = 2001
#: ``mj_geomDistance``'s ``distmax`` [m]: a pair farther apart reads as this (no robot's geoms
#: are).
DISTMAX = 1.0e6


def audit_constraints(mj_model, robot, replay: Replay, limits, *,
                      instants: int = INSTANTS) -> dict:
    """The audit of ``replay`` (module docstring) against ``limits`` (a
    :class:`~gljmpa.models.limits.RobotLimits` of ``mj_model``)."""
    if isinstance(instants, bool) or not isinstance(instants, int) or instants < 2:
        raise ValueError(f"instants must be an integer >= 2, got {instants!r}")
    arm = list(robot.arm_joints)
    out = {"constraints": replay.options.constraints}
    out.update(_clearance(mj_model, robot, replay, limits, instants))
    out.update(_joint_margin(mj_model, replay, limits, arm))
    out.update(_rates(mj_model, replay, limits, arm))
    out.update(_torques(mj_model, replay, limits, arm))
    out["contacts"] = _contacts(replay)
    out["violations"] = _violations(out, limits)
    return out


def _name(mj_model, kind: str, index: int) -> str:
    name = getattr(mj_model, kind)(int(index)).name
    return name if name else f"#{int(index)}"


def _joint(mj_model, ref) -> str:
    return mj_model.joint(ref).name or label(ref)


def fine_poses(replay: Replay, instants: int) -> tuple[np.ndarray, np.ndarray]:
    """(t, qpos) at ``instants`` times evenly over the replay (module docstring): the recorded
    ones when there are enough, else the recording interpolated."""
    t, q = replay.t, replay.qpos
    if t.size >= instants:
        return t, q
    fine = np.linspace(t[0], t[-1], instants)
    out = np.column_stack([np.interp(fine, t, q[:, c]) for c in range(q.shape[1])])
    if replay.spatial:  # the free joint's quaternion
        w = slice(position_size(True), position_size(True) + orientation_size(True))
        out[:, w] /= np.linalg.norm(out[:, w], axis=1, keepdims=True)
    return fine, out


def _clearance(mj_model, robot, replay: Replay, limits, instants: int) -> dict:
    pairs = [(int(a), int(b)) for a, b in limits.pairs]
    empty = {"min_clearance": None, "min_clearance_time": None, "min_clearance_pair": None,
             "min_clearance_geoms": None, "required_clearance": limits.clearance,
             "clearance_instants": 0, "below_clearance": None}
    if not pairs:
        return empty
    t, poses = fine_poses(replay, instants)
    data = mujoco.MjData(mj_model)
    order = joint_qpos(mj_model, (*robot.base_joints, *robot.arm_joints))
    required = 0.0 if limits.clearance is None else float(limits.clearance)
    best, where, below = np.inf, (0, pairs[0]), []
    for k in range(t.size):
        data.qpos[order] = poses[k]
        mujoco.mj_kinematics(mj_model, data)
        nearest = np.inf
        for g1, g2 in pairs:
            d = mujoco.mj_geomDistance(mj_model, data, g1, g2, DISTMAX, None)
            if d < nearest:
                nearest = d
                if d < best:
                    best, where = d, (k, (g1, g2))
        if nearest < required:
            below.append(k)
    k, (g1, g2) = where
    bodies = [_name(mj_model, "body", mj_model.geom_bodyid[g]) for g in (g1, g2)]
    return {**empty, "min_clearance": float(best), "min_clearance_time": float(t[k]),
            "min_clearance_pair": bodies,
            "min_clearance_geoms": [_name(mj_model, "geom", g) for g in (g1, g2)],
            "clearance_instants": int(t.size),
            "below_clearance": ([float(t[below[0]]), float(t[below[-1]])] if below else None)}


def _worst(values: np.ndarray, t: np.ndarray, columns: list, mj_model, *, largest: bool):
    """(value, joint name, time) of the largest (or smallest) entry of ``values`` (K, c)."""
    flat = int(np.argmax(values) if largest else np.argmin(values))
    k, c = np.unravel_index(flat, values.shape)
    return float(values[k, c]), _joint(mj_model, columns[c]), float(t[k])


def _joint_margin(mj_model, replay: Replay, limits, arm: list) -> dict:
    refs = [ref for ref in arm if ref in limits.joint_range]
    if not refs:
        return {"joint_margin": None, "joint_margin_joint": None, "joint_margin_time": None}
    theta = replay.theta[:, [arm.index(ref) for ref in refs]]
    lo = np.array([limits.joint_range[ref][0] for ref in refs])
    hi = np.array([limits.joint_range[ref][1] for ref in refs])
    margin, joint, at = _worst(np.minimum(theta - lo, hi - theta), replay.t, refs, mj_model,
                               largest=False)
    return {"joint_margin": margin, "joint_margin_joint": joint, "joint_margin_time": at}


def _rates(mj_model, replay: Replay, limits, arm: list) -> dict:
    refs = [ref for ref in arm if ref in limits.rate]
    if not refs:
        return {"max_rate_ratio": None, "max_rate_joint": None, "max_rate_time": None,
                "rate_source": None}
    columns = [arm.index(ref) for ref in refs]
    if replay.qvel is not None:
        rates, source = replay.qvel[:, columns], "MuJoCo qvel"
    else:
        rates = np.gradient(replay.theta[:, columns], replay.t, axis=0)
        source = "central differences of the recorded qpos"
    ratio = np.abs(rates) / np.array([limits.rate[ref] for ref in refs])
    value, joint, at = _worst(ratio, replay.t, refs, mj_model, largest=True)
    return {"max_rate_ratio": value, "max_rate_joint": joint, "max_rate_time": at,
            "rate_source": source}


def torque_ratio(tau: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """τ / hi where τ > 0, τ / lo where τ < 0 (0 at τ = 0; inf on a side the limits forbid)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(hi > 0, tau / np.where(hi > 0, hi, 1.0), np.inf)
        down = np.where(lo < 0, tau / np.where(lo < 0, lo, -1.0), np.inf)
    return np.where(tau > 0, up, np.where(tau < 0, down, 0.0))


def _torques(mj_model, replay: Replay, limits, arm: list) -> dict:
    keys = ("max_torque_ratio", "max_torque_joint", "max_torque_time",
            "max_commanded_torque_ratio", "max_commanded_torque_joint",
            "max_commanded_torque_time")
    refs = [ref for ref in arm if ref in limits.torque]
    out = dict.fromkeys(keys)
    if not refs:
        return out
    columns = [arm.index(ref) for ref in refs]
    lo = np.array([limits.torque[ref][0] for ref in refs])
    hi = np.array([limits.torque[ref][1] for ref in refs])
    commanded = replay.torque if replay.commanded_torque is None else replay.commanded_torque
    for prefix, tau in (("max_torque", replay.applied_torque),
                        ("max_commanded_torque", commanded)):
        if tau is None:
            continue
        value, joint, at = _worst(torque_ratio(tau[:, columns], lo, hi), replay.t, refs,
                                  mj_model, largest=True)
        out.update({f"{prefix}_ratio": value, f"{prefix}_joint": joint, f"{prefix}_time": at})
    return out


def _contacts(replay: Replay) -> dict | None:
    if replay.ncon is None:
        return None
    found = np.flatnonzero(replay.ncon > 0)
    return {"steps": int(found.size), "max": int(replay.ncon.max(initial=0)),
            "first_time": (float(found[0] * replay.options.timestep) if found.size else None)}


def _violations(audit: dict, limits) -> list[str]:
    out = []
    if audit["min_clearance"] is not None:
        required = 0.0 if limits.clearance is None else float(limits.clearance)
        if audit["min_clearance"] < required:
            first, last = audit["below_clearance"]
            a, b = audit["min_clearance_pair"]
            out.append(f"clearance {audit['min_clearance']:.4g} m < {required:g} m between "
                       f"{a} and {b} at t = {audit['min_clearance_time']:.4g} s (below it "
                       f"from t = {first:.4g} s to {last:.4g} s)")
    margin = audit["joint_margin"]
    if margin is not None and margin < 0:
        out.append(f"joint {audit['joint_margin_joint']} out of its range by {-margin:.4g} rad "
                   f"at t = {audit['joint_margin_time']:.4g} s")
    if audit["max_rate_ratio"] is not None and audit["max_rate_ratio"] > 1:
        out.append(f"joint {audit['max_rate_joint']} rate {audit['max_rate_ratio']:.4g} × its "
                   f"limit at t = {audit['max_rate_time']:.4g} s")
    if audit["max_torque_ratio"] is not None and audit["max_torque_ratio"] > 1:
        out.append(f"joint {audit['max_torque_joint']} torque {audit['max_torque_ratio']:.4g} × "
                   f"its limit at t = {audit['max_torque_time']:.4g} s")
    commanded = audit["max_commanded_torque_ratio"]
    if commanded is not None and commanded > 1:
        out.append(f"joint {audit['max_commanded_torque_joint']} saturated: the actuators asked "
                   f"{commanded:.4g} × its torque limit at t = "
                   f"{audit['max_commanded_torque_time']:.4g} s (MuJoCo clipped it)")
    contacts = audit["contacts"]
    if contacts is not None and contacts["steps"]:
        out.append(f"contacts at {contacts['steps']} MuJoCo steps (up to {contacts['max']} at "
                   f"once), the first at t = {contacts['first_time']:.4g} s")
    return out
