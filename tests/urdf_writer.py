"""A URDF written from a compiled MuJoCo model of a shipped robot (tests only): the same bodies,
masses, inertias, joint axes and ranges, the base as the root link without its floating joints,
the end-effector site as a massless link on a fixed joint (MuJoCo fuses it into its parent)."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation


def _rpy(quat) -> str:
    w, x, y, z = (float(v) for v in quat)
    return " ".join(repr(float(v)) for v in Rotation.from_quat([x, y, z, w]).as_euler("xyz"))


def _xyz(v) -> str:
    return " ".join(repr(float(c)) for c in v)


def urdf_of(model, ee_site: str) -> str:
    """The URDF of ``model`` (module docstring); capsules become cylinders (URDF has none)."""
    lines = ['<robot name="robot">']
    for b in range(1, model.nbody):
        name = model.body(b).name
        lines.append(f'  <link name="{name}">')
        ixx, iyy, izz = (float(v) for v in model.body_inertia[b])
        lines.append(f'    <inertial><origin xyz="{_xyz(model.body_ipos[b])}" '
                     f'rpy="{_rpy(model.body_iquat[b])}"/>'
                     f'<mass value="{float(model.body_mass[b])!r}"/>'
                     f'<inertia ixx="{ixx!r}" iyy="{iyy!r}" izz="{izz!r}" ixy="0" ixz="0" '
                     f'iyz="0"/></inertial>')
        for g in range(model.ngeom):
            if model.geom_bodyid[g] != b:
                continue
            size, kind = model.geom_size[g], model.geom_type[g]
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                shape = f'<box size="{_xyz(2 * size)}"/>'
            elif kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
                shape = f'<cylinder radius="{float(size[0])!r}" length="{float(2 * size[1])!r}"/>'
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                shape = f'<sphere radius="{float(size[0])!r}"/>'
            else:
                continue
            lines.append(f'    <collision><origin xyz="{_xyz(model.geom_pos[g])}" '
                         f'rpy="{_rpy(model.geom_quat[g])}"/><geometry>{shape}</geometry>'
                         f'</collision>')
        lines.append("  </link>")
    for b in range(2, model.nbody):  # body 1 is the base, the root link
        parent = model.body(int(model.body_parentid[b])).name
        joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] == b]
        j = joints[0]
        limited = bool(model.jnt_limited[j])
        kind = "revolute" if limited else "continuous"
        lo, hi = (float(v) for v in model.jnt_range[j])
        limit = (f'<limit lower="{lo!r}" upper="{hi!r}" effort="1000" velocity="10"/>'
                 if limited else "")
        lines.append(f'  <joint name="{model.joint(j).name}" type="{kind}">'
                     f'<parent link="{parent}"/><child link="{model.body(b).name}"/>'
                     f'<origin xyz="{_xyz(model.body_pos[b])}" '
                     f'rpy="{_rpy(model.body_quat[b])}"/><axis xyz="{_xyz(model.jnt_axis[j])}"/>'
                     f'{limit}</joint>')
    site = model.site(ee_site)
    lines.append(f'  <link name="{ee_site}"/>')
    lines.append(f'  <joint name="{ee_site}_fixed" type="fixed"><parent '
                 f'link="{model.body(int(model.site_bodyid[site.id])).name}"/><child '
                 f'link="{ee_site}"/><origin xyz="{_xyz(model.site_pos[site.id])}" '
                 f'rpy="{_rpy(model.site_quat[site.id])}"/></joint>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def max_difference(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
