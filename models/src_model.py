"""The SRC free-floating space robot as a :class:`~gljmpa.models.robot.RobotModel`.

Its parameters (:class:`~gljmpa.models.src_params.SRCParameters`) and angular momentum a3
determine everything: the reduced model (17) (:mod:`gljmpa.models.src_robot`), the MJCF
(:mod:`gljmpa.models.src_mjcf`) and the inverse-kinematics branches
(:mod:`gljmpa.models.src_ik`, :mod:`gljmpa.models.src_branches`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from gljmpa.planner.system import ControlAffineSystem

from . import src_robot
from .robot import BranchTools, EndState, RobotModel, register
from .src_branches import src_branch_tools, src_end_states
from .src_ik import BRANCHES, branch_of
from .src_mjcf import ARM_JOINTS, BASE_JOINTS, src_mjcf
from .src_params import SRCParameters


@register
@dataclass(frozen=True, eq=False)
class SRCModel(RobotModel):
    """The SRC robot with parameters ``params`` and angular momentum ``a3`` [kg m²/s].

    Raises
    ------
    ValueError
        ``a3`` is not a finite number.
    """

    kind = "src"
    declares_limits = False  # its MJCF (src_mjcf): no joint limits, no contacts, as the paper
    base_joints = BASE_JOINTS
    arm_joints = ARM_JOINTS
    state_joints = ("phi", *ARM_JOINTS)
    ee_site = "end_effector"
    base_body = "base"
    branches = BRANCHES

    params: SRCParameters = field(default_factory=SRCParameters)
    a3: float = 0.02

    def __post_init__(self) -> None:
        if not isinstance(self.params, SRCParameters):
            raise TypeError(f"params must be SRCParameters, got {type(self.params).__name__}")
        a3 = self.a3
        if isinstance(a3, bool) or not isinstance(a3, int | float | np.floating) or not (
                math.isfinite(a3)):
            raise ValueError(f"a3 must be a finite number, got {a3!r}")
        object.__setattr__(self, "a3", float(a3))

    @functools.cached_property
    def system(self) -> ControlAffineSystem:
        """System (17) with the robot's B, C, D, I, a3 and link lengths."""
        p = self.params
        return ControlAffineSystem(
            n=3, m=2, r=3, drift=src_robot.drift, input_matrix=src_robot.input_matrix,
            output=src_robot.output, state_jacobian=src_robot.state_jacobian,
            output_jacobian=src_robot.output_jacobian,
            params=np.array([p.I, p.B, p.C, p.D, self.a3, p.l1, p.l2]),
            state_labels=src_robot.STATE_LABELS, input_labels=src_robot.INPUT_LABELS,
            output_labels=src_robot.OUTPUT_LABELS, name="SRC space robot (17)",
            target_check=src_robot.reach_check(p), model=self, stage=src_robot.stage,
            lean_stage=True)

    @property
    def angular_momentum(self) -> float:
        return self.a3

    def describe(self) -> str:
        return f"a3 = {self.a3:g}"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "parameters": self.params.to_dict(), "a3": self.a3}

    @classmethod
    def from_dict(cls, data: dict) -> SRCModel:
        try:
            return cls(params=SRCParameters(**data["parameters"]), a3=data["a3"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"incomplete SRC model description: {exc!r}") from None

    def mjcf(self, *, target: np.ndarray, timestep: float = 0.001,
             integrator: str = "RK4") -> str:
        """The MJCF of :func:`~gljmpa.models.src_mjcf.src_mjcf`; the marker at the end-effector
        part (x_e, y_e) of the output ``target`` = (φ, x_e, y_e)."""
        return src_mjcf(self.params, timestep=timestep, integrator=integrator,
                        target=(float(target[1]), float(target[2])))

    def branch_of(self, x) -> str:
        """``elbow-up``, ``elbow-down`` or ``singular``
        (:func:`~gljmpa.models.src_ik.branch_of`)."""
        return branch_of(x)

    def branch_tools(self, problem, lifts: int = 1) -> BranchTools:
        return src_branch_tools(problem, self.params, lifts)

    def end_states(self, problem, lifts: int = 1) -> list[EndState]:
        return src_end_states(problem, self.params, lifts)


def src_system(params: SRCParameters | None = None, a3: float = 0.02) -> ControlAffineSystem:
    """System (17) of the SRC robot with angular momentum ``a3`` [kg m²/s]."""
    return SRCModel(params or SRCParameters(), a3).system
