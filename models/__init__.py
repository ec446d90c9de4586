"""The SRC free-floating space robot: parameters, reduced model (17), the paper's problem."""

from .paper import paper_lambda0, paper_problem
from .src_params import SRCParameters
from .src_robot import FGHN, angular_momentum, src_system

__all__ = ["SRCParameters", "src_system", "FGHN", "angular_momentum", "paper_problem",
           "paper_lambda0"]
