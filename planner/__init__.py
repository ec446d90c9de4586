"""GLJMPA: the General Lagrangian Jacobian Motion Planning Algorithm (Tchoń & Ratajczak).

The core of gljmpa, for any control-affine system x' = f(x) + g(x) u, y = k(x): pure numerics
(numpy, scipy, numba), no plotting, physics engine or cluster. A system and a planning problem
are plain descriptions; :func:`plan` (the iteration (13)) and :func:`plan_flow` (the limit of
the flow (12)) solve them and return a :class:`PlanResult`; :mod:`gljmpa.planner.optimal` finds
the shortest trajectory in the same control space.

Notation (shapes; the paper's symbols ↔ names in code)::

    n, m, r    dimensions of the state x, the control u, the output y
    nb         basis functions per input (p + 1);  s = m · nb coefficients
    λ : (s,)   input-major: λ[i·nb + k] multiplies basis function k in control u_i
    P(t)       blockdiag(P_b(t), …) : (m, s), u = P(t) λ, eq. (11)
    Z : (n, s) sensitivity ∂x/∂λ;  W : (s, s) the weight matrix W_λ;  J = C(T) Z(T) : (r, s)
    e : (r,)   e = k(x(T)) − y_d;  Q : (n, n), S : (n, m), R : (m, m) the weights of (8)
    sampled trajectories are time-major: x : (N, n), u : (N, m), y : (N, r)
"""

from .basis import FourierBasis
from .flow import FlowOptions, plan_flow
from .glji import GLJIStep, SingularStepError, glji_step
from .iteration import plan
from .options import PlanOptions
from .problem import PlanningProblem
from .result import FlowInfo, History, PlanResult, Status, Trajectory
from .sweep import SweepResult, run_sweep
from .system import ControlAffineSystem
from .weights import (
    TABLE_I,
    LagrangianWeights,
    ab_weights,
    check_admissible,
    constant_weights,
    function_weights,
    named_weights,
)

__all__ = [
    "ControlAffineSystem", "FourierBasis", "PlanningProblem", "PlanOptions", "plan",
    "plan_flow", "FlowOptions", "FlowInfo",
    "PlanResult", "Status", "History", "Trajectory", "LagrangianWeights", "TABLE_I",
    "named_weights", "constant_weights", "function_weights", "ab_weights", "check_admissible",
    "glji_step", "GLJIStep", "SingularStepError", "run_sweep", "SweepResult",
]
