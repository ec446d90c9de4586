# The names of this package, loaded on first use (lazy_loader reads this stub;
# type checkers and IDEs see ordinary imports).
from .mjcf_robot import MJCFRobot
from .paper import paper_lambda0, paper_problem
from .robot import BranchTools, RobotModel, model_from_dict, problem_from_dict
from .src_model import SRCModel, src_system
from .src_params import SRCParameters
from .src_robot import FGHN, angular_momentum

__all__ = ["RobotModel", "BranchTools", "model_from_dict", "problem_from_dict", "SRCModel",
           "SRCParameters", "src_system", "FGHN", "angular_momentum", "paper_problem",
           "paper_lambda0", "MJCFRobot"]
