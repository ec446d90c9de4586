# The names of this package, loaded on first use (lazy_loader reads this stub;
# type checkers and IDEs see ordinary imports).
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
