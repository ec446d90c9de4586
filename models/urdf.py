"""A URDF robot made free-floating: MuJoCo compiles the URDF, gljmpa adds the floating base.

A URDF (the format of SPART, Pinocchio and OCS2 users) describes a robot fixed to the world:
its root link has no joint. ``MjSpec`` parses it (MuJoCo's URDF reader: links become bodies,
``revolute`` and ``continuous`` joints hinges, ``<limit lower upper>`` joint ranges, fixed
joints fused), and :func:`float_base` then

- gives the root link its floating base: a free joint (``base="free"``, spatial), or slide x,
  slide y and a hinge about z (``base="planar"``: the robot moves in the world's x-y plane, every
  joint axis along z, as the reduced model checks);
- sets zero gravity (a URDF carries none; MuJoCo's default is Earth's);
- adds the end effector: a site named as the link whose origin it is (``--ee-site`` names a
  link of a URDF; a site and a body may share a name in MuJoCo).

The robot is then planned, replayed and executed as an MJCF robot is
(:class:`~gljmpa.models.MJCFRobot` holds the URDF's text and the base, and builds every MuJoCo
model it needs through :func:`float_base`). A URDF whose geometry names mesh files is refused
by the file reader (it reads only the MJCF's own file references).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .names import BASES

__all__ = ["BASES", "float_base", "is_urdf", "links"]

#: Names of the joints gljmpa adds to a URDF's root link.
PLANAR_JOINTS = (("base_x", (1.0, 0.0, 0.0)), ("base_y", (0.0, 1.0, 0.0)),
                 ("base_yaw", (0.0, 0.0, 1.0)))


def is_urdf(xml: str) -> bool:
    """Whether ``xml`` is a URDF (its root element ``<robot>``), not an MJCF."""
    try:
        return ET.fromstring(xml).tag == "robot"
    except ET.ParseError:
        return False  # MuJoCo's own reader says what is wrong


def links(xml: str) -> list[str]:
    """The URDF's link names, in order."""
    return [link.get("name", "") for link in ET.fromstring(xml).iter("link")]


def float_base(spec, base: str, ee_link: str, links_named: list[str]) -> None:
    """Turn the URDF's ``spec`` into a free-floating robot in place (module docstring);
    ValueError for an unknown base, a URDF of more than one root link, or an end-effector link
    it does not have."""
    import mujoco

    from .spec_names import unique_name

    if base not in BASES:
        raise ValueError(f"unknown base {base!r} for a URDF robot; choose {' or '.join(BASES)}")
    roots = [b for b in spec.worldbody.bodies]
    if len(roots) != 1:
        raise ValueError(f"the URDF has {len(roots)} root links; a free-floating robot has one "
                         "(its base)")
    root = roots[0]
    if base == "free":
        root.add_freejoint(name=unique_name(spec, "joint", "base_free"))
    else:
        for name, axis in PLANAR_JOINTS:
            kind = (mujoco.mjtJoint.mjJNT_HINGE if name == "base_yaw"
                    else mujoco.mjtJoint.mjJNT_SLIDE)
            root.add_joint(name=unique_name(spec, "joint", name), type=kind, axis=list(axis))
    spec.option.gravity = [0.0, 0.0, 0.0]
    body = next((b for b in spec.bodies if b.name == ee_link), None)
    if body is None:
        raise ValueError(f"the URDF has no link {ee_link!r} (the end effector: --ee-site names "
                         f"a link of a URDF); its links: {', '.join(links_named)}")
    if spec.site(ee_link) is None:
        body.add_site(name=ee_link, pos=[0.0, 0.0, 0.0])
