"""A robot's limits as data, read from its MuJoCo model: joint ranges, rates, torques, clearance.

MuJoCo parses; gljmpa reads the compiled model (docs/conventions.md §16):

* joint range: ``jnt_range`` of every arm hinge with ``jnt_limited`` [rad];
* torque: an actuator on an arm joint bounds its torque by ``gear`` × its force range
  (``actuator_forcerange`` when ``forcelimited``), else × its control range times the gain of a
  motor (``ctrlrange`` when ``ctrllimited``, force = gain · ctrl) [N m]; a joint's own
  ``actuatorfrcrange`` (``jnt_actfrcrange`` when ``jnt_actfrclimited``: MuJoCo clamps the sum
  of the actuators' forces on it there) bounds it too, the tighter bound of each side kept;
* collision pairs: the geom pairs MuJoCo's own collision filter would test
  (:func:`collision_pairs`);
* rate [rad/s] and clearance [m]: the MJCF has no field for them; the robot's example
  (``[limits]`` of ``ROBOT.example.toml``) or the command line gives them.

:class:`RobotLimits` holds them by joint name (or id, for an unnamed joint: the robot's
references, :mod:`gljmpa.models.spec_names`); :func:`with_overrides` applies a user's values,
checked before any work (lo < hi, finite, positive limits, joints that exist).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from .names import CONSTRAINT_MODES  # noqa: F401  (the modes, importable without MuJoCo)

#: Largest clearance that may be asked [m] (a bigger one is a typo: no arm reaches through it).
MAX_CLEARANCE = 100.0


@dataclass(frozen=True)
class RobotLimits:
    """What a robot may not do, by arm joint (name, or id when unnamed).

    joint_range : {joint: (lo, hi)}   lo ≤ θ ≤ hi [rad]
    rate : {joint: limit}            |θ'| ≤ limit [rad/s]
    torque : {joint: (lo, hi)}       lo ≤ τ ≤ hi [N m], τ the joint torque (gear × force)
    clearance : float or None        required distance between the geoms of ``pairs`` [m]
    pairs : ((geom1, geom2), …)      the geom ids MuJoCo's collision filter would test
    """

    joint_range: Mapping = field(default_factory=dict)
    rate: Mapping = field(default_factory=dict)
    torque: Mapping = field(default_factory=dict)
    clearance: float | None = None
    pairs: tuple = ()

    @property
    def empty(self) -> bool:
        """Nothing to impose on a plan."""
        return not (self.joint_range or self.rate or self.torque
                    or (self.clearance is not None and self.pairs))

    def to_dict(self) -> dict:
        return {"joint_range": {str(k): list(v) for k, v in self.joint_range.items()},
                "rate": {str(k): v for k, v in self.rate.items()},
                "torque": {str(k): list(v) for k, v in self.torque.items()},
                "clearance": self.clearance, "pairs": [list(p) for p in self.pairs]}


def limits_of(robot, mj_model) -> RobotLimits:
    """The limits ``robot``'s compiled MuJoCo model ``mj_model`` declares (module docstring);
    rate and clearance empty."""
    import mujoco

    arm = tuple(robot.arm_joints)
    joint_range, torque = {}, {}
    for ref in arm:
        joint = mj_model.joint(ref)
        if int(joint.type[0]) == mujoco.mjtJoint.mjJNT_HINGE and bool(joint.limited[0]):
            joint_range[ref] = (float(joint.range[0]), float(joint.range[1]))
    for a in range(mj_model.nu):
        if int(mj_model.actuator_trntype[a]) != mujoco.mjtTrn.mjTRN_JOINT:
            continue
        jid = int(mj_model.actuator_trnid[a, 0])
        ref = next((r for r in arm if mj_model.joint(r).id == jid), None)
        bounds = _force_bounds(mj_model, a)
        if ref is None or bounds is None:
            continue
        gear = float(mj_model.actuator_gear[a, 0])
        lo, hi = sorted((gear * bounds[0], gear * bounds[1]))
        _tighten(torque, ref, lo, hi)  # two actuators on one joint: the tighter bounds
    for ref in arm:  # the joint's own clamp of its actuators' total force
        jid = int(mj_model.joint(ref).id)
        if bool(mj_model.jnt_actfrclimited[jid]):
            _tighten(torque, ref, float(mj_model.jnt_actfrcrange[jid, 0]),
                     float(mj_model.jnt_actfrcrange[jid, 1]))
    return RobotLimits(joint_range=joint_range, torque=torque, pairs=collision_pairs(mj_model))


def _tighten(torque: dict, ref, lo: float, hi: float) -> None:
    """torque[ref] ∩ [lo, hi] (or [lo, hi] for a joint without a bound yet)."""
    old = torque.get(ref)
    torque[ref] = (lo, hi) if old is None else (max(lo, old[0]), min(hi, old[1]))


def _force_bounds(mj_model, a: int) -> tuple[float, float] | None:
    """The force range of actuator ``a``: forcerange when force-limited, else the control range
    × the gain of a motor (fixed gain, no bias) when control-limited, else None."""
    import mujoco

    if bool(mj_model.actuator_forcelimited[a]):
        return float(mj_model.actuator_forcerange[a, 0]), float(mj_model.actuator_forcerange[a, 1])
    motor = (int(mj_model.actuator_gaintype[a]) == mujoco.mjtGain.mjGAIN_FIXED
             and int(mj_model.actuator_biastype[a]) == mujoco.mjtBias.mjBIAS_NONE)
    if bool(mj_model.actuator_ctrllimited[a]) and motor:
        gain = float(mj_model.actuator_gainprm[a, 0])
        return tuple(sorted((gain * float(mj_model.actuator_ctrlrange[a, 0]),
                             gain * float(mj_model.actuator_ctrlrange[a, 1]))))
    return None


def collision_pairs(mj_model) -> tuple[tuple[int, int], ...]:
    """The geom pairs (g1 < g2) MuJoCo's collision pipeline would test in ``mj_model``: the
    explicit ``<pair>``s, and every pair of geoms in different weld bodies whose
    contype/conaffinity match, not parent and child (unless ``filterparent`` is disabled or the
    parent is the world), not ``<exclude>``d; none when contacts are disabled."""
    import mujoco

    if mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT:
        return ()
    pairs = {tuple(sorted((int(a), int(b)))) for a, b in zip(mj_model.pair_geom1,
                                                               mj_model.pair_geom2,
                                                               strict=True)}
    if mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT:
        return ()
    excluded = {int(sig) for sig in mj_model.exclude_signature}
    filter_parent = not (mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    weld, parent = mj_model.body_weldid, mj_model.body_parentid
    contype, conaffinity = mj_model.geom_contype, mj_model.geom_conaffinity
    bodies = mj_model.geom_bodyid
    for g1 in range(mj_model.ngeom):
        for g2 in range(g1 + 1, mj_model.ngeom):
            if not (contype[g1] & conaffinity[g2] or contype[g2] & conaffinity[g1]):
                continue
            b1, b2 = int(bodies[g1]), int(bodies[g2])
            w1, w2 = int(weld[b1]), int(weld[b2])
            if w1 == w2:
                continue
            if filter_parent and w1 != 0 and w2 != 0 and (
                    w1 == int(weld[parent[w2]]) or w2 == int(weld[parent[w1]])):
                continue
            if ((min(b1, b2) << 16) + max(b1, b2)) in excluded:
                continue
            pairs.add((g1, g2))
    return tuple(sorted(pairs))


def _finite(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, got {value!r}")
    return float(value)


def _joint_ref(robot, mj_model, name: str):
    """The arm joint ``name`` (a name, or "#id" of an unnamed joint) among the robot's."""
    for ref in robot.arm_joints:
        if str(ref) == name or (isinstance(ref, int) and name == f"#{ref}"):
            return ref
        if mj_model.joint(ref).name == name:
            return ref
    names = ", ".join(str(r) for r in robot.arm_joints)
    raise ValueError(f"no arm joint {name!r} to limit; the robot's arm joints are {names}")


def with_overrides(limits: RobotLimits, robot, mj_model, *, joint_range=None, rate=None,
                   torque=None, clearance=None) -> RobotLimits:
    """``limits`` with a user's values instead (each checked; a ValueError naming the first bad
    one, before any work):

    joint_range : {name: (lo, hi)}       lo < hi [rad], finite
    rate : float or {name: float}        > 0 [rad/s]; a number limits every arm joint
    torque : float or {name: float}      > 0 [N m], symmetric ±
    clearance : float                    ≥ 0 [m], at most MAX_CLEARANCE
    """
    joints = dict(limits.joint_range)
    for name, bounds in (joint_range or {}).items():
        ref = _joint_ref(robot, mj_model, str(name))
        if not (isinstance(bounds, list | tuple) and len(bounds) == 2):
            raise ValueError(f"the range of joint {name!r} must be two numbers lo, hi")
        lo = _finite(bounds[0], f"the lower limit of joint {name!r}")
        hi = _finite(bounds[1], f"the upper limit of joint {name!r}")
        if not lo < hi:
            raise ValueError(f"the range of joint {name!r} is empty: lo = {lo:g} >= "
                             f"hi = {hi:g}")
        joints[ref] = (lo, hi)
    rates = dict(limits.rate)
    rates.update(_per_joint(rate, robot, mj_model, "rate limit"))
    torques = dict(limits.torque)
    torques.update({ref: (-v, v) for ref, v in
                    _per_joint(torque, robot, mj_model, "torque limit").items()})
    if clearance is not None:
        clearance = _finite(clearance, "the clearance")
        if not 0.0 <= clearance <= MAX_CLEARANCE:
            raise ValueError(f"the clearance must be in [0, {MAX_CLEARANCE:g}] m, got "
                             f"{clearance:g}")
    return replace(limits, joint_range=joints, rate=rates, torque=torques,
                   clearance=limits.clearance if clearance is None else clearance)


def _per_joint(value, robot, mj_model, what: str) -> dict:
    """{joint: v > 0} from one number (every arm joint) or {name: number}."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        v = _finite(value, f"the {what}")
        if not v > 0:
            raise ValueError(f"the {what} must be > 0, got {v:g}")
        return dict.fromkeys(robot.arm_joints, v)
    out = {}
    for name, v in value.items():
        ref = _joint_ref(robot, mj_model, str(name))
        v = _finite(v, f"the {what} of joint {name!r}")
        if not v > 0:
            raise ValueError(f"the {what} of joint {name!r} must be > 0, got {v:g}")
        out[ref] = v
    return out


def stored_torques(robot, mj_model, table) -> dict:
    """{joint: (lo, hi)} of a plan file's ``constraints.limits.torque`` table (joint name or
    reference → [lo, hi] N m), each checked: a ValueError naming a joint that is not an arm
    joint, or a range that is not two finite numbers lo < hi."""
    if not isinstance(table, dict):
        raise ValueError("the plan's constraints.limits torque must map joints to [lo, hi]")
    refs = {str(ref): ref for ref in robot.arm_joints}  # every name a joint goes by
    refs.update({mj_model.joint(ref).name: ref for ref in robot.arm_joints
                 if mj_model.joint(ref).name})
    bounds = {}
    for name, pair in table.items():
        if name not in refs:
            raise ValueError(f"the plan's constraints.limits limits the torque of {name!r}, "
                             f"not an arm joint of the robot")
        numbers = isinstance(pair, list | tuple) and len(pair) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in pair)
        if not (numbers and pair[0] < pair[1]):
            raise ValueError(f"the plan's torque limit of joint {name!r} must be two finite "
                             f"numbers lo < hi [N m], got {pair!r}")
        bounds[refs[name]] = (float(pair[0]), float(pair[1]))
    return bounds


def state_bounds(robot, limits: RobotLimits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indices into x, lo, hi) of the joint ranges: arm joint j is x[o + j], o the base's
    orientation coordinates (1 planar, 4 spatial)."""
    offset = 4 if robot.spatial else 1
    arm = list(robot.arm_joints)
    items = [(offset + arm.index(ref), lo, hi) for ref, (lo, hi) in limits.joint_range.items()]
    items.sort()
    return (np.array([i for i, _, _ in items], dtype=int),
            np.array([lo for _, lo, _ in items]), np.array([hi for _, _, hi in items]))


def input_bounds(robot, limits: RobotLimits) -> tuple[np.ndarray, np.ndarray]:
    """(indices into u, limits) of the rate limits: u_j = θ_j'."""
    arm = list(robot.arm_joints)
    items = sorted((arm.index(ref), v) for ref, v in limits.rate.items())
    return np.array([i for i, _ in items], dtype=int), np.array([v for _, v in items])
