"""Robots as data: the SRC free-floating space robot (parameters, reduced model (17), MJCF,
inverse kinematics) as a :class:`RobotModel`, and the paper's problem (Sec. V)."""

from .paper import paper_lambda0, paper_problem
from .robot import BranchTools, RobotModel, model_from_dict, problem_from_dict
from .src_model import SRCModel, src_system
from .src_params import SRCParameters
from .src_robot import FGHN, angular_momentum

__all__ = ["RobotModel", "BranchTools", "model_from_dict", "problem_from_dict", "SRCModel",
           "SRCParameters", "src_system", "FGHN", "angular_momentum", "paper_problem",
           "paper_lambda0"]
