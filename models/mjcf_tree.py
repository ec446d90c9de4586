"""The kinematic tree of a free-floating robot, read from MuJoCo's compiled model.

MuJoCo parses the MJCF (defaults, ``fromto``, inertia from geoms, ``childclass``…); gljmpa
reads what the compiler resolved: each body's pose in its parent, its centre of mass, principal
inertia and mass, and each joint's type, axis and anchor. The tree is packed into one float
vector (:meth:`Tree.packed`), the parameter vector ``p`` of the compiled reduced model
(:mod:`gljmpa.models.floating_kinematics`), so one compiled kernel serves every robot of the same
size.

Accepted robots: zero gravity; one floating base, a child of the world, with either three joints
slide, slide, hinge (a planar base: the hinge axis perpendicular to both slides, every other joint
a hinge parallel to it) or one free joint (a spatial base); every other joint a hinge. Anything
else is refused with a one-line error naming the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gljmpa.planner.checks import check_compile

from .spec_names import label, reference

#: MuJoCo's joint types (mjtJoint), by the names errors use.
FREE, BALL, SLIDE, HINGE = 0, 1, 2, 3
_TYPE_NAMES = {FREE: "free", BALL: "ball", SLIDE: "slide", HINGE: "hinge"}

#: Layout of :meth:`Tree.packed`: a header, then one row per body, then one row per joint.
HEADER = 8  # kind (0 planar, 1 spatial), bodies, joints, arm joints, ee body, ee site pos (3)
BODY_ROW = 19  # parent, pos (3), quat (4), ipos (3), iquat (4), mass, inertia (3)
JOINT_ROW = 11  # body, type, axis (3), pos (3), qpos0, state index, dof kind (0 base, 1 arm)
PLANAR, SPATIAL = 0, 1
#: Bodies (links) a model may have at most: the compiled code loops over them.
MAX_BODIES = 64


@dataclass(frozen=True)
class Tree:
    """A free-floating robot's tree (module docstring); bodies exclude the world body.

    kind : "planar" or "spatial"
    base_joints : labels of the base's joints (slide, slide, hinge; or the free joint): their
        names, ``#`` and the id for an unnamed one (for messages; :func:`spec_names.label`)
    arm_joints : labels of the hinges, in MuJoCo's order: the inputs u and the state's joint part
    ee_site : the site whose position is the output
    base_body_ref, base_joint_refs, arm_joint_refs : references to the base body and the joints
        in every model gljmpa compiles of the robot: a name, or an unnamed element's id
        (:func:`spec_names.reference`)
    """

    kind: str
    body_names: tuple[str, ...]
    base_body: str
    base_joints: tuple[str, ...]
    arm_joints: tuple[str, ...]
    ee_site: str
    total_mass: float
    body_rows: np.ndarray
    joint_rows: np.ndarray
    ee_body: int
    ee_pos: np.ndarray
    base_body_ref: str | int
    base_joint_refs: tuple[str | int, ...]
    arm_joint_refs: tuple[str | int, ...]

    @property
    def n_arm(self) -> int:
        return len(self.arm_joints)

    def packed(self) -> np.ndarray:
        """The tree as one float vector (layout: HEADER, BODY_ROW, JOINT_ROW)."""
        header = np.zeros(HEADER)
        header[0] = PLANAR if self.kind == "planar" else SPATIAL
        header[1], header[2] = len(self.body_rows), len(self.joint_rows)
        header[3], header[4] = self.n_arm, self.ee_body
        header[5:8] = self.ee_pos
        return np.concatenate([header, self.body_rows.ravel(), self.joint_rows.ravel()])


def _check_inertia(name: str, mass: float, inertia: np.ndarray) -> None:
    if not (math.isfinite(mass) and mass > 0):
        raise ValueError(f"body {name!r} has mass {mass:g}: every link of a free-floating robot "
                         "needs a positive mass (give an <inertial> or geoms with density)")
    a, b, c = (float(v) for v in inertia)
    if not (min(a, b, c) > 0 and a + b >= c * (1 - 1e-12) and a + c >= b * (1 - 1e-12)
            and b + c >= a * (1 - 1e-12)):
        raise ValueError(f"body {name!r} has principal inertia ({a:g}, {b:g}, {c:g}): not "
                         "positive definite, or not a physical inertia (triangle inequality)")


def tree_from_model(model, ee_site: str = "ee") -> Tree:
    """The tree of the compiled ``mujoco.MjModel`` ``model`` (ValueError naming what is wrong).

    Parameters
    ----------
    ee_site : the site whose position (in the base frame) is the output.
    """
    import mujoco

    if np.any(np.abs(model.opt.gravity) > 0) and not (
            model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY):
        g = " ".join(f"{v:g}" for v in model.opt.gravity)
        raise ValueError(f"the model has gravity ({g}): a free-floating robot's momentum is "
                         "conserved only in zero gravity (set <option gravity=\"0 0 0\"/>)")
    if model.nbody - 1 > MAX_BODIES:
        raise ValueError(f"the model has {model.nbody - 1} bodies; at most {MAX_BODIES} are "
                         "supported")
    ref = lambda kind, i: reference(mujoco.mj_id2name(model, kind, i), i)  # noqa: E731
    name = lambda kind, i: label(ref(kind, i))  # noqa: E731
    body_name = lambda i: name(mujoco.mjtObj.mjOBJ_BODY, i)  # noqa: E731
    joint_name = lambda j: name(mujoco.mjtObj.mjOBJ_JOINT, j)  # noqa: E731
    if model.njnt == 0:
        raise ValueError("the model has no joints: it needs a floating base (slide, slide, hinge; "
                         "or a free joint) and hinge joints")
    floating = [b for b in range(1, model.nbody)
                if model.body_parentid[b] == 0 and model.body_jntnum[b] > 0]
    if len(floating) != 1:
        names = ", ".join(body_name(b) for b in floating) or "none"
        raise ValueError(f"the model must have exactly one floating base (a child of the world "
                         f"with a free joint, or slide, slide, hinge); found {len(floating)}: "
                         f"{names}")
    base = floating[0]
    first, count = int(model.body_jntadr[base]), int(model.body_jntnum[base])
    base_types = [int(model.jnt_type[first + k]) for k in range(count)]
    if base_types == [FREE]:
        kind = "spatial"
    elif base_types == [SLIDE, SLIDE, HINGE]:
        kind = "planar"
    else:
        listed = ", ".join(_TYPE_NAMES.get(t, str(t)) for t in base_types)
        raise ValueError(f"the base {body_name(base)!r} has joints ({listed}); a floating base "
                         "is slide, slide, hinge (planar) or one free joint (spatial)")
    base_joints = tuple(joint_name(first + k) for k in range(count))
    for j in range(model.njnt):
        if model.jnt_bodyid[j] == base:
            continue
        if model.jnt_type[j] != HINGE:
            raise ValueError(f"joint {joint_name(j)!r} is a {_TYPE_NAMES[int(model.jnt_type[j])]}"
                             " joint; the reduced model handles hinge joints only, besides the "
                             "base's slide, slide, hinge or free joint")
        b = int(model.jnt_bodyid[j])
        while b != 0 and b != base:
            b = int(model.body_parentid[b])
        if b != base:
            raise ValueError(f"joint {joint_name(j)!r} is not in the tree below the base "
                             f"{body_name(base)!r}")
    for b in range(1, model.nbody):
        root = b
        while model.body_parentid[root] != 0:
            root = int(model.body_parentid[root])
        if root != base:
            raise ValueError(f"body {body_name(b)!r} is not part of the robot below the base "
                             f"{body_name(base)!r} (a second robot or a fixed body)")
        _check_inertia(body_name(b), float(model.body_mass[b]), model.body_inertia[b])
    body_rows = np.zeros((model.nbody - 1, BODY_ROW))
    for b in range(1, model.nbody):
        body_rows[b - 1] = [model.body_parentid[b] - 1, *model.body_pos[b], *model.body_quat[b],
                            *model.body_ipos[b], *model.body_iquat[b], model.body_mass[b],
                            *model.body_inertia[b]]
    arm = [j for j in range(model.njnt) if model.jnt_bodyid[j] != base]
    offset = 1 if kind == "planar" else 4
    joint_rows = np.zeros((model.njnt, JOINT_ROW))
    for j in range(model.njnt):
        is_arm = j in arm
        if is_arm:
            state = offset + arm.index(j)
        elif kind == "planar" and model.jnt_type[j] == HINGE:
            state = 0
        else:
            state = -1
        joint_rows[j] = [model.jnt_bodyid[j] - 1, model.jnt_type[j], *model.jnt_axis[j],
                         *model.jnt_pos[j], model.qpos0[model.jnt_qposadr[j]], state,
                         1.0 if is_arm else 0.0]
    if kind == "planar":
        _check_planar(model, base, first, arm, joint_name)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, ee_site)
    if site < 0:
        sites = ", ".join(name(mujoco.mjtObj.mjOBJ_SITE, s) for s in range(model.nsite)) or "none"
        raise ValueError(f"the model has no site {ee_site!r} (the end effector; --ee-site); its "
                         f"sites: {sites}")
    if not arm:
        raise ValueError("the robot has no hinge joints below its base: nothing to steer with")
    # before the generated code and the kernels for its n states are compiled
    check_compile(offset + len(arm), 0, f"the robot ({len(arm)} arm joints)")
    return Tree(kind=kind, body_names=tuple(body_name(b) for b in range(1, model.nbody)),
                base_body=body_name(base), base_joints=base_joints,
                arm_joints=tuple(joint_name(j) for j in arm), ee_site=ee_site,
                total_mass=float(model.body_mass[1:].sum()), body_rows=body_rows,
                joint_rows=joint_rows, ee_body=int(model.site_bodyid[site]) - 1,
                ee_pos=np.array(model.site_pos[site], dtype=float),  # in its body's frame
                base_body_ref=ref(mujoco.mjtObj.mjOBJ_BODY, base),
                base_joint_refs=tuple(ref(mujoco.mjtObj.mjOBJ_JOINT, first + k)
                                      for k in range(count)),
                arm_joint_refs=tuple(ref(mujoco.mjtObj.mjOBJ_JOINT, j) for j in arm))


def _check_planar(model, base: int, first: int, arm: list[int], joint_name) -> None:
    """A planar base moves in the plane its hinge is perpendicular to, and so does every link:
    the slides span that plane, every hinge is parallel to the base's hinge (world frame at the
    model's reference configuration)."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    axes = data.xaxis
    hinge = axes[first + 2] / np.linalg.norm(axes[first + 2])
    for k in (0, 1):
        if abs(float(axes[first + k] @ hinge)) > 1e-9 * np.linalg.norm(axes[first + k]):
            raise ValueError(f"the base's slide {joint_name(first + k)!r} is not perpendicular "
                             f"to its hinge {joint_name(first + 2)!r}: not a planar base")
    if abs(float(np.cross(axes[first], axes[first + 1]) @ hinge)) < 1e-9:
        raise ValueError("the base's two slides are parallel: they must span the plane")
    if np.linalg.norm(np.cross(hinge, [0.0, 0.0, 1.0])) > 1e-9:
        raise ValueError("a planar base must turn about the world's z axis (its hinge axis is "
                         f"{' '.join(f'{v:g}' for v in hinge)})")
    for j in arm:
        a = axes[j] / np.linalg.norm(axes[j])
        if np.linalg.norm(np.cross(a, hinge)) > 1e-9:
            raise ValueError(f"hinge {joint_name(j)!r} is not parallel to the base's hinge: the "
                             "robot is not planar (use a free joint for a spatial base)")
