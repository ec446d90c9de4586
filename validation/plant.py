"""The robot a plan meets: the nominal MJCF with the errors a real one has.

A plan is made on the nominal model (the planner's). The plant is the MuJoCo model the robot
"really" is, built from the nominal MJCF with ``mujoco.MjSpec`` and a :class:`Perturbation`:

- a **payload** at the end-effector site, a solid sphere of mass ``payload`` × the mass of the
  link that carries the site and radius ``payload_radius``;
- every **link's** mass and inertia scaled by its own factor drawn uniformly from
  [1 − ``link_scale``, 1 + ``link_scale``] (mass and inertia together, so the inertia stays
  physical; its centre of mass and principal axes unchanged), the **base's** by one from
  [1 − ``base_scale``, 1 + ``base_scale``];
- joint **viscous** friction (MuJoCo's ``damping``, N m s/rad) and **Coulomb** friction
  (``frictionloss``, N m) on the arm joints; linear and angular **drag** on the base
  (``damping`` of its slides and hinge; a free joint has one damping for all six dofs);
- an actuator **torque limit** (the motors' ``ctrlrange``, N m);
- the **initial momentum** the robot really carries: the planner's a (a3, or L) times
  (1 + ``momentum_error``);
- Gaussian **noise** on what the controller measures: σ ``angle_noise`` [rad] on the base's and
  joints' angles, σ ``rate_noise`` [rad/s] on their rates (applied by
  :mod:`gljmpa.validation.execution`, not to the plant).

Every random draw comes from one ``numpy`` generator seeded by the run's seed, so a plant is
reproduced by its seed. :data:`TARGET_PLANT` is the mismatch of issue 14's targets.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from gljmpa.models.spec_names import element, label, reference, unique_name

from .base_state import assumed_momentum

__all__ = ["NOMINAL", "TARGET_PLANT", "UPPER_BOUNDS", "Perturbation", "Plant", "build_plant"]


#: The largest value each perturbation may take (the smallest is 0, or as
#: :class:`Perturbation` says): beyond them the plant is no longer "the robot, known
#: approximately", and MuJoCo's explicit integration of it blows up.
UPPER_BOUNDS = {
    "payload": 10.0,  # × the mass of the link carrying the end effector
    "payload_radius": 10.0,  # [m]
    "viscous": 1e3,  # [N m s/rad]
    "coulomb": 1e3,  # [N m]
    "base_drag": 1e3,  # [N s/m]
    "base_angular_drag": 1e3,  # [N m s/rad]
    "angle_noise": 1.0,  # [rad]: a σ beyond a radian measures nothing
    "rate_noise": 10.0,  # [rad/s]
    "momentum_error": 10.0,  # the plant's momentum at most 11 × the planner's
}


@dataclass(frozen=True)
class Perturbation:
    """How the plant differs from the nominal robot (module docstring); all zero: no error."""

    payload: float = 0.0  # payload mass / mass of the link carrying the end effector
    payload_radius: float = 0.05  # [m], the payload's sphere (its inertia)
    link_scale: float = 0.0  # half-width of each link's mass and inertia factor, in [0, 1)
    base_scale: float = 0.0  # the same for the base
    viscous: float = 0.0  # joint viscous friction [N m s/rad]
    coulomb: float = 0.0  # joint Coulomb friction [N m]
    base_drag: float = 0.0  # base linear drag [N s/m]
    base_angular_drag: float = 0.0  # base angular drag [N m s/rad]
    torque_limit: float | None = None  # [N m]; None: unlimited
    angle_noise: float = 0.0  # σ of the measured angles [rad]
    rate_noise: float = 0.0  # σ of the measured rates [rad/s]
    momentum_error: float = 0.0  # the plant carries (1 + this) × the planner's momentum

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "torque_limit" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                    value):
                raise ValueError(f"perturbation {f.name} must be a finite number, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        for name in ("payload", "viscous", "coulomb", "base_drag", "base_angular_drag",
                     "angle_noise", "rate_noise"):
            if getattr(self, name) < 0:
                raise ValueError(f"perturbation {name} must be >= 0, got {getattr(self, name):g}")
        for name in ("link_scale", "base_scale"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"perturbation {name} must lie in [0, 1) (a factor 1 ± it on "
                                 f"masses and inertias stays positive), got "
                                 f"{getattr(self, name):g}")
        for name, bound in UPPER_BOUNDS.items():
            if getattr(self, name) > bound:
                low = {"payload_radius": "(0", "momentum_error": "(-1"}.get(name, "[0")
                raise ValueError(f"perturbation {name} must lie in {low}, {bound:g}] (its "
                                 f"physical range, gljmpa.validation.plant.UPPER_BOUNDS), got "
                                 f"{getattr(self, name):g}")
        if not self.payload_radius > 0:
            raise ValueError(f"perturbation payload_radius must be > 0 [m], got "
                             f"{self.payload_radius:g}")
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise ValueError(f"perturbation torque_limit must be > 0 [N m], got "
                             f"{self.torque_limit:g}")
        if not self.momentum_error > -1.0:
            raise ValueError(f"perturbation momentum_error must be > -1 (the plant's momentum is "
                             f"(1 + it) × the planner's), got {self.momentum_error:g}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Perturbation:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown perturbation field(s): {', '.join(unknown)}; known: "
                             f"{', '.join(sorted(known))}")
        return cls(**data)


#: No error at all: the plant is the planner's model, measured exactly.
NOMINAL = Perturbation()
#: Issue 14's plant: +30 % payload (of the last link's mass), ±20 % link masses and inertias,
#: joint viscous friction 0.01 N m s/rad, angle noise σ = 1e-4 rad (and rate noise 1e-4 rad/s),
#: the momentum 10 % off what the planner assumes.
TARGET_PLANT = Perturbation(payload=0.3, link_scale=0.2, viscous=0.01, angle_noise=1e-4,
                            rate_noise=1e-4, momentum_error=0.1)


@dataclass(frozen=True)
class Plant:
    """The plant's compiled MuJoCo model and what was drawn for it."""

    model: object  # mujoco.MjModel
    link_factors: dict  # body name ("#" and its id if unnamed) → its mass and inertia factor
    payload_mass: float  # [kg]
    momentum: tuple  # what the plant carries: (a3,) planar, L (3) spatial


def build_plant(robot, perturbation: Perturbation, rng: np.random.Generator, *,
                target: np.ndarray, timestep: float, integrator: str = "RK4") -> Plant:
    """The plant of ``robot`` (a :class:`~gljmpa.models.RobotModel`) under ``perturbation``,
    with its random factors drawn from ``rng`` (module docstring).

    Raises
    ------
    ValueError
        Linear and angular base drag that differ on a free-joint base, or a plant MuJoCo
        rejects.
    """
    import mujoco

    pert = perturbation
    spec = robot.mjcf_spec(target=target, timestep=timestep, integrator=integrator)
    nominal = spec.compile()
    base_id = int(nominal.body(robot.base_body).id)
    factors = {}
    for b in range(1, nominal.nbody):
        name = label(reference(mujoco.mj_id2name(nominal, mujoco.mjtObj.mjOBJ_BODY, b), b))
        half = pert.base_scale if b == base_id else pert.link_scale
        factor = float(rng.uniform(1.0 - half, 1.0 + half)) if half > 0 else 1.0
        factors[name] = factor
        body = element(spec, "body", b)  # by id: a body may be unnamed
        body.explicitinertial = True
        body.mass = float(nominal.body_mass[b]) * factor
        body.inertia = nominal.body_inertia[b] * factor
        body.ipos = nominal.body_ipos[b]
        body.iquat = nominal.body_iquat[b]
    site = nominal.site(robot.ee_site)
    carrier = int(site.bodyid[0])
    payload = pert.payload * float(nominal.body_mass[carrier])
    if payload > 0:
        holder = element(spec, "body", carrier)
        inertia = 0.4 * payload * pert.payload_radius ** 2
        # its centre of mass at the site: ipos = 0 in its own frame, which sits at the site
        # (given no ipos, MuJoCo puts the centre of mass at ipos = pos in the body's frame,
        # pos beyond the site: issue 24)
        holder.add_body(name=unique_name(spec, "body", "gljmpa_payload"),
                        pos=nominal.site_pos[site.id], quat=nominal.site_quat[site.id],
                        ipos=[0.0, 0.0, 0.0], iquat=[1.0, 0.0, 0.0, 0.0], mass=payload,
                        inertia=[inertia] * 3, explicitinertial=True)
    for ref in robot.arm_joints:
        joint = element(spec, "joint", ref)
        joint.damping = [pert.viscous, 0.0, 0.0]  # MuJoCo 4: linear, then polynomial terms
        joint.frictionloss = pert.coulomb
    if robot.spatial:
        if pert.base_drag != pert.base_angular_drag:
            raise ValueError("a free-joint base has one damping for its six dofs: give base_drag "
                             "equal to base_angular_drag")
        element(spec, "joint", robot.base_joints[0]).damping = [pert.base_drag, 0.0, 0.0]
    else:
        for ref in robot.base_joints[:2]:
            element(spec, "joint", ref).damping = [pert.base_drag, 0.0, 0.0]
        element(spec, "joint", robot.base_joints[2]).damping = [pert.base_angular_drag, 0.0, 0.0]
    if pert.torque_limit is not None:
        for actuator in spec.actuators:
            actuator.ctrllimited = True
            actuator.ctrlrange = [-pert.torque_limit, pert.torque_limit]
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ValueError(f"MuJoCo rejected the plant: {' '.join(str(exc).split())}") from None
    a = np.atleast_1d(assumed_momentum(robot))
    momentum = tuple(float(v) * (1.0 + pert.momentum_error) for v in a)
    return Plant(model=model, link_factors=factors, payload_mass=payload, momentum=momentum)
