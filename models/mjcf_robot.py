"""Any free-floating robot from its MJCF, as a :class:`~gljmpa.models.robot.RobotModel`.

MuJoCo parses the MJCF (:mod:`gljmpa.models.mjcf_tree`); gljmpa computes the reduced model
ẋ = M#(x) a + W(x) u, y = k(x) from the tree (:mod:`gljmpa.models.floating_kinematics`). The
robot is described by the MJCF's text and the asset files it uses (so a saved plan carries its
robot whole: :mod:`gljmpa.models.mjcf_files`), the end effector's site, the momentum a (planar:
the angular momentum a3 about the centre of mass, about the world's z axis; spatial: L, three
numbers, world frame) and the MuJoCo replay's time step its example recommends.

State and output: planar x = (φ, θ), y = (φ, x_e, y_e), the end effector in the base frame;
spatial x = (q, θ), q the base's unit quaternion (w, x, y, z), y = (rotation vector of q,
end effector in the base frame).
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gljmpa.planner.input_file import LIMITS, MissingInputFile, size_text
from gljmpa.planner.system import ControlAffineSystem

from . import floating_kinematics as fk
from .mjcf_files import (
    MAX_XML_CHARS,
    check_asset_name,
    model_from_string,
    read_mjcf,
    spec_from_string,
)
from .mjcf_tree import BODY_ROW, HEADER, Tree, tree_from_model
from .planar_codegen import planar_module
from .reach import reach
from .robot import RobotModel, register
from .spec_names import compile_additions, element, name_of, unique_name
from .urdf import BASES, float_base, is_urdf, links


@register
@dataclass(frozen=True, eq=False)
class MJCFRobot(RobotModel):
    """The free-floating robot of the MJCF text ``xml`` (see the module docstring).

    Raises
    ------
    ValueError
        MuJoCo rejects the MJCF, the robot is not one the reduced model handles
        (:func:`~gljmpa.models.mjcf_tree.tree_from_model` says why), or the momentum has the
        wrong size or is not finite.
    """

    kind = "mjcf"

    xml: str
    ee_site: str = "ee"
    momentum: tuple | None = None  # None: zero, of the base's size
    name: str = "MJCF robot"
    assets: Mapping[str, bytes] | None = None  # the files the MJCF names, by name (read_mjcf)
    replay_timestep: float | None = None  # MuJoCo replay step its example sets [s], > 0
    base: str | None = None  # a URDF's floating base, "free" or "planar" (gljmpa.models.urdf)

    def __post_init__(self) -> None:
        if not isinstance(self.xml, str) or len(self.xml) > MAX_XML_CHARS:
            raise ValueError(f"the MJCF must be text of at most {MAX_XML_CHARS} characters")
        assets = dict(self.assets or {})
        for key, value in assets.items():
            check_asset_name(key)
            if not isinstance(value, bytes):
                raise ValueError(f"the MJCF asset {key!r} must be bytes")
        if sum(len(v) for v in assets.values()) > LIMITS["MJCF asset"]:
            raise ValueError(f"an MJCF's assets may have at most "
                             f"{size_text(LIMITS['MJCF asset'])} together")
        if self.replay_timestep is not None and not (
                isinstance(self.replay_timestep, int | float)
                and not isinstance(self.replay_timestep, bool)
                and math.isfinite(self.replay_timestep) and self.replay_timestep > 0):
            raise ValueError(f"a robot's replay time step must be a positive number of "
                             f"seconds, got {self.replay_timestep!r}")
        object.__setattr__(self, "assets", assets)
        urdf = is_urdf(self.xml)
        if urdf and self.base is None:
            raise ValueError(f"a URDF robot needs its floating base: --base "
                             f"{' or '.join(BASES)}")
        if not urdf and self.base is not None:
            raise ValueError("--base applies to a URDF robot; an MJCF declares its base's "
                             "joints itself")
        if urdf:
            try:
                compiled = self._spec().compile()
            except ValueError as exc:
                raise ValueError(f"MuJoCo rejected the URDF: {' '.join(str(exc).split())}"
                                 ) from None
        else:
            compiled = model_from_string(self.xml, self.assets)
        tree = tree_from_model(compiled, self.ee_site)
        size = 1 if tree.kind == "planar" else 3
        given = (0.0,) * size if self.momentum is None else self.momentum
        momentum = tuple(np.atleast_1d(np.asarray(given, dtype=float)).tolist())
        if len(momentum) != size or not all(math.isfinite(v) for v in momentum):
            raise ValueError(f"a {tree.kind} robot's momentum is {size} finite number(s) "
                             f"({'a3' if size == 1 else 'L about the centre of mass'}), got "
                             f"{self.momentum!r}")
        set_ = object.__setattr__
        set_(self, "momentum", momentum)
        set_(self, "tree", tree)
        set_(self, "reach", reach(tree))
        # references, valid in every model gljmpa compiles: names, an unnamed element's id
        set_(self, "base_joints", tree.base_joint_refs)
        set_(self, "arm_joints", tree.arm_joint_refs)
        set_(self, "base_body", tree.base_body_ref)
        set_(self, "state_joints", ((tree.base_joint_refs[2], *tree.arm_joint_refs)
                                    if tree.kind == "planar" else tree.arm_joint_refs))

    @classmethod
    def from_file(cls, path, **kwargs) -> MJCFRobot:
        """The robot of the MJCF file ``path``, its includes and assets read from its folder
        (:func:`~gljmpa.models.mjcf_files.read_mjcf`; ValueError if missing, not a regular
        file, too big, or naming a file outside its folder)."""
        from pathlib import Path

        path = Path(path)
        try:
            xml, assets = read_mjcf(path)
        except MissingInputFile:
            raise ValueError(f"no MJCF file {path}") from None
        return cls(xml=xml, assets=assets, **{"name": path.stem, **kwargs})

    @functools.cached_property
    def system(self) -> ControlAffineSystem:
        tree: Tree = self.tree
        planar = tree.kind == "planar"
        n = (1 if planar else 4) + tree.n_arm
        state = (("φ", *tree.arm_joints) if planar  # labels: names, or "#" and the id
                 else ("q_w", "q_x", "q_y", "q_z", *tree.arm_joints))
        outputs = (("φ", "x_e", "y_e") if planar
                   else ("r_x", "r_y", "r_z", "x_e", "y_e", "z_e"))
        # Exact state Jacobians (planar: closed form; spatial: the momentum matrix's derivatives),
        # from a fused stage that evaluates the tree once: for a planar robot, code generated for
        # its tree (gljmpa.models.planar_codegen), as fast as a hand-derived model.
        params = np.concatenate([tree.packed(), self.momentum])
        generated = planar_module(params) if planar else None
        return ControlAffineSystem(
            n=n, m=tree.n_arm, r=3 if planar else 6, drift=fk.drift,
            input_matrix=fk.input_matrix,
            output=generated.output if planar else fk.output,
            state_jacobian=fk.planar_state_jacobian if planar else fk.state_jacobian,
            output_jacobian=(generated.output_jacobian if planar
                             else fk.spatial_output_jacobian),
            stage=generated.stage if planar else fk.spatial_stage,
            stage_workspace=None if planar else fk.stage_workspace, lean_stage=True,
            params=params, state_labels=state,
            input_labels=tuple(f"{j}'" for j in tree.arm_joints), output_labels=outputs,
            name=f"{self.name} ({tree.kind}, {tree.n_arm} joints)", model=self,
            target_check=self.reach.check)

    def _spec(self):
        """The robot's ``MjSpec``: the MJCF's, or the URDF's with its floating base
        (:func:`~gljmpa.models.urdf.float_base`)."""
        spec = spec_from_string(self.xml, self.assets)
        if self.base is not None:
            float_base(spec, self.base, self.ee_site, links(self.xml))
        return spec

    def system_with(self, params: np.ndarray) -> ControlAffineSystem:
        """The reduced model with the parameter vector ``params`` in place of the tree's
        (the same layout, :meth:`Tree.packed` then the momentum: other inertial parameters and
        momentum, e.g. learnt from a motion), on the kernels that read the tree as data: a
        planar robot's generated code has the nominal numbers folded in, so it is not used
        (ValueError unless the layout and the kinematic part are this robot's)."""
        params = np.asarray(params, dtype=float)
        nominal = self.system.params
        if params.shape != nominal.shape or not np.all(np.isfinite(params)):
            raise ValueError(f"the parameters must be {nominal.size} finite numbers, got shape "
                             f"{params.shape}")
        tree = self.tree
        nb, end = len(tree.body_rows), HEADER + tree.body_rows.size + tree.joint_rows.size
        rows = params[HEADER:HEADER + tree.body_rows.size].reshape(nb, BODY_ROW)
        if not (np.array_equal(params[:HEADER], nominal[:HEADER])
                and np.array_equal(params[HEADER + tree.body_rows.size:end],
                                   nominal[HEADER + tree.body_rows.size:end])
                and np.array_equal(rows[:, :8], tree.body_rows[:, :8])):
            raise ValueError("the parameters' kinematic part (header, bodies' poses, joints) is "
                             "not this robot's")
        system = dataclasses.replace(self.system, params=params,
                                     name=self.system.name + " (learnt)")
        if self.tree.kind != "planar":
            return system
        return dataclasses.replace(system, output=fk.output,
                                   output_jacobian=fk.planar_output_jacobian,
                                   stage=fk.planar_stage, stage_workspace=fk.stage_workspace)

    @property
    def spatial(self) -> bool:
        return self.tree.kind != "planar"

    @property
    def angular_momentum(self) -> float:
        if self.spatial:
            raise ValueError("a spatial robot's angular momentum is a vector: "
                             "angular_momentum_vector")
        return self.momentum[0]

    @property
    def angular_momentum_vector(self) -> np.ndarray:
        return np.array(self.momentum if self.spatial else (0.0, 0.0, self.momentum[0]))

    def describe(self) -> str:
        return f"momentum {', '.join(f'{v:g}' for v in self.momentum)}"

    def to_dict(self) -> dict:
        data = {"kind": self.kind, "xml": self.xml, "ee_site": self.ee_site,
                "momentum": list(self.momentum), "name": self.name}
        if self.assets:
            data["assets"] = {k: base64.b64encode(v).decode("ascii")
                              for k, v in self.assets.items()}
        if self.replay_timestep is not None:
            data["replay_timestep"] = self.replay_timestep
        if self.base is not None:
            data["base"] = self.base
        return data

    @classmethod
    def from_dict(cls, data: dict) -> MJCFRobot:
        try:
            assets = data.get("assets", {})
            if not isinstance(assets, dict) or not all(isinstance(v, str)
                                                       for v in assets.values()):
                raise ValueError("an MJCF robot's assets must be a JSON object of base64 texts")
            return cls(xml=data["xml"], ee_site=data["ee_site"], momentum=data["momentum"],
                       name=data.get("name", "MJCF robot"),
                       assets={k: base64.b64decode(v, validate=True) for k, v in assets.items()},
                       replay_timestep=data.get("replay_timestep"), base=data.get("base"))
        except binascii.Error as exc:
            raise ValueError(f"an MJCF robot's asset is not base64: {exc}") from None
        except (KeyError, TypeError) as exc:
            raise ValueError(f"incomplete MJCF robot description: {exc!r}") from None

    def mjcf(self, *, target: np.ndarray, timestep: float = 0.001,
             integrator: str = "RK4") -> str:
        """:meth:`mjcf_spec` written out (MuJoCo's writer keeps 6 significant digits: to
        simulate the robot, compile the spec itself, as :meth:`mujoco_model` does)."""
        return self.mjcf_spec(target=target, timestep=timestep, integrator=integrator).to_xml()

    def mjcf_spec(self, *, target: np.ndarray, timestep: float = 0.001,
                  integrator: str = "RK4"):
        """The robot's MJCF as a ``mujoco.MjSpec``, with MuJoCo's options for a replay, a motor
        on every arm joint that has no actuator, and a red marker site at the output target's
        end-effector part, in the base's frame: the MJCF's own site ``target`` on the base if
        it has one (the shipped models do), else one gljmpa adds, named ``target`` unless a
        site already is (then ``gljmpa_target``, made unique). Every name gljmpa adds is unique
        among the MJCF's own (:mod:`gljmpa.models.spec_names`); an unnamed arm joint is given a
        name for its motor to point at."""
        import mujoco

        from .names import INTEGRATORS

        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown MuJoCo integrator {integrator!r}; choose one of "
                             f"{', '.join(INTEGRATORS)}")
        spec = self._spec()
        spec.compile()  # MuJoCo accepted the MJCF (__post_init__); this numbers its elements
        spec.option.timestep = float(timestep)
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        # the joints an actuator drives (names are per kind: a tendon may share a joint's)
        driven = {a.target for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
        for ref in self.arm_joints:
            joint = name_of(spec, "joint", ref)
            if joint not in driven:
                motor = spec.add_actuator(name=unique_name(spec, "actuator",
                                                           f"gljmpa_motor_{joint}"),
                                          target=joint)
                motor.trntype = mujoco.mjtTrn.mjTRN_JOINT
                motor.set_to_motor()
        target = np.asarray(target, dtype=float)
        where = ([target[1], target[2], 0.1] if self.tree.kind == "planar"
                 else list(target[3:6]))
        base = element(spec, "body", self.base_body)
        marker = spec.site("target")
        if marker is None or marker.parent.id != base.id:
            # a sphere of 2 % of the arm's reach (the SRC's 4.5 cm at 1.2 m), seen at any size
            radius = max(0.045, 0.02 * float(self.reach.outer))
            name = "target" if marker is None else unique_name(spec, "site", "gljmpa_target")
            marker = base.add_site(name=name, size=[radius, 0, 0], rgba=[1, 0.1, 0.1, 1])
        marker.pos = where
        return spec

    def mujoco_model(self, *, target: np.ndarray, timestep: float = 0.001,
                     integrator: str = "RK4"):
        """The compiled ``mujoco.MjModel`` of :meth:`mjcf_spec` (MuJoCo accepted the MJCF, so
        a failure here is gljmpa's own: RuntimeError saying so)."""
        spec = self.mjcf_spec(target=target, timestep=timestep, integrator=integrator)
        return compile_additions(spec, f"the MuJoCo model of {self.name}")
