"""``gljmpa plan``: plan with the inverses of Table I; table, JSON summary, NPZ plans, Figs. 3–6."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import sys
from pathlib import Path

from gljmpa.planner import strict_json
from gljmpa.planner.atomic import write_json

from .arguments import (
    add_output_arguments,
    add_problem_arguments,
    options_from_args,
    problem_from_args,
)
from .constraint_figures import submit_constraint_figures
from .figure_sets import submit_paper_figures
from .figure_workers import FigureWriter
from .outputs import RunManifest, prepare_output_folder
from .report import plan_report, summary, wrote_line


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "plan", help="plan with the inverses of Table I; table, JSON, NPZ, figures")
    add_problem_arguments(p)
    add_output_arguments(p, json_help="print the JSON summary to stdout")
    p.add_argument("--no-figures", action="store_true",
                   help="skip Figs. 3-6 and the constraints_<INVERSE>.png figures")
    p.set_defaults(func=run)
    return p


def warm_up(problem) -> None:
    """Compile (or load) the sweep kernel for ``problem`` now, and what its constraints' check
    compiles (a robot's torque kernel, :mod:`gljmpa.models.rnea_kernel`), so plan timings
    exclude them."""
    from gljmpa.planner.constraints import evaluate_constraints
    from gljmpa.planner.sweep import run_sweep
    from gljmpa.planner.tableau import RK4

    c = problem.constraints
    constrained = c is not None and not c.empty
    sw = run_sweep(problem, None, problem.lambda0, steps=1, tableau=RK4, record=constrained)
    if constrained:
        evaluate_constraints(c, problem, problem.lambda0, sw.xs, None)


def run_plans(args: argparse.Namespace, problem, options, *, show_progress: bool):
    """Plan every requested inverse of ``problem`` (from the ``--end-branch`` starts if given);
    returns the results, each with the IK branch it ends in where the robot has branches."""
    from gljmpa.planner.flow import FlowOptions, plan_flow
    from gljmpa.planner.iteration import plan
    from gljmpa.planner.parallel import plan_many

    from .progress import ErrorProgress

    solve = (functools.partial(plan_flow, flow=FlowOptions(rtol=args.flow_rtol))
             if args.method == "flow" else plan)
    if show_progress:
        print("loading the compiled kernels (the first run on a machine compiles them, "
              "~10 s; later runs load them from the disk cache) ...", file=sys.stderr,
              flush=True)
    warm_up(problem)
    starts = _end_branch_starts(args, problem, options)
    if starts is not None and len(starts) > 1:
        return _searched(args, problem, options, solve, starts, show_progress)
    if starts is not None:
        solve = functools.partial(solve, lambda0=starts[0].lambda0)

    def solve_with_bar(problem, name, options, progress=None):
        bar = ErrorProgress(name, options.tol, enabled=show_progress,
                            position=args.inverse.index(name))
        status = "failed"
        try:
            result = solve(problem, name, options, progress=bar)
            status = result.status.value
        finally:
            bar.close(status)
        return result

    results = plan_many(solve_with_bar, problem, args.inverse, options, workers=args.workers)
    start = starts[0].label if starts is not None else None
    target = _target(args)
    return [with_branch(problem, r, start, target) for r in results]


def _target(args: argparse.Namespace) -> str | None:
    """The branch ``--end-branch`` asks the plan to end in (None: any, or no option)."""
    if getattr(args, "end_branch", None) is None:
        return None
    from gljmpa.models.end_branch import search_target

    return search_target(args.end_branch)


def _end_branch_starts(args: argparse.Namespace, problem, options):
    """The ``--end-branch`` starts, or None without the option."""
    if getattr(args, "end_branch", None) is None:
        return None
    from gljmpa.models.end_branch import WINDINGS, end_branch_starts

    windings = WINDINGS if args.windings is None else args.windings
    return end_branch_starts(problem, args.end_branch, options.objective, windings)


def with_branch(problem, result, start: str | None, target: str | None = None):
    """``result`` with the branch of its end state (where the robot has branches); status
    ``other_branch`` when it converged outside the ``target`` branch."""
    from gljmpa.planner.multistart import in_target

    model = problem.system.model
    branch_of = getattr(model, "branch_of", None) if model is not None else None
    if branch_of is None:
        return result
    branch = branch_of(result.trajectory.x[-1])
    return in_target(dataclasses.replace(result, branch=branch, start=start), branch, target)


def _searched(args, problem, options, solve, starts, show_progress: bool):
    """``--end-branch`` with several starts: per inverse, planned in parallel threads, the best
    counted plan kept (:func:`gljmpa.planner.multistart.plan_best`; for a branch name only
    plans that end in it count)."""
    from gljmpa.planner.multistart import plan_best

    target = _target(args)
    results = []
    for name in args.inverse:
        best, tried = plan_best(solve, problem, name, options, starts, workers=args.workers,
                                branch_of=problem.system.model.branch_of, target=target)
        results.append(dataclasses.replace(best, tried=tuple(tried)))
        if show_progress:
            print(search_lines(name, best, tried, target), file=sys.stderr, flush=True)
    return results


def search_lines(name: str, best, tried, target: str | None) -> str:
    """Per start of one inverse's search, where it aimed and where its plan ended; then which
    plan was kept (the progress of ``--end-branch``)."""
    lines = []
    for t in tried:
        if t.status == "pruned":
            lines.append(f"{name}: start {t.label!r}: pruned (its bound {t.bound:.6g} is not "
                         "below the best)")
            continue
        where = f"ended in {t.branch}" if t.branch is not None else "ended in -"
        stray = (f", not counted for {target}" if target is not None and t.status == "converged"
                 and t.branch != target else "")
        lines.append(f"{name}: start {t.label!r} (aimed at {t.aim or '-'}): {t.status}, "
                     f"{where}, score {t.score:.6g}{stray}")
    planned = sum(t.status != "pruned" for t in tried)
    pruned = (" (the rest pruned by their straight-line bound)" if planned < len(tried) else "")
    where = f" in {target}" if target is not None else ""
    lines.append(f"{name}: {planned} of {len(tried)} end states planned{pruned}; best{where} "
                 f"from {best.start!r}, ends in {best.branch}: {best.status.value}")
    return "\n".join(lines)


def search_table(results) -> str:
    """Per inverse searched over several starts, every start: where it aimed, its status, the
    branch its plan ended in, its score, and whether it counted for the best ('' when no
    result was searched)."""
    from .report import text_table

    rows = [[r.inverse, t.label, t.aim or "-", t.status, t.branch or "-",
             "-" if t.score is None else f"{t.score:.6f}", "yes" if t.counted else "no",
             "kept" if t.label == r.start else ""]
            for r in results for t in (r.tried or ())]
    if not rows:
        return ""
    columns = ["inverse", "start", "aimed at", "status", "ended in", "score", "counted", "note"]
    return "starts of the end-branch search:\n" + text_table(
        columns, rows, right=lambda i, cell: i == 5)


def checked_torques(problem, results: list) -> list:
    """Each result with constraints, its plan's torques checked against the robot's torque
    limits (:func:`gljmpa.validation.planned_torque.with_torque_check`)."""
    if all(r.constraints is None for r in results):
        return results
    from gljmpa.validation.planned_torque import with_torque_check

    return [with_torque_check(problem, r) for r in results]


def write_plan_outputs(out: Path, problem, options, results, manifest: RunManifest, *,
                       figures: FigureWriter | None) -> dict:
    """summary.json and plan_<INVERSE>.npz into ``out``; Figs. 3–6 (and each constrained plan's
    constraints_<INVERSE>.png) queued on ``figures``."""
    from gljmpa.planner.io import save_plan

    data = summary(problem, options, results)
    manifest.add(write_json(out / "summary.json", data))
    for result in results:
        manifest.add(save_plan(out / f"plan_{result.inverse}.npz", problem, result))
    if figures is not None:
        submit_paper_figures(figures, results, problem, out)
        submit_constraint_figures(figures, problem, options, results, out)
    return data


def run(args: argparse.Namespace) -> int:
    # The figure processes start first: their imports overlap the checks and the planning.
    with (contextlib.nullcontext() if args.no_figures else FigureWriter()) as figures:
        problem, options = problem_from_args(args), options_from_args(args)  # bad input first
        out = prepare_output_folder(args.out)
        with RunManifest(out, "plan") as manifest:
            results = run_plans(args, problem, options, show_progress=not args.quiet)
            results = checked_torques(problem, results)
            data = write_plan_outputs(out, problem, options, results, manifest,
                                      figures=figures)
            if figures is not None:
                manifest.add(*figures.finish())
    if args.json:
        strict_json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(plan_report(problem, options, results))
        searched = search_table(results)
        if searched:
            print(searched)
        print(wrote_line(out, manifest.files))
    return 0 if all(r.converged for r in results) else 1
