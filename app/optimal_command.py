"""``gljmpa optimal``: the best trajectory an optimiser finds in GLJMPA's control space.

Plans the paper's problem (or the one given by the problem options) with the inverses of
Table I, then minimises the trajectory length (or the control energy, or ∫‖x'‖² dt) subject to
k(x(T)) = y_d from the problem's λ0, every GLJMPA solution, a straight-line warm start per
inverse-kinematics branch and seeded random starts (:func:`gljmpa.planner.optimal.optimize`). Prints
per branch the best length, the straight-line lower bound, the starts that ended there and the
distinct local minima, beside the GLJMPA lengths; then per start the branch it aimed at and the
branch it ended in (a branch's best counts only the starts that ended in it; a start aimed at a
branch that ends in another is named, and a branch no start ended in is said so). ``--json``
prints the same as JSON (every start with its ``aim`` and ``branch``) and ``--out DIR`` writes
it to ``DIR/optimal.json``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gljmpa.planner import strict_json
from gljmpa.planner.atomic import write_json
from gljmpa.planner.names import OBJECTIVES, OPTIMIZERS

from .arguments import add_problem_arguments, options_from_args, problem_from_args
from .outputs import prepare_output_folder
from .plan_command import run_plans, warm_up
from .report import method_line, problem_line, text_table

if TYPE_CHECKING:
    import numpy as np

    from gljmpa.planner.optimal import OptimalResult
    from gljmpa.planner.problem import PlanningProblem


def _count(value: str) -> int:
    try:
        number = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
    if number < 0:
        raise argparse.ArgumentTypeError(f"{value!r} must be >= 0")
    return number


def _smoothing(value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not (math.isfinite(number) and number >= 0):
        raise argparse.ArgumentTypeError(f"smoothing must be a finite number >= 0, got {value}")
    return number


def _objectives(value: str) -> list[str]:
    names = [v.strip().lower() for v in value.split(",") if v.strip()]
    unknown = [v for v in names if v not in OBJECTIVES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown objective {', '.join(unknown) or value!r}; "
                                         f"choose from {', '.join(OBJECTIVES)}")
    return names


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gljmpa optimal`` on an ``add_subparsers()`` object; returns its parser."""
    p = subparsers.add_parser(
        "optimal", help="the shortest (or least-energy) trajectory an optimiser finds in the "
                        "same control space, per IK branch, beside the GLJMPA lengths")
    add_problem_arguments(p, descent=False)
    g = p.add_argument_group("optimisation")
    g.add_argument("--objective", choices=OBJECTIVES, default="length",
                   help="what to minimise subject to k(x(T)) = y_d: the length ∫‖x'‖dt "
                        "(smoothed), the energy ∫‖u‖²dt or ∫‖x'‖²dt (default: length)")
    g.add_argument("--optimizer", choices=OPTIMIZERS, default="SLSQP",
                   help="scipy.optimize.minimize method (default: SLSQP)")
    g.add_argument("--random-starts", type=_count, default=4,
                   help="seeded random starts besides λ0, the plans and the branch warm "
                        "starts (default: 4)")
    g.add_argument("--seed", type=_count, default=0, help="seed of the random starts (0)")
    g.add_argument("--lifts", type=_count, default=1,
                   help="SRC: straight-line warm starts to the IK solutions wound by up to "
                        "this many turns of each joint, besides the nearest (default: 1)")
    g.add_argument("--smoothing", type=_smoothing, default=None,
                   help="ε of the smoothed length √(‖x'‖²+ε²) (default: 1e-4 × the mean "
                        "speed at λ0)")
    g.add_argument("--also", type=_objectives, default=[],
                   help="other objectives to minimise from the same starts, e.g. "
                        "energy,kinetic; their best per branch is reported too")
    g.add_argument("--no-plans", action="store_true",
                   help="do not run GLJMPA first (no plan starts, no comparison)")
    p.add_argument("--out", default=None, help="write DIR/optimal.json (default: nothing)")
    p.add_argument("--json", action="store_true", help="print the JSON result to stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)
    return p


def _checked_constraints(problem, result, plan_options) -> dict | None:
    """The optimizer imposes the problem's constraints at its sweep's samples; each branch's
    best is shown on the planner's fine grid (None without constraints), so that a comparison
    with GLJMPA's admissible plans says what it compares."""
    if problem.constraints is None or problem.constraints.empty:
        return None
    from gljmpa.planner.constrained import fine_check

    out = {"imposed": True, "branches": {}}
    for optimum in result.branches:
        values = fine_check(problem, optimum.lam, plan_options)
        out["branches"][optimum.branch] = {**values.summary(), "admissible": values.admissible(),
                                           "violations": values.violations()}
    return out


def _constraint_lines(checked: dict | None) -> list[str]:
    if checked is None:
        return []
    lines = ["the optimizer imposes the constraints (joint ranges, rates, clearance) at its "
             "sweep's samples; its best plans on the fine grid:"]
    for branch, c in checked["branches"].items():
        figures = ", ".join(f"{k} {v:.4g}" for k, v in c.items()
                            if k in ("joint_margin", "max_rate_ratio", "min_clearance",
                                     "max_torque_ratio")
                            and v is not None)
        lines.append(f"  {branch}: " + ("all met" if c["admissible"] else
                                        "; ".join(c["violations"])) + f" ({figures})")
    return lines


def optimal_report(problem: PlanningProblem, result: OptimalResult, plans, branch_of) -> dict:
    """The JSON of ``gljmpa optimal``: ``{"branches": [...], "gljmpa": [...], ...}``."""
    data = result.to_dict()
    data["problem"] = problem.to_dict()
    data["gljmpa"] = [
        {"inverse": r.inverse, "status": r.status.value, "length": r.length,
         "energy": r.energy, "method": r.method, "gamma": r.gamma,
         "branch": _plan_branch(r, branch_of), "x_T": r.trajectory.x[-1].tolist()}
        for r in plans]
    return data


def _plan_branch(result, branch_of) -> str:
    return "all" if branch_of is None else str(branch_of(result.trajectory.x[-1]))


def optimal_table(problem: PlanningProblem, result: OptimalResult, plans, branch_of) -> str:
    """The readable report: per branch the optimum; then the GLJMPA lengths."""
    eps = f" (ε = {result.smoothing:.3g})" if result.objective == "length" else ""
    lines = [problem_line(problem),
             f"minimise {result.objective}{eps} subject to k(x(T)) = y_d, {result.optimizer}, "
             f"{len(result.starts)} starts ({result.failed} failed), {result.sweeps} sweeps, "
             f"{result.wall_time:.1f} s"]
    columns = ["branch", "best length", "lower bound", "starts", "distinct minima"]
    if result.objective != "length":  # the length of the best minimum of the objective
        columns[1:2] = [f"best {result.objective}", "its length"]
    also = [o.objective for o in result.branches[0].also] if result.branches else []
    columns += [f"min {obj}" for obj in also] + ["best start", "x(T)"]
    rows = []
    for b in result.branches:
        row = [b.branch, f"{b.length:.6f}", f"{b.lower_bound:.6f}", str(b.starts),
               str(b.distinct_minima)]
        if result.objective != "length":
            row.insert(1, f"{b.value:.6f}")
        found = {o.objective: o for o in b.also}
        row += [f"{found[obj].value:.6f}" if obj in found else "-" for obj in also]
        rows.append(row + [b.best_start, _state(b.x_T)])
    lines += ["", _aligned_table(columns, rows) if rows else "no start converged"]
    if result.unreached:
        lines.append(f"no converged start ended in: {', '.join(result.unreached)} (aimed at "
                     "by some start; no best is reported for it)")
    strays = result.strays
    if strays:
        lines.append(f"{len(strays)} converged start(s) ended outside the branch they aimed "
                     "at, counted where they ended: "
                     + ", ".join(f"{o.label!r} ({o.aim} -> {o.branch})" for o in strays))
    lines += ["", "per start (the branch it aimed at, the branch it ended in):",
              _start_table(result)]
    if plans:
        lines += ["", f"GLJMPA, {method_line(plans, plans[0].gamma)}, for comparison:",
                  _aligned_table(["inverse", "status", "length", "branch", "x(T)"],
                         [[r.inverse, r.status.value, f"{r.length:.6f}",
                           _plan_branch(r, branch_of), _state(r.trajectory.x[-1])]
                          for r in plans])]
    return "\n".join(lines)


def _start_table(result: OptimalResult) -> str:
    """Every start of the objective: aimed at, status, ended in, its value."""
    rows = [[o.label, o.aim or "-", o.status.value, o.branch or "-",
             "-" if o.value is None else f"{o.value:.6f}",
             "(strayed)" if o.strayed else ""] for o in result.starts]
    return _aligned_table(["start", "aimed at", "status", "ended in", result.objective, "note"],
                          rows)


def _aligned_table(columns: list[str], rows: list[list[str]]) -> str:
    """Numeric cells right-aligned, the first column and text left-aligned."""
    return text_table(columns, rows, right=lambda i, cell: i > 0 and _numeric(cell))


def _numeric(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _state(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{0.0 if abs(v) < 5e-4 else v:.3f}" for v in x) + ")"


def run(args: argparse.Namespace) -> int:
    """Run ``gljmpa optimal``; 0 when some start converged, 1 otherwise."""
    from gljmpa.planner.optimal import OptimalOptions, optimize

    from .progress import FractionProgress

    show = not args.quiet
    problem, plan_options = problem_from_args(args), options_from_args(args)
    options = OptimalOptions(optimizer=args.optimizer, smoothing=args.smoothing,
                             integrator=args.integrator, steps=args.steps)
    if args.out is not None:
        prepare_output_folder(args.out)
    if args.no_plans:
        plans = []
        warm_up(problem)
    else:
        plans = run_plans(args, problem, plan_options, show_progress=show)
    tools = problem.system.model.branch_tools(problem, args.lifts)
    branch_of = tools.branch_of if tools else None
    starts = {r.inverse: r.lam for r in plans if r.converged}
    starts.update(tools.lift_starts if tools else {})
    bar = FractionProgress(f"optimal ({args.objective})", enabled=show)
    status = "failed"
    try:
        result = optimize(problem, args.objective, options, starts=starts,
                          branch_starts=tools.branch_starts if tools else None,
                          random_starts=args.random_starts, seed=args.seed,
                          branch_of=branch_of, aims=tools.aims if tools else None,
                          lower_bound=tools.lower_bound if tools else None,
                          also=args.also, progress=lambda done, total, _: bar(done / total))
        status = f"{len(result.starts) - result.failed}/{len(result.starts)} converged"
    finally:
        bar.close(status)
    data = optimal_report(problem, result, plans, branch_of)
    checked = _checked_constraints(problem, result, plan_options)
    if checked is not None:
        data["constraints"] = checked
    if args.out is not None:
        write_json(Path(args.out) / "optimal.json", data)
    if args.json:
        strict_json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(optimal_table(problem, result, plans, branch_of))
        for line in _constraint_lines(checked):
            print(line)
        if args.out is not None:
            print(f"wrote {Path(args.out) / 'optimal.json'}")
    return 0 if result.branches else 1
