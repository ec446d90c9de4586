"""What a study's workers compute: one plan per case, one optimizer run per problem.

Both are module-level functions of a picklable payload returning a row (a dict), as the engine
(:mod:`gljmpa.studies.engine`) wants. Deterministic: a row depends on its payload only. Wall
times are not in the rows (they would make two runs' tables differ); the run report has them.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from gljmpa.models.end_branch import end_branch_starts, search_target
from gljmpa.models.src_ik import BRANCHES
from gljmpa.planner import strict_json
from gljmpa.planner.flow import FlowOptions, plan_flow
from gljmpa.planner.iteration import plan
from gljmpa.planner.multistart import plan_best
from gljmpa.planner.optimal import OptimalOptions, optimize
from gljmpa.planner.options import PlanOptions

from .cases import Case, end_branch_search

#: Columns of a plan row from the plan's ``constraints`` figures (planner.constrained.report;
#: empty where the problem has no constraints): what became of them, every margin >= 0 on the
#: fine grid, the smallest joint margin [rad], the largest |θ'|/limit, the smallest distance
#: [m], and the violations (a JSON list of one line per kind). Added after the columns above,
#: so that older journals still resume (studies.study.EARLIER_PLAN_COLUMNS).
CONSTRAINT_COLUMNS = ("constraints_status", "admissible", "joint_margin", "max_rate_ratio",
                      "min_clearance", "max_torque_ratio", "violations")

#: Columns of a plan row (besides the engine's key, status, error).
PLAN_COLUMNS = ("plan_status", "message", "iterations", "sweeps", "length", "energy",
                "error_norm", "branch", "steps", "integration_error", "lambda", "x_T",
                "objective_value", "projected_gradient", "start", *CONSTRAINT_COLUMNS)

#: Columns of an optimizer row, per problem.
OPTIMAL_COLUMNS = (
    "problem_key", "opt_length", "opt_branch", "opt_lambda", "opt_starts", "opt_failed",
    *(f"opt_{b}_{what}".replace("-", "_") for b in BRANCHES
      for what in ("length", "lower_bound", "starts", "distinct_minima")),
)


def _json(array) -> str:
    return strict_json.dumps(np.asarray(array, dtype=float).ravel())  # a non-finite one: null


def _branch(robot, x_T) -> str:
    """The inverse-kinematics branch ``x_T`` lies in, where the robot knows its branches (the
    SRC); "" otherwise."""
    branch_of = getattr(robot, "branch_of", None)
    return branch_of(x_T) if branch_of is not None else ""


def single_threaded_blas(fn):
    """Run ``fn`` with one BLAS thread: OpenBLAS results differ in the last bits with the
    thread count (and Dask's workers run with one), so a row must not depend on where it
    ran. threadpoolctl is the standard way to set this for a loaded BLAS."""

    @functools.wraps(fn)
    def wrapper(payload):
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(payload)

    return wrapper


@single_threaded_blas
def run_plan_case(case: Case) -> dict:
    """Plan one case; a rejected case gives ``plan_status = "rejected"`` without planning.

    Errors the planner reports as exceptions for this input (a λ0 whose sweep is not finite,
    weights inadmissible along the sweep) are results, ``plan_status = "error"``; anything
    else propagates to the engine, which retries the case once and then records it failed.
    """
    if case.rejected is not None:
        return {"plan_status": "rejected", "message": case.rejected}
    problem = case.problem()
    weights = case.weights()
    try:
        if case.method == "flow":
            options = PlanOptions(tol=case.tol, max_steps=case.max_steps,
                                  objective=case.objective)
            solve = functools.partial(plan_flow, flow=FlowOptions())
        else:
            options = PlanOptions(gamma=case.gamma, tol=case.tol, max_iter=case.max_iter,
                                  max_steps=case.max_steps, objective=case.objective)
            solve = plan
        search = end_branch_search(case.guess)
        if search is not None:  # several end states, in turn (one thread per case)
            starts = end_branch_starts(problem, search, case.objective)
            result, _ = plan_best(solve, problem, weights, options, starts, workers=1,
                                  branch_of=problem.system.model.branch_of,
                                  target=search_target(search))
        else:
            result = solve(problem, weights, options, lambda0=case.lambda0(problem))
    except (ValueError, ArithmeticError) as exc:
        return {"plan_status": "error", "message": f"{type(exc).__name__}: {exc}"}
    x_T = result.trajectory.x[-1]
    return {
        "plan_status": result.status.value, "message": result.message,
        "iterations": result.iterations, "sweeps": result.sweeps, "length": result.length,
        "energy": result.energy, "error_norm": result.error_norm,
        "branch": _branch(problem.system.model, x_T), "steps": result.steps,
        "integration_error": result.integration_error,
        "lambda": _json(result.lam), "x_T": _json(x_T),
        "objective_value": result.objective_value,
        "projected_gradient": result.projected_gradient, "start": result.start,
        **constraint_figures(result.constraints),
    }


def constraint_figures(constraints: dict | None) -> dict:
    """The :data:`CONSTRAINT_COLUMNS` of a plan's ``constraints`` entry (None: no columns,
    the empty cells of a problem without constraints)."""
    if constraints is None:
        return {}
    figures = {"constraints_status": constraints["status"],
               "admissible": bool(constraints["admissible"]),
               "violations": strict_json.dumps(list(constraints["violations"]))}
    for name in ("joint_margin", "max_rate_ratio", "min_clearance", "max_torque_ratio"):
        value = constraints.get(name)
        figures[name] = None if value is None or not math.isfinite(value) else float(value)
    return figures


@dataclass(frozen=True)
class OptimalTask:
    """The optimizer's work for one problem: its case (any of the problem's cases), the GLJMPA
    solutions to start from (label → λ, in case order) and the random starts."""

    case: Case
    starts: tuple[tuple[str, tuple[float, ...]], ...]
    random_starts: int
    seed: int
    lifts: int = 1

    @property
    def key(self) -> str:
        """``opt-<digest>`` of everything that decides the row: the problem, the step cap, the
        starts and the optimizer's settings."""
        content = json.dumps({"problem": self.case.problem_key, "max_steps": self.case.max_steps,
                              "starts": [[label, [float(v) for v in lam]]
                                         for label, lam in self.starts],
                              "random_starts": self.random_starts, "seed": self.seed,
                              "lifts": self.lifts}, sort_keys=True)
        return "opt-" + hashlib.sha256(content.encode()).hexdigest()[:16]


@single_threaded_blas
def run_optimal_task(task: OptimalTask) -> dict:
    """The shortest trajectory of one problem, per IK branch, from every start.

    Length only: the least-energy and least-∫‖x'‖² optima (``gljmpa optimal --also``) would
    triple the cost of this stage.
    """
    problem = task.case.problem()
    tools = problem.system.model.branch_tools(problem, task.lifts)
    starts = {label: np.array(lam) for label, lam in task.starts}
    starts.update(tools.lift_starts)
    options = OptimalOptions(max_steps=task.case.max_steps)  # runaway starts fail, bounded
    result = optimize(problem, "length", options, starts=starts,
                      branch_starts=tools.branch_starts, random_starts=task.random_starts,
                      seed=task.seed, branch_of=tools.branch_of,
                      lower_bound=tools.lower_bound)
    row = {"problem_key": task.case.problem_key, "opt_starts": len(result.starts),
           "opt_failed": result.failed}
    best = result.best
    if best is not None:
        row.update(opt_length=best.length, opt_branch=best.branch, opt_lambda=_json(best.lam))
    for b in result.branches:
        stem = f"opt_{b.branch}".replace("-", "_")
        if f"{stem}_length" in OPTIMAL_COLUMNS:
            row.update({f"{stem}_length": b.length, f"{stem}_lower_bound": b.lower_bound,
                        f"{stem}_starts": b.starts, f"{stem}_distinct_minima": b.distinct_minima})
    for b in BRANCHES:  # a branch no start reached still has its bound
        stem = f"opt_{b}".replace("-", "_")
        row.setdefault(f"{stem}_lower_bound", tools.lower_bound(b))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in row.items()}
