"""What a replay's MuJoCo model keeps of the MJCF's constraints, and what it records of them.

``ReplayOptions.constraints``:

* ``auto`` (the default): all the MJCF declares, enforced by MuJoCo: contacts between the geom
  pairs its collision filter allows, joint limits, actuator force and control limits;
* ``none``: contacts and joint limits disabled (``mjDSBL_CONTACT``, ``mjDSBL_LIMIT``),
  actuators' force and control limits and joints' actuator force limits off: the replay of a
  plan that ignores them all (gljmpa's replays before constraints). A model that declares
  none (the SRC's) replays bit for bit alike in both.

The fast mode splits each arm joint's torque into a motor, a ramp and the feedback's tendons
(:mod:`gljmpa.validation.fast_replay`); a force limit on the motor alone would clip a part.
There the arm's torque bounds (:func:`gljmpa.models.limits.limits_of`: gear × force or control
range) move to the joints (``actuatorfrcrange``), which MuJoCo applies to the sum of every
actuator's torque at the joint, and the motors go unlimited.

Every replay model gets a ``contact`` sensor counting the contacts MuJoCo's collision pipeline
found at each step (``data="found"``, every geom pair).
"""

from __future__ import annotations

import mujoco

from gljmpa.models.limits import CONSTRAINT_MODES, limits_of
from gljmpa.models.spec_names import element, name_of, unique_name

__all__ = ["CONSTRAINT_MODES", "add_contact_sensor", "apply_constraints"]

_FALSE = mujoco.mjtLimited.mjLIMITED_FALSE
_TRUE = mujoco.mjtLimited.mjLIMITED_TRUE
#: ``<contact data="found">``: intprm = (data bits: found, reduce: none, num: 1).
_CONTACT_FOUND = (1, 0, 1)


def apply_constraints(spec, robot, constraints: str, *, joint_level: bool = False) -> None:
    """Edit the replay model's ``spec`` (the robot's, with its motors: ``robot.mjcf_spec``) in
    place for the mode ``constraints`` (module docstring); ``joint_level``: move the arm's
    torque bounds from its motors to its joints (the fast mode)."""
    if constraints not in CONSTRAINT_MODES:
        raise ValueError(f"unknown constraints mode {constraints!r}; choose one of "
                         f"{', '.join(CONSTRAINT_MODES)}")
    if constraints == "none":
        spec.option.disableflags |= (int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
                                     | int(mujoco.mjtDisableBit.mjDSBL_LIMIT))
        for actuator in spec.actuators:
            actuator.forcelimited = actuator.ctrllimited = _FALSE
        for joint in spec.joints:
            joint.actfrclimited = _FALSE
        return
    if not joint_level:
        return
    model = spec.compile()
    torque = limits_of(robot, model).torque  # as MuJoCo compiles the MJCF
    for ref in robot.arm_joints:
        name = name_of(spec, "joint", ref)
        for actuator in spec.actuators:
            if actuator.trntype == mujoco.mjtTrn.mjTRN_JOINT and actuator.target == name:
                actuator.forcelimited = actuator.ctrllimited = _FALSE
        if ref not in torque:
            continue
        lo, hi = torque[ref]
        jid = int(model.joint(ref).id)
        if model.jnt_actfrclimited[jid]:  # the MJCF's own joint-level bound: the tighter
            lo = max(lo, float(model.jnt_actfrcrange[jid, 0]))
            hi = min(hi, float(model.jnt_actfrcrange[jid, 1]))
        joint = element(spec, "joint", ref)
        joint.actfrclimited = _TRUE
        joint.actfrcrange = [lo, hi]


def add_contact_sensor(spec) -> str:
    """Add the sensor counting MuJoCo's contacts (module docstring); returns its name."""
    sensor = spec.add_sensor(name=unique_name(spec, "sensor", "gljmpa_contacts"))
    sensor.type = mujoco.mjtSensor.mjSENS_CONTACT
    for i, value in enumerate(_CONTACT_FOUND):
        sensor.intprm[i] = value
    return sensor.name
