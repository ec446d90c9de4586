"""Where a joint's coordinates sit in MuJoCo's qpos and qvel, for any kind of joint.

No MuJoCo import: the renderer's OpenGL backend must be chosen before MuJoCo is imported
(:mod:`gljmpa.validation.gl`), and the replay's modules use these too.
"""

from __future__ import annotations

import numpy as np

#: qpos and qvel widths of MuJoCo's free (0) and ball (1) joints (mjtJoint's values); hinges
#: and slides have one.
_QPOS_WIDTH, _DOF_WIDTH = {0: 7, 1: 4}, {0: 6, 1: 3}


def joint_qpos(model, joints) -> np.ndarray:
    """qpos addresses of ``joints``, every coordinate of each (free: 7, ball: 4). A joint is
    given by its name or, unnamed, its id (a robot's references,
    :mod:`gljmpa.models.spec_names`)."""
    return _addresses(model, joints, "qposadr", _QPOS_WIDTH)


def joint_dofs(model, joints) -> np.ndarray:
    """qvel (dof) addresses of ``joints`` (names or ids), every dof of each (free: 6,
    ball: 3)."""
    return _addresses(model, joints, "dofadr", _DOF_WIDTH)


def _addresses(model, joints, field: str, widths: dict) -> np.ndarray:
    """The addresses each of ``joints`` takes from its ``field`` on, ``widths[type]`` of them
    (1 for a hinge or a slide)."""
    out = []
    for ref in joints:
        joint = model.joint(ref)  # a name or an id
        start = int(getattr(joint, field)[0])
        out.extend(range(start, start + widths.get(int(joint.type[0]), 1)))
    return np.array(out, dtype=int)
