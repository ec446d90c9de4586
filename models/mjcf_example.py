"""A robot's example problem, kept beside its MJCF, and the problems `--model` builds.

``ROBOT.xml`` may have ``ROBOT.example.toml`` beside it (read with tomllib: data, never code):

    name = "SRC space robot (MJCF)"
    ee_site = "end_effector"
    momentum = [0.02]        # planar: a3; spatial: L (3 numbers)
    x0 = [0.0, 0.0, 0.3927]  # the reduced state
    target = [0.0, 0.6, 0.0] # the output y_d
    horizon = 20.0           # T [s]
    gamma = 0.5              # the iteration's step γ (13) by default (the paper's: 0.02)
    timestep = 0.00025       # the MuJoCo replay's time step by default (1e-3); plans keep it

    [limits]                 # what the MJCF cannot say (gljmpa.models.limits); all optional
    rate = 0.5236            # |θ'| ≤ rate [rad/s]: one number for every arm joint, or a table
    clearance = 0.05         # the distance the collision pairs keep [m]
    torque = 0.02            # |τ| ≤ torque [N m] (else the actuators' force ranges × gear)
    joint_range = { j1 = [-1.5708, 1.5708] }   # [rad] (else the MJCF's limited ranges)

Every key is optional; an option given on the command line wins. Without a target there is
nothing to plan. The initial guess is the paper's pattern for every input, u_i = 0.04 sin ωt.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from gljmpa.planner.basis import FourierBasis
from gljmpa.planner.input_file import MissingInputFile, read_text
from gljmpa.planner.problem import MAX_COEFFICIENTS, PlanningProblem

from .mjcf_robot import MJCFRobot

#: Shipped robots by name (``--model NAME``): their MJCF files in this folder.
SHIPPED = {"src": "src_robot.xml", "ssrms": "ssrms_robot.xml", "spot": "spot_robot.xml"}
_KEYS = {"name", "ee_site", "momentum", "x0", "target", "horizon", "gamma", "timestep",
         "limits", "base"}
#: Keys of an example's ``[limits]`` table.
LIMIT_KEYS = {"rate", "clearance", "torque", "joint_range"}


def model_path(model: str) -> Path:
    """The MJCF file ``model`` names: a shipped robot's name or a path."""
    if model in SHIPPED:
        return Path(__file__).with_name(SHIPPED[model])
    return Path(model)


def read_example(path: Path) -> dict:
    """The example beside the MJCF ``path`` ({} when there is none); ValueError naming a bad
    key, a wrong type or a malformed file."""
    example = path.with_name(path.stem + ".example.toml")
    try:
        text = read_text(example, "example")
    except MissingInputFile:
        return {}
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{example}: not valid TOML: {exc}") from None
    unknown = set(data) - _KEYS
    if unknown:
        raise ValueError(f"{example}: unknown key(s) {', '.join(sorted(unknown))}; known: "
                         f"{', '.join(sorted(_KEYS))}")
    for key in ("momentum", "x0", "target"):
        if key in data:
            data[key] = _numbers(data[key], f"{example}: {key}")
    for key in ("horizon", "gamma", "timestep"):
        if key in data:
            data[key] = _number(data[key], f"{example}: {key}")
    for key in ("name", "ee_site", "base"):
        if key in data and not isinstance(data[key], str):
            raise ValueError(f"{example}: {key} must be a string")
    if "limits" in data:
        data["limits"] = _limits(data["limits"], f"{example}: [limits]")
    return data


def _limits(table, what: str) -> dict:
    """The ``[limits]`` table's shape (its values are checked against the robot by
    :func:`gljmpa.models.limits.with_overrides`)."""
    if not isinstance(table, dict):
        raise ValueError(f"{what} must be a table")
    unknown = set(table) - LIMIT_KEYS
    if unknown:
        raise ValueError(f"{what}: unknown key(s) {', '.join(sorted(unknown))}; known: "
                         f"{', '.join(sorted(LIMIT_KEYS))}")
    out = {}
    for key in ("rate", "torque"):
        if key in table:
            value = table[key]
            out[key] = ({str(k): _number(v, f"{what} {key}.{k}") for k, v in value.items()}
                        if isinstance(value, dict) else _number(value, f"{what} {key}"))
    if "clearance" in table:
        out["clearance"] = _number(table["clearance"], f"{what} clearance")
    if "joint_range" in table:
        ranges = table["joint_range"]
        if not isinstance(ranges, dict):
            raise ValueError(f"{what} joint_range must be a table of joint = [lo, hi]")
        out["joint_range"] = {}
        for k, v in ranges.items():
            pair = _numbers(v, f"{what} joint_range.{k}")
            if len(pair) != 2:
                raise ValueError(f"{what} joint_range.{k} must be two numbers [lo, hi]")
            out["joint_range"][str(k)] = tuple(pair)
    return out


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _numbers(value, what: str) -> list[float]:
    """A key that takes a list (``momentum``, ``x0``, ``target``)."""
    if not isinstance(value, list) or not all(_is_number(v) for v in value):
        hint = f" (one number is written [{value!r}])" if _is_number(value) else ""
        raise ValueError(f"{what} must be a list of finite numbers, got "
                         f"{value!r}{hint}")
    return [float(v) for v in value]


def _number(value, what: str) -> float:
    """A key that takes one number (``horizon``, ``gamma``, ``timestep``)."""
    if not _is_number(value):
        hint = " (one number, not a list)" if isinstance(value, list) else ""
        raise ValueError(f"{what} must be a finite number, got {value!r}{hint}")
    return float(value)


def mjcf_problem(model: str, *, x0=None, target=None, momentum=None, horizon=None,
                 ee_site=None, base=None, harmonics: int = 2, orthonormal: bool = False,
                 max_coefficients: int = MAX_COEFFICIENTS) -> PlanningProblem:
    """The problem of the robot ``model`` (a shipped name, an MJCF path, or a URDF path with
    its floating ``base``): its example, with every argument given instead of the example's
    value."""
    path = model_path(model)
    example = read_example(path)
    ee, name = ee_site or example.get("ee_site", "ee"), example.get("name", path.stem)
    momentum = momentum if momentum is not None else example.get("momentum")
    robot = MJCFRobot.from_file(path, ee_site=ee, momentum=momentum, name=name,
                                replay_timestep=example.get("timestep"),
                                base=base or example.get("base"))
    system = robot.system
    target = target if target is not None else example.get("target")
    if target is None:
        raise ValueError(f"no target for {path.name}: give --target ({system.r} numbers: "
                         f"{' '.join(system.output_labels)}) or put one in "
                         f"{path.stem}.example.toml")
    x0 = x0 if x0 is not None else example_state(robot, example)
    T = horizon if horizon is not None else example.get("horizon", 20.0)
    basis = FourierBasis(T=T, harmonics=harmonics, orthonormal=orthonormal)
    lam0 = (example_lambda0(system.m, basis)
            if system.m * basis.size <= max_coefficients else None)
    return PlanningProblem(system=system, x0=x0, y_d=target, basis=basis, lambda0=lam0,
                           name=f"{robot.name}: example", max_coefficients=max_coefficients)


def example_lambda0(m: int, basis: FourierBasis) -> np.ndarray | None:
    """The initial guess of an example: the paper's pattern for every one of the m inputs,
    u_i = 0.04 sin ωt (None without harmonics: a constant basis has no sin ωt)."""
    if basis.harmonics < 1:
        return None
    lam0 = np.zeros(m * basis.size)
    lam0[1::basis.size] = 0.04 / basis.scale[1]
    return lam0


def example_state(robot: MJCFRobot, example: dict) -> np.ndarray:
    """The example's x0, else :func:`_rest_state`."""
    return np.asarray(example["x0"], dtype=float) if "x0" in example else _rest_state(robot)


def _rest_state(robot: MJCFRobot) -> np.ndarray:
    """Every joint coordinate zero (the base's orientation the identity)."""
    n_arm = robot.tree.n_arm
    if robot.tree.kind == "planar":
        return np.zeros(1 + n_arm)
    return np.concatenate([[1.0, 0.0, 0.0, 0.0], np.zeros(n_arm)])
