"""The ``gljmpa`` command line. With no arguments it runs the paper's experiment and replays it
in MuJoCo (``gljmpa simulate``)."""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from pathlib import Path

from .io import save_plan, write_json
from .options import PlanOptions
from .report import results_table, summary
from .tableau import TABLEAUS
from .weights import TABLE_I


def _inverses(value: str) -> list[str]:
    if value.lower() == "all":
        return list(TABLE_I)
    names = [v.strip().upper() for v in value.split(",") if v.strip()]
    unknown = [v for v in names if v not in TABLE_I]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown inverse {', '.join(unknown) or value!r}; choose from {', '.join(TABLE_I)} "
            "or 'all'")
    return names


def _finite(value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{value!r} is not a finite number")
    return number


def add_problem_arguments(parser: argparse.ArgumentParser) -> None:
    """Options that define the planning problem and the iteration (shared by subcommands)."""
    from models import paper

    g = parser.add_argument_group("problem (defaults: the paper's experiment, Sec. V)")
    g.add_argument("--target", nargs=3, type=_finite, metavar=("PHI", "XE", "YE"),
                   default=list(paper.Y_D), help="desired output y_d (default: 0 0.6 0)")
    g.add_argument("--x0", nargs=3, type=_finite, metavar=("PHI", "TH1", "TH2"),
                   default=list(paper.X0), help="initial state (default: 0 0 pi/8)")
    g.add_argument("--a3", type=_finite, default=paper.A3,
                   help="angular momentum a3 [kg m^2/s] (default: 0.02)")
    g.add_argument("--horizon", type=_finite, default=paper.T, help="horizon T [s] (default 20)")
    g.add_argument("--harmonics", type=int, default=paper.HARMONICS,
                   help="Fourier harmonics per control (default: 2)")
    g.add_argument("--orthonormal", action="store_true",
                   help="use the orthonormal Fourier basis (λ0 mapped to the same u0)")
    a = parser.add_argument_group("iteration (13)")
    a.add_argument("--inverse", type=_inverses, default=list(TABLE_I),
                   help="a Table I name, a comma-separated list, or 'all' (default: all)")
    a.add_argument("--gamma", type=_finite, default=paper.GAMMA, help="γ (default: 0.02)")
    a.add_argument("--tol", type=_finite, default=1e-6, help="stop at ‖e‖ <= tol (1e-6)")
    a.add_argument("--max-iter", type=int, default=PlanOptions.max_iter,
                   help="iteration cap (default: %(default)s)")
    a.add_argument("--method", choices=("euler", "flow"), default="euler",
                   help="euler: the paper's iteration (13) with γ; flow: the limit of the "
                        "continuation flow (12), independent of γ (default: euler)")
    a.add_argument("--flow-rtol", type=_finite, default=1e-8,
                   help="tolerance of the flow's adaptive path integration (1e-8)")
    a.add_argument("--integrator", choices=sorted(TABLEAUS), default=PlanOptions.method,
                   help="fixed-step scheme of the sweep (default: dop853)")
    a.add_argument("--steps", type=int, default=None,
                   help="sweep steps N (default: chosen for 1e-10 accuracy)")
    a.add_argument("--workers", type=int, default=None,
                   help="inverses planned in parallel threads (default: one per core)")


def problem_from_args(args: argparse.Namespace):
    from models import paper_problem

    return paper_problem(a3=args.a3, T=args.horizon, x0=args.x0, y_d=args.target,
                         harmonics=args.harmonics, orthonormal=args.orthonormal)


def options_from_args(args: argparse.Namespace) -> PlanOptions:
    return PlanOptions(gamma=args.gamma, tol=args.tol, max_iter=args.max_iter,
                       method=args.integrator, steps=args.steps)


def warm_up(problem) -> None:
    """Compile the sweep kernel for ``problem`` now, so plan timings exclude compilation."""
    from .sweep import run_sweep
    from .tableau import RK4
    from .weights import named_weights

    run_sweep(problem, named_weights("JP", problem.system.n, problem.system.m),
              problem.lambda0, steps=1, tableau=RK4)


def run_plans(args: argparse.Namespace, *, show_progress: bool):
    """Plan every requested inverse; returns (problem, options, results)."""
    from .flow import FlowOptions, plan_flow
    from .iteration import plan
    from .parallel import plan_many
    from .progress import ErrorProgress

    problem = problem_from_args(args)
    options = options_from_args(args)
    solve = (functools.partial(plan_flow, flow=FlowOptions(rtol=args.flow_rtol))
             if args.method == "flow" else plan)
    if show_progress:
        print("loading the compiled kernels (the first run on a machine compiles them, "
              "~10 s; later runs load them from the disk cache) ...", file=sys.stderr,
              flush=True)
    warm_up(problem)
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
    return problem, options, results


def write_plan_outputs(out: Path, problem, options, results, *, figures: bool) -> dict:
    """summary.json, plan_<INVERSE>.npz and (optionally) Figs. 3–6 into ``out``."""
    from .figures import write_figures

    data = summary(problem, options, results)
    write_json(out / "summary.json", data)
    for result in results:
        save_plan(out / f"plan_{result.inverse}.npz", problem, result)
    if figures:
        write_figures(results, problem, out)
    return data


def cmd_plan(args: argparse.Namespace) -> int:
    out = Path(args.out)
    problem, options, results = run_plans(args, show_progress=not args.quiet)
    data = write_plan_outputs(out, problem, options, results, figures=not args.no_figures)
    if args.json:
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print_plan_report(problem, options, results)
        print(f"wrote {out}/summary.json, plan_*.npz" +
              ("" if args.no_figures else ", fig3..fig6 *.png"))
    return 0 if all(r.converged for r in results) else 1


def print_plan_report(problem, options, results) -> None:
    """The problem in one line, then the results table."""
    a3 = problem.system.metadata.get("a3")
    method = ("the flow's limit (12)" if results and results[0].method == "flow"
              else f"iteration (13), γ = {options.gamma:g}")
    print(f"{problem.name}: y_d = {problem.y_d.tolist()}, T = {problem.T:g} s, "
          + (f"a3 = {a3:g}, " if a3 is not None else "") + method)
    print(results_table(results))


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import bench, format_bench

    result = bench(problem_from_args(args), options_from_args(args), repeats=args.repeats,
                   workers=args.workers)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_bench(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gljmpa",
        description="GLJMPA motion planning (Tchoń & Ratajczak) for the SRC space robot. "
                    "With no command, runs the paper's experiment and replays it in MuJoCo "
                    "(`gljmpa simulate`).")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("plan", help="plan with the inverses of Table I; table, JSON, NPZ, figures")
    add_problem_arguments(p)
    p.add_argument("--out", default="out", help="output folder (default: out/)")
    p.add_argument("--json", action="store_true", help="print the JSON summary to stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--no-figures", action="store_true", help="skip Figs. 3-6")
    p.set_defaults(func=cmd_plan)
    from validation.commands import (
        add_render_arguments,
        add_simulate_arguments,
        cmd_render,
        cmd_simulate,
    )

    v = sub.add_parser("simulate", help="plan (or --plan FILE), then replay every plan in "
                                        "MuJoCo; validation table, figures, replay NPZ")
    add_problem_arguments(v)
    add_simulate_arguments(v)
    v.add_argument("--out", default="out", help="output folder (default: out/)")
    v.add_argument("--json", action="store_true", help="print the validation JSON to stdout")
    v.add_argument("--quiet", action="store_true", help="no progress bars")
    v.set_defaults(func=cmd_simulate)
    r = sub.add_parser("render", help="plan and replay (or --replay FILE), then render MP4 "
                                      "videos, GIF previews and a side-by-side grid")
    add_problem_arguments(r)
    add_simulate_arguments(r)
    add_render_arguments(r)
    r.add_argument("--out", default="out", help="output folder (default: out/)")
    r.add_argument("--quiet", action="store_true", help="no progress bars")
    r.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    r.set_defaults(func=cmd_render)
    b = sub.add_parser("bench", help="time per sweep and of the six-inverse experiment")
    add_problem_arguments(b)
    b.add_argument("--repeats", type=int, default=5, help="timed repeats (default: 5)")
    b.add_argument("--json", action="store_true", help="print the figures as JSON")
    b.set_defaults(func=cmd_bench)
    from studies.cli import add_parser as add_study_parser

    from .optimal_cli import add_parser as add_optimal_parser

    add_optimal_parser(sub)
    add_study_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        argv = ["simulate"]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, TypeError, RuntimeError) as exc:
        print(f"gljmpa: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
