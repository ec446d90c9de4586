"""How far a free-floating robot's end effector reaches in its base frame, from its tree.

The output's end-effector part is the site's position in the base frame, so only the hinges on
the path from the base to the site's body move it; each turns everything beyond it about its own
axis. At the reference configuration (every joint at its ``qpos0``) take the anchors a_1 … a_k of
those hinges, in order from the base, and the site s; the links are d_i = a_{i+1} − a_i and
d_k = s − a_k, with lengths that no joint angle changes.

- Planar robot (every hinge parallel to the base's, the z axis): the site moves in the plane
  about a_1 like a planar serial chain with links |d_i| (their in-plane parts). With unlimited
  joints it reaches exactly the annulus max(0, 2 max|d_i| − Σ|d_i|) ≤ |e − a_1| ≤ Σ|d_i|.
- Spatial robot: |e − a_1| ≤ Σ|d_i| holds whatever the axes are (an outer bound; the inner
  one depends on the axes and is not checked).

Joint limits are not considered: the planner does not impose them either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mjcf_tree import HINGE, Tree


@dataclass(frozen=True)
class Reach:
    """The end effector's reach in the base frame: ``inner ≤ |e − centre| ≤ outer``."""

    centre: np.ndarray  # a_1 in the base frame (planar: its x, y)
    inner: float
    outer: float
    joint: str  # the hinge at the centre
    exact: bool  # the annulus is exactly the reachable set (planar), else an outer bound
    at: int  # where the end effector starts in the output y (planar 1, spatial 3)

    def check(self, y_d: np.ndarray) -> None:
        """ValueError if the target output ``y_d``'s end effector is out of reach (the system's
        ``target_check``)."""
        e = np.asarray(y_d, dtype=float)[self.at:self.at + self.centre.size]
        radius = float(np.linalg.norm(e - self.centre))
        if not math.isfinite(radius) or not (
                self.inner * (1 - 1e-12) <= radius <= self.outer * (1 + 1e-12)):
            point = ", ".join(f"{v:g}" for v in e)
            raise ValueError(
                f"target end effector ({point}) is at distance {radius:.6g} m from the joint "
                f"{self.joint!r}, outside the arm's reach [{self.inner:.6g}, {self.outer:.6g}] m "
                "(from the MJCF's link lengths, joint limits not considered)")


def reach(tree: Tree) -> Reach:
    """The :class:`Reach` of the robot ``tree`` (module docstring)."""
    from .floating_kinematics import poses

    bodies, joints = tree.body_rows, tree.joint_rows
    planar = tree.kind == "planar"
    x = np.zeros((1 if planar else 4) + tree.n_arm)
    if not planar:
        x[0] = 1.0  # the base's identity quaternion
    for row in joints:
        if int(row[9]) >= 0 and int(row[1]) == HINGE:
            x[int(row[9])] = row[8]  # qpos0
    R, o, _, anchors = poses(x, tree.packed())
    path = set()
    b = tree.ee_body
    while b >= 0:
        path.add(b)
        b = int(bodies[b, 0])
    chain = [j for j in range(len(joints))
             if joints[j, 10] == 1.0 and int(joints[j, 0]) in path]  # MuJoCo's order: base first
    if not chain:
        raise ValueError(f"the end-effector site {tree.ee_site!r} is on the base "
                         f"{tree.base_body!r}: no joint moves it in the base frame")
    base = tree.body_names.index(tree.base_body)
    Rb, ob = R[base], o[base]
    site = o[tree.ee_body] + R[tree.ee_body] @ tree.ee_pos
    points = [Rb.T @ (anchors[j] - ob) for j in chain] + [Rb.T @ (site - ob)]
    points = [p[:2] for p in points] if planar else points
    lengths = [float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:], strict=False)]
    total = sum(lengths)
    inner = max(0.0, 2.0 * max(lengths) - total) if planar else 0.0
    names = tree.arm_joints
    offset = 1 if planar else 4
    first = names[int(joints[chain[0], 9]) - offset]
    return Reach(centre=np.asarray(points[0], dtype=float), inner=inner, outer=total,
                 joint=first, exact=planar, at=1 if planar else 3)
