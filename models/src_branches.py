"""The inverse-kinematics branches of an SRC problem, as the optimizer and the studies want them.

:func:`gljmpa.planner.optimal.optimize` is generic; for the SRC robot it is told how to name the
branch a trajectory ends in (elbow-up / elbow-down, :mod:`gljmpa.models.src_ik`), a lower bound
on the length in each branch, and warm starts aimed at each branch.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from gljmpa.planner.warm_start import straight_line_lambda

from .robot import BranchTools, EndState
from .src_ik import BRANCHES, branch_of, ik_solutions, nearest_lift, straight_line_bound
from .src_params import SRCParameters


def src_branch_tools(problem, params: SRCParameters, lifts: int = 1) -> BranchTools:
    """Branch tools for an SRC ``problem`` of a robot with parameters ``params``.

    Branches are the elbow-up / elbow-down solutions of :mod:`gljmpa.models.src_ik`. The lower bound
    of a branch is the straight-line distance from x0 to the nearest lift of its IK solution
    (``straight_line_bound``). Each branch gets a warm start following that straight line
    (:func:`gljmpa.planner.warm_start.straight_line_lambda`), and one per other lift
    x_end + (0, 2πk1, 2πk2), |k1|, |k2| ≤ ``lifts``: the joints' windings give different local
    minima in the same branch (on the paper's problem the shortest elbow-down trajectory ends
    with θ2 one turn beyond the nearest lift).
    """
    x0, y_d = problem.x0, problem.y_d
    branch_starts, lift_starts, aims = {}, {}, {}
    for end in src_end_states(problem, params, lifts):
        start = straight_line_lambda(problem, end.x_end)
        if any(end.winding):
            lift_starts[f"line {end.label}"] = start
            aims[f"line {end.label}"] = end.branch
        else:
            branch_starts[end.branch] = start

    def lower_bound(branch: str) -> float:
        # a "singular" end (sin θ2 = 0) is a limit of both branches: the smaller bound holds
        names = [branch] if branch in BRANCHES else list(BRANCHES)
        return min(straight_line_bound(x0, y_d, b, params) for b in names)

    return BranchTools(branch_of=branch_of, lower_bound=lower_bound,
                       branch_starts=branch_starts, lift_starts=lift_starts, aims=aims)


def src_end_states(problem, params: SRCParameters, lifts: int = 1) -> list[EndState]:
    """Per branch, the nearest lift of its IK solution to x0, then the lifts
    x_end + (0, 2πk1, 2πk2) with |k1|, |k2| ≤ ``lifts``, (k1, k2) ≠ (0, 0)."""
    ends = []
    for branch, x_end in ik_solutions(problem.y_d, params).items():
        nearest = nearest_lift(problem.x0, x_end)
        for k1, k2 in sorted(itertools.product(range(-lifts, lifts + 1), repeat=2),
                             key=lambda k: (k != (0, 0), k)):
            shift = 2.0 * math.pi * np.array([0.0, k1, k2])
            ends.append(EndState(branch=branch, winding=(k1, k2), x_end=nearest + shift))
    return ends
