"""``gljmpa simulate``: plan (or load plans), replay each in MuJoCo, report and plot."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gljmpa.planner.io import write_json

from .arguments import add_output_arguments, add_problem_arguments, finite
from .report import plan_report, validation_table


def add_parser(subparsers) -> argparse.ArgumentParser:
    v = subparsers.add_parser("simulate", help="plan (or --plan FILE), then replay every plan "
                                               "in MuJoCo; validation table, figures, replay NPZ")
    add_problem_arguments(v)
    add_simulate_arguments(v)
    add_output_arguments(v, json_help="print the validation JSON to stdout")
    v.set_defaults(func=run)
    return v


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    from gljmpa.models.robot import INTEGRATORS

    g = parser.add_argument_group("MuJoCo replay")
    g.add_argument("--plan", nargs="+", metavar="FILE",
                   help="replay plan files written by `gljmpa plan` instead of planning")
    g.add_argument("--timestep", type=finite, default=0.001, help="MuJoCo time step [s] (1e-3)")
    g.add_argument("--mj-integrator", choices=INTEGRATORS, default="RK4",
                   help="MuJoCo integrator (default: RK4)")
    g.add_argument("--a1", type=finite, default=0.0, help="linear momentum x [kg m/s] (0)")
    g.add_argument("--a2", type=finite, default=0.0, help="linear momentum y [kg m/s] (0)")
    g.add_argument("--kp", type=finite, default=100.0, help="joint tracking P gain (100)")
    g.add_argument("--kd", type=finite, default=20.0, help="joint tracking D gain (20)")


def replay_options_from_args(args: argparse.Namespace):
    from gljmpa.validation.replay import ReplayOptions

    return ReplayOptions(timestep=args.timestep, integrator=args.mj_integrator, a1=args.a1,
                         a2=args.a2, kp=args.kp, kd=args.kd)


def plans_to_replay(args: argparse.Namespace, *, show_progress: bool):
    """[(problem, λ, inverse)] from --plan files, or by planning (writing the plan outputs)."""
    if args.plan:
        from gljmpa.validation.plan_file import load_plan_file

        return [load_plan_file(path) for path in args.plan]
    from .plan_command import run_plans, write_plan_outputs

    problem, options, results = run_plans(args, show_progress=show_progress)
    write_plan_outputs(Path(args.out), problem, options, results, figures=True)
    if not args.json:
        print(plan_report(problem, options, results))
        print()
    for r in results:
        if not r.converged:
            print(f"gljmpa: {r.inverse} did not converge ({r.message}); replaying its last "
                  "iterate", file=sys.stderr)
    return [(problem, r.lam, r.inverse) for r in results]


def replay_all(plans, options, out: Path, *, show: bool) -> list:
    """Replay every (problem, λ, inverse) in MuJoCo, saving replay_<inverse>.npz in ``out``."""
    from gljmpa.validation.replay import replay
    from gljmpa.validation.replay_file import save_replay

    from .progress import FractionProgress

    replays = []
    for problem, lam, inverse in plans:
        bar = FractionProgress(f"MuJoCo {inverse}", enabled=show)
        try:
            rp = replay(problem, lam, options, inverse=inverse, progress=bar)
        finally:
            bar.close()
        save_replay(out / f"replay_{inverse}.npz", rp, problem)
        replays.append(rp)
    return replays


def run(args: argparse.Namespace) -> int:
    from .validation_figures import write_validation_figures

    out = Path(args.out)
    show = not args.quiet
    options = replay_options_from_args(args)  # bad options fail before any planning
    plans = plans_to_replay(args, show_progress=show)
    replays = replay_all(plans, options, out, show=show)
    metrics = [rp.metrics() for rp in replays]
    data = {"problem": plans[0][0].to_dict(), "replay": {
        "timestep": options.timestep, "integrator": options.integrator, "a1": options.a1,
        "a2": options.a2, "kp": options.kp, "kd": options.kd}, "results": metrics}
    write_json(out / "validation.json", data)
    write_validation_figures(replays, out, target=plans[0][0].y_d[1:])
    if args.json:
        json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(f"MuJoCo replay: {options.integrator}, time step {options.timestep:g} s, "
              f"a3 = {replays[0].a3:g}, (a1, a2) = ({options.a1:g}, {options.a2:g})")
        print(validation_table(metrics))
        print(f"wrote {out}/validation.json, replay_*.npz, mujoco_*.png")
    return 0
