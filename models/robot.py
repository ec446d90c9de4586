"""A robot as data: what every layer above the planner may ask of a robot model.

A :class:`RobotModel` owns its reduced model (a :class:`~gljmpa.planner.ControlAffineSystem`
whose ``model`` is the robot), builds planning problems for it, saves and loads itself, knows its
MuJoCo model and the names of its joints and sites, and, where it has them, its inverse-kinematics
branches. Code above this layer asks the model, never a string tag. Saved plans and replays store
``to_dict()``; :func:`model_from_dict` is the one place a stored ``kind`` picks the class.
"""

from __future__ import annotations

import abc
import dataclasses
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gljmpa.planner.basis import FourierBasis
from gljmpa.planner.problem import MAX_COEFFICIENTS, PlanningProblem
from gljmpa.planner.system import ControlAffineSystem

from .names import INTEGRATORS

__all__ = ["RobotModel", "BranchTools", "EndState", "register", "model_from_dict",
           "problem_from_dict", "INTEGRATORS"]


@dataclass(frozen=True)
class BranchTools:
    """What the optimizer and the studies need about a robot's inverse-kinematics branches.

    branch_of : callable (x_T) -> str     the branch a state lies in
    lower_bound : callable (branch) -> float   a lower bound on the length in that branch
    branch_starts : dict branch → λ       a warm start aimed at each branch
    lift_starts : dict label → λ          warm starts to the other windings of the joints
    aims : dict label → branch            the branch each of the lift starts aims at
    """

    branch_of: Callable[[np.ndarray], str]
    lower_bound: Callable[[str], float]
    branch_starts: dict[str, np.ndarray]
    lift_starts: dict[str, np.ndarray]
    aims: dict[str, str] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class EndState:
    """A state the motion may end in: its inverse-kinematics branch, the extra turns of the
    joints beyond the lift of the IK solution nearest to x0 (``winding``), and the state."""

    branch: str
    winding: tuple[int, ...]
    x_end: np.ndarray

    @property
    def label(self) -> str:
        """``elbow-up`` for the nearest lift, ``elbow-up +0,+1`` for a wound one."""
        if not any(self.winding):
            return self.branch
        return f"{self.branch} " + ",".join(f"{k:+d}" for k in self.winding)


class RobotModel(abc.ABC):
    """The interface of a robot model (see the module docstring).

    Joint names refer to the robot's MJCF: ``base_joints`` move the free-floating base,
    ``arm_joints`` are the actuated joints, ``state_joints`` are the joints whose positions are
    the reduced model's state x, in order; ``ee_site`` is the end effector and ``base_body``
    the body whose frame the output is expressed in.
    """

    kind: ClassVar[str]
    base_joints: ClassVar[tuple[str, ...]]
    arm_joints: ClassVar[tuple[str, ...]]
    state_joints: ClassVar[tuple[str, ...]]
    ee_site: ClassVar[str]
    base_body: ClassVar[str]

    @property
    @abc.abstractmethod
    def system(self) -> ControlAffineSystem:
        """The reduced model; its ``model`` is this robot."""

    #: Whether the base is spatial (a free joint; x starts with its quaternion) or planar.
    spatial: ClassVar[bool] = False

    @property
    @abc.abstractmethod
    def angular_momentum(self) -> float:
        """A planar robot's angular momentum about the centre of mass the reduced model assumes
        (its z component, a3)."""

    @property
    def angular_momentum_vector(self) -> np.ndarray:
        """The angular momentum L about the centre of mass the reduced model assumes, (3,),
        world frame: a planar robot's (0, 0, a3)."""
        return np.array([0.0, 0.0, self.angular_momentum])

    @abc.abstractmethod
    def to_dict(self) -> dict:
        """JSON-ready description, ``{"kind": …, …}``, that :meth:`from_dict` reads back."""

    @classmethod
    @abc.abstractmethod
    def from_dict(cls, data: dict) -> RobotModel:
        """The model described by ``data`` (ValueError naming what is wrong)."""

    #: Whether the robot's MJCF may declare limits or collision geoms (``--constraints
    #: auto`` reads them from its compiled model); False for an MJCF gljmpa writes without.
    declares_limits: ClassVar[bool] = True

    @abc.abstractmethod
    def mjcf(self, *, target: np.ndarray, timestep: float, integrator: str) -> str:
        """MJCF text of the robot, with a marker at the output ``target``."""

    def mjcf_spec(self, *, target: np.ndarray, timestep: float = 0.001,
                  integrator: str = "RK4"):
        """:meth:`mjcf` as a ``mujoco.MjSpec``, to edit and compile without writing it out:
        MuJoCo writes MJCF with 6 significant digits, so a model that went through
        ``MjSpec.to_xml`` is not the reduced model's robot to 1e-12 (ValueError if MuJoCo
        rejects it)."""
        import mujoco

        from .mjcf_files import check_self_contained

        text = self.mjcf(target=target, timestep=timestep, integrator=integrator)
        check_self_contained(text, {})  # nothing from disk: MuJoCo would read the current folder
        try:
            return mujoco.MjSpec.from_string(text)
        except ValueError as exc:
            raise ValueError(f"MuJoCo rejected the model of the {self.system.name}: {exc}"
                             ) from None

    def mujoco_model(self, *, target: np.ndarray, timestep: float = 0.001,
                     integrator: str = "RK4"):
        """The compiled ``mujoco.MjModel`` of :meth:`mjcf_spec` (ValueError if MuJoCo rejects
        it)."""
        spec = self.mjcf_spec(target=target, timestep=timestep, integrator=integrator)
        try:
            return spec.compile()
        except ValueError as exc:
            raise ValueError(f"MuJoCo rejected the model of the {self.system.name}: {exc}"
                             ) from None

    def describe(self) -> str:
        """A few words for report headers."""
        return self.system.name

    def problem(self, *, x0, y_d, T: float, harmonics: int = 2, orthonormal: bool = False,
                lambda0=None, name: str = "problem",
                max_coefficients: int = MAX_COEFFICIENTS) -> PlanningProblem:
        """A planning problem for this robot with the Fourier basis of (11)."""
        basis = FourierBasis(T=T, harmonics=harmonics, orthonormal=orthonormal)
        return PlanningProblem(system=self.system, x0=x0, y_d=y_d, basis=basis, lambda0=lambda0,
                               name=name, max_coefficients=max_coefficients)

    def branch_tools(self, problem: PlanningProblem, lifts: int = 1) -> BranchTools | None:
        """Inverse-kinematics branches of ``problem``'s target, or None when unknown."""
        return None

    #: The names of the robot's inverse-kinematics branches (none when its IK is not known).
    branches: ClassVar[tuple[str, ...]] = ()

    def end_states(self, problem: PlanningProblem, lifts: int = 1) -> list[EndState] | None:
        """The states reaching ``problem``'s target in each branch, the joints wound by up to
        ``lifts`` turns beyond the nearest lift; None when the robot's IK is not known."""
        return None


_KINDS: dict[str, type[RobotModel]] = {}

#: Modules of gljmpa's own models, imported (so registered) when a description is read: the
#: package loads its modules on first use, so they may not have been imported yet.
_BUILT_IN = ("gljmpa.models.src_model", "gljmpa.models.mjcf_robot")


def register(cls: type[RobotModel]) -> type[RobotModel]:
    """Class decorator: make ``cls`` loadable by :func:`model_from_dict` under ``cls.kind``."""
    _KINDS[cls.kind] = cls
    return cls


def model_from_dict(data) -> RobotModel:
    """The robot model a saved ``to_dict()`` describes.

    Raises
    ------
    ValueError
        ``data`` is not a mapping with a known ``kind``, or the model rejects its contents.
    """
    if not isinstance(data, dict):
        raise ValueError(f"a robot model must be described by a JSON object, got "
                         f"{type(data).__name__}")
    for module in _BUILT_IN:
        importlib.import_module(module)
    kind = data.get("kind")
    if kind not in _KINDS:
        raise ValueError(f"unknown robot model kind {kind!r}; known: {', '.join(sorted(_KINDS))}")
    return _KINDS[kind].from_dict(data)


def problem_from_dict(data) -> PlanningProblem:
    """Rebuild a planning problem from ``PlanningProblem.to_dict()`` of a robot's problem.

    Plans saved by gljmpa 0.1 describe the SRC robot under ``metadata`` instead of ``model``;
    they are read too.

    Raises
    ------
    ValueError
        Not a robot problem, or an incomplete or invalid description (the message says which).
    """
    if not isinstance(data, dict):
        raise ValueError(f"the problem description must be a JSON object, got "
                         f"{type(data).__name__}")
    described = data.get("model")
    legacy = data.get("metadata")
    if described is None and isinstance(legacy, dict) and legacy.get("model") == "src":
        described = {"kind": "src", "parameters": legacy.get("parameters"),
                     "a3": legacy.get("a3")}
    if described is None:
        raise ValueError(f"the problem of system {data.get('system', '?')!r} names no robot "
                         "model, so it cannot be rebuilt")
    model = model_from_dict(described)
    try:
        basis = data["basis"]
        problem = model.problem(x0=data["x0"], y_d=data["y_d"], T=float(data["T"]),
                                harmonics=int(basis["harmonics"]),
                                orthonormal=bool(basis["orthonormal"]),
                                lambda0=data["lambda0"], name=str(data.get("name", "problem")))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"incomplete problem description: missing or malformed {exc}") from None
    if data.get("constraints") is None:
        return problem
    from .robot_constraints import constrained_from_dict

    return constrained_from_dict(problem, data["constraints"])
