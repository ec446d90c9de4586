"""``--end-branch``: initial guesses aimed at the inverse-kinematics branch the motion ends in.

For a robot whose IK is known (:meth:`RobotModel.end_states`), each end state x_end (a branch,
and a winding of the joints) gets the straight-line warm start
(:func:`gljmpa.planner.warm_start.straight_line_lambda`) and a lower bound on the objective of any
trajectory from x0 that ends there:

    length   ∫‖x'‖ dt  ≥ ‖x_end − x0‖             (triangle inequality for integrals)
    kinetic  ∫‖x'‖² dt ≥ ‖x_end − x0‖² / T         (Cauchy–Schwarz)
    energy   none (0): ∫‖u‖² dt is not bounded by the state's displacement alone

The choices:

- a branch name: that branch's end states, its nearest lift and the windings up to ``windings``
  turns per joint (one by default; 0: the nearest lift alone);
- ``auto``: the same for every branch;
- ``nearest``: the one end state closest to x0 (the nearest lift of the nearest branch).

Several starts are planned by :func:`gljmpa.planner.multistart.plan_best`, which skips the ends
whose bound already exceeds the best plan found and keeps the best converged plan; for a branch
name only plans that end in that branch count (:func:`search_target`): a start aimed at it
whose plan ends in the other branch is reported so, and when none ends there the result says
so (status ``other_branch``) rather than returning the other branch's plan. The winding
matters as much as the branch: the end configuration is the same, the trajectory is not. On the
SRC, from the nearest lift alone, the descent of the length ends 1.2–1.4× (median) above the
shortest plan of that branch; over the windings it reaches it (docs/conventions.md §13).
"""

from __future__ import annotations

import numpy as np

from gljmpa.planner.multistart import Start
from gljmpa.planner.warm_start import straight_line_lambda

from .names import WINDINGS, check_windings

#: The choices every robot with known IK has besides its branch names.
SEARCHES = ("nearest", "auto")


def _bound(objective: str | None, distance: float, T: float) -> float:
    if objective in (None, "length"):
        return distance
    if objective == "kinetic":
        return distance * distance / T
    return 0.0


def check_end_branch(model, choice: str) -> None:
    """ValueError naming the problem when ``model`` has no IK branches or no ``choice``."""
    name = model.system.name if model is not None else "this system"
    check_branch_choice(tuple(getattr(model, "branches", ()) or ()), choice, name)


def check_branch_choice(branches: tuple[str, ...], choice: str, name: str) -> None:
    """ValueError when a robot called ``name`` with IK ``branches`` has no ``choice``."""
    if not branches:
        raise ValueError(f"--end-branch {choice}: {name} has no known inverse-kinematics "
                         "branches (they are known for the SRC robot)")
    if choice not in (*branches, *SEARCHES):
        raise ValueError(f"--end-branch: {name} has no branch {choice!r}; choose from "
                         f"{', '.join((*branches, *SEARCHES))}")


def search_target(choice: str) -> str | None:
    """The branch the plans of ``choice`` must end in: the branch named, None for the
    searches (``nearest``, ``auto``: any branch)."""
    return None if choice in SEARCHES else choice


def end_branch_starts(problem, choice: str, objective: str | None = None,
                      windings: int = WINDINGS) -> list[Start]:
    """The starts ``choice`` asks for (module docstring), nearest lift first, each with its
    bound for ``objective`` (None: the plain plan, scored by its length) and the branch it
    aims at."""
    model = problem.system.model
    check_end_branch(model, choice)
    windings = check_windings(windings)
    ends = model.end_states(problem, 0 if choice == "nearest" else windings)
    if choice not in SEARCHES:
        ends = [e for e in ends if e.branch == choice]
    elif choice == "nearest":
        ends = [min(ends, key=lambda e: float(np.linalg.norm(e.x_end - problem.x0)))]
    return [Start(label=e.label, lambda0=straight_line_lambda(problem, e.x_end),
                  bound=_bound(objective, float(np.linalg.norm(e.x_end - problem.x0)),
                               problem.T), aim=e.branch)
            for e in ends]
