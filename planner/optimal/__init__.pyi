# The names of this package, loaded on first use (lazy_loader reads this stub;
# type checkers and IDEs see ordinary imports).
from .objective import NonFiniteSweepError, ObjectiveFunctions, ObjectivePoint, gram_matrix
from .options import OBJECTIVES, OPTIMIZERS, OptimalOptions
from .result import (
    BranchOptimum,
    BranchStatus,
    ObjectiveOptimum,
    OptimalResult,
    StartOutcome,
    StartStatus,
)
from .solve import optimize

__all__ = [
    "optimize", "OptimalOptions", "OptimalResult", "BranchOptimum", "BranchStatus",
    "ObjectiveOptimum", "StartOutcome", "StartStatus", "OBJECTIVES", "OPTIMIZERS",
    "ObjectiveFunctions", "ObjectivePoint", "NonFiniteSweepError", "gram_matrix",
]
