"""Inverse kinematics of the SRC robot's 2-link arm, in the base frame.

For a target output y_d = (φ_d, x_e, y_e) the states with k(x) = y_d are x = (φ_d, θ1, θ2) with
(θ1, θ2) one of the two solutions of the planar 2-link arm (Spong & Vidyasagar, *Robot Dynamics
and Control*, the geometric approach to the planar elbow arm), up to 2π in each joint::

    r² = x_e² + y_e²,   c2 = (r² − l1² − l2²) / (2 l1 l2),   s2 = ±√(1 − c2²)
    θ2 = atan2(s2, c2),   θ1 = atan2(y_e, x_e) − atan2(l2 s2, l1 + l2 c2)

Branches (the geometric convention)::

    elbow-up    ⟺  sin θ2 < 0   the elbow lies to the left of the directed line
                                 shoulder (joint θ1) → end effector
    elbow-down  ⟺  sin θ2 > 0   the elbow lies to its right

(with the elbow e = l1 (cos θ1, sin θ1) and the end effector p, the cross product
p × e = −l1 l2 sin θ2, positive when e is to the left of the line 0 → p). On the boundary of the
reach annulus, |l1 − l2| ≤ r ≤ l1 + l2, sin θ2 = 0 and both branches coincide.

φ is not an angle of the output map's periodicity: k(x) contains φ itself, so only θ1 and θ2
are shifted by multiples of 2π when looking for the state nearest to a given one.
"""

from __future__ import annotations

import math

import numpy as np

from gljmpa.planner.checks import finite_vector

from .src_params import SRCParameters
from .src_robot import reach_check

#: The two inverse-kinematics branches, named after the elbow's side (module docstring).
BRANCHES = ("elbow-up", "elbow-down")

#: ``branch_of`` calls a state "singular" (stretched or folded arm) when |sin θ2| is below this.
SINGULAR_SIN = 1e-9

_TWO_PI = 2.0 * math.pi


def _wrap(angle: float) -> float:
    """The angle in (−π, π] equal to ``angle`` modulo 2π."""
    return math.pi - (math.pi - angle) % _TWO_PI


def ik_solutions(y_d, params: SRCParameters | None = None) -> dict[str, np.ndarray]:
    """Both states reaching the output ``y_d``, one per branch.

    Convention (Spong & Vidyasagar, geometric): **elbow-up ⟺ sin θ2 < 0** (the elbow lies to
    the left of the directed line from joint θ1 to the end effector), **elbow-down ⟺
    sin θ2 > 0**. On the boundary of the reach both solutions coincide (sin θ2 = 0).

    Parameters
    ----------
    y_d : (3,) array_like
        Target output (φ_d, x_e, y_e): base angle and end effector in the base frame.
    params : SRCParameters, optional
        Link lengths l1, l2 (default: the paper's robot).

    Returns
    -------
    dict
        ``{"elbow-up": x_up, "elbow-down": x_down}``, each a (3,) array (φ_d, θ1, θ2) with
        θ1, θ2 in (−π, π]; ``models.src_robot.output(x) == y_d`` up to round-off.

    Raises
    ------
    ValueError
        ``y_d`` is not a finite 3-vector, or (x_e, y_e) lies outside the reach annulus
        [|l1 − l2|, l1 + l2] (the message names the distance and the reach).
    """
    params = params or SRCParameters()
    y_d = finite_vector(y_d, 3, "target y_d")
    reach_check(params)(y_d)
    phi, xe, ye = (float(v) for v in y_d)
    l1, l2 = params.l1, params.l2
    inner, outer = params.reach
    r = math.hypot(xe, ye)
    # law of cosines: c2 = (r² − l1² − l2²) / (2 l1 l2), clipped against round-off, and
    # 1 − c2² = (outer² − r²)(r² − inner²) / (2 l1 l2)² in factored form, so that sin θ2 is
    # exactly 0 on the boundary of the reach
    c2 = min(1.0, max(-1.0, (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)))
    s2_abs = math.sqrt(max(0.0, (outer - r) * (outer + r) * (r - inner) * (r + inner))) / (
        2.0 * l1 * l2)
    out = {}
    for branch, s2 in (("elbow-up", -s2_abs), ("elbow-down", s2_abs)):
        theta2 = _wrap(math.atan2(s2, c2))
        theta1 = _wrap(math.atan2(ye, xe) - math.atan2(l2 * s2, l1 + l2 * c2))
        out[branch] = np.array([phi, theta1, theta2])
    return out


def branch_of(x) -> str:
    """The branch of a state: ``"elbow-up"`` (sin θ2 < 0), ``"elbow-down"`` (sin θ2 > 0), or
    ``"singular"`` when |sin θ2| < 1e-9 (arm stretched or folded).

    Parameters
    ----------
    x : (3,) array_like
        State (φ, θ1, θ2).
    """
    x = finite_vector(x, 3, "state x")
    s2 = math.sin(float(x[2]))
    if abs(s2) < SINGULAR_SIN:
        return "singular"
    return "elbow-up" if s2 < 0 else "elbow-down"


def nearest_lift(x0, x_end) -> np.ndarray:
    """The state with the output of ``x_end`` nearest to ``x0`` in the Euclidean norm.

    θ1 and θ2 of ``x_end`` are shifted by integer multiples of 2π (which leaves k(x) unchanged);
    φ is not (k contains φ itself). The squared norm is a sum over coordinates, so each joint is
    shifted independently: θ_j ← θ_j + 2π round((θ0_j − θ_j) / 2π).

    Parameters
    ----------
    x0 : (3,) array_like
        Reference state, e.g. the initial state of a problem.
    x_end : (3,) array_like
        A state with the wanted output.

    Returns
    -------
    (3,) array
    """
    x0 = finite_vector(x0, 3, "x0")
    lifted = finite_vector(x_end, 3, "x_end").copy()
    for j in (1, 2):
        lifted[j] += _TWO_PI * round((x0[j] - lifted[j]) / _TWO_PI)
    return lifted


def straight_line_bound(x0, y_d, branch: str, params: SRCParameters | None = None) -> float:
    """‖nearest_lift(x0, ik_solutions(y_d)[branch]) − x0‖: a lower bound on the length.

    Any trajectory x(t) on [0, T] from x0 with k(x(T)) = y_d and x(T) in ``branch`` ends at a lift
    x_end + (0, 2πk1, 2πk2) of that branch's IK solution (the branch is defined by the sign of
    sin θ2, which the shift leaves alone). Its length obeys

        ∫_0^T ‖x'‖ dt  ≥  ‖∫_0^T x' dt‖  =  ‖x(T) − x0‖  ≥  ‖nearest_lift(x0, x_end) − x0‖,

    the triangle inequality for integrals, then the choice of the nearest lift. The bound holds
    whatever the dynamics; a control-affine system with drift or too few inputs is usually far
    from achieving it.

    Parameters
    ----------
    x0 : (3,) array_like
        Initial state (φ, θ1, θ2).
    y_d : (3,) array_like
        Target output (φ_d, x_e, y_e).
    branch : str
        ``"elbow-up"`` or ``"elbow-down"``.
    params : SRCParameters, optional

    Raises
    ------
    ValueError
        An unknown branch, or an unreachable target (see :func:`ik_solutions`).
    """
    if branch not in BRANCHES:
        raise ValueError(f"unknown branch {branch!r}; choose one of {', '.join(BRANCHES)}")
    x0 = finite_vector(x0, 3, "x0")
    x_end = nearest_lift(x0, ik_solutions(y_d, params)[branch])
    return float(np.linalg.norm(x_end - x0))
