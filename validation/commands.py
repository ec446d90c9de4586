"""`gljmpa simulate`: plan (or load plans), replay each in MuJoCo, report and plot."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.io import write_json

_COLUMNS = ("inverse", "phi err T", "max |dphi|", "ee err T", "max |dee|", "joint err",
            "|L - a3|", "|p - a|", "wall [s]")


def validation_table(metrics: list[dict]) -> str:
    rows = [(m["inverse"], *(f"{m[k]:.2e}" for k in (
        "phi_error", "max_phi_deviation", "ee_error", "max_ee_deviation",
        "joint_tracking_error", "angular_momentum_drift", "linear_momentum_drift")),
        f"{m['wall_time']:.2f}") for m in metrics]
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(_COLUMNS)]
    fmt = lambda cells: "  ".join(  # noqa: E731
        c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths,
                                                                            strict=True)))
    return "\n".join([fmt(_COLUMNS), "  ".join("-" * w for w in widths), *map(fmt, rows)])


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    from models.src_mjcf import INTEGRATORS

    g = parser.add_argument_group("MuJoCo replay")
    g.add_argument("--plan", nargs="+", metavar="FILE",
                   help="replay plan files written by `gljmpa plan` instead of planning")
    g.add_argument("--timestep", type=float, default=0.001, help="MuJoCo time step [s] (1e-3)")
    g.add_argument("--mj-integrator", choices=INTEGRATORS, default="RK4",
                   help="MuJoCo integrator (default: RK4)")
    g.add_argument("--a1", type=float, default=0.0, help="linear momentum x [kg m/s] (0)")
    g.add_argument("--a2", type=float, default=0.0, help="linear momentum y [kg m/s] (0)")
    g.add_argument("--kp", type=float, default=100.0, help="joint tracking P gain (100)")
    g.add_argument("--kd", type=float, default=20.0, help="joint tracking D gain (20)")


def replay_options_from_args(args: argparse.Namespace):
    from .replay import ReplayOptions

    return ReplayOptions(timestep=args.timestep, integrator=args.mj_integrator, a1=args.a1,
                         a2=args.a2, kp=args.kp, kd=args.kd)


def plans_to_replay(args: argparse.Namespace, *, show_progress: bool):
    """[(problem, λ, inverse)] from --plan files, or by planning (writing the plan outputs)."""
    if args.plan:
        from .plan_file import load_src_plan

        return [load_src_plan(path) for path in args.plan]
    from planner.cli import print_plan_report, run_plans, write_plan_outputs

    problem, options, results = run_plans(args, show_progress=show_progress)
    write_plan_outputs(Path(args.out), problem, options, results, figures=True)
    if not args.json:
        print_plan_report(problem, options, results)
        print()
    failed = [r for r in results if not r.converged]
    for r in failed:
        print(f"gljmpa: {r.inverse} did not converge ({r.message}); replaying its last iterate",
              file=sys.stderr)
    return [(problem, r.lam, r.inverse) for r in results]


def replay_all(plans, options, out: Path, *, show: bool) -> list:
    """Replay every (problem, λ, inverse) in MuJoCo, saving replay_<inverse>.npz in ``out``."""
    from planner.progress import FractionProgress

    from .replay import replay
    from .replay_file import save_replay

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


def cmd_simulate(args: argparse.Namespace) -> int:

    from .figures import write_validation_figures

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


def add_render_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("video")
    g.add_argument("--replay", nargs="+", metavar="FILE",
                   help="render replay files written by `gljmpa simulate` (no planning)")
    g.add_argument("--fps", type=float, default=30.0, help="frames per second (default: 30)")
    g.add_argument("--size", default="1280x720", help="frame size WxH (default: 1280x720)")
    g.add_argument("--speed", type=float, default=2.0,
                   help="time-lapse factor, simulated s per video s (default: 2; the motion "
                        "takes 20 s)")
    g.add_argument("--no-grid", action="store_true",
                   help="skip the side-by-side video of all inverses")


def _model_for(problem_d: dict):
    from models.src_mjcf import load_model
    from models.src_params import SRCParameters

    meta = problem_d.get("metadata", {})
    if meta.get("model") != "src":
        raise ValueError("only SRC robot replays can be rendered")
    return load_model(SRCParameters(**meta["parameters"]),
                      target=(float(problem_d["y_d"][1]), float(problem_d["y_d"][2])))


def cmd_render(args: argparse.Namespace) -> int:
    import time

    from .gl import select_backend
    from .video_options import RenderOptions, check_writable, parse_size

    width, height = parse_size(args.size)
    options = RenderOptions(width=width, height=height, fps=args.fps, speed=args.speed)
    out = check_writable(args.out)
    select_backend()  # before MuJoCo is imported
    from planner.progress import FractionProgress

    from .render import render_grid, render_replay
    from .replay_file import load_replay

    show = not args.quiet
    if args.replay:
        loaded = [load_replay(path) for path in args.replay]
        wanted = set(args.inverse)
        pairs = [(rp, prob) for rp, prob in loaded if rp.inverse in wanted] or loaded
    else:
        plans = plans_to_replay(args, show_progress=show)
        replays = replay_all(plans, replay_options_from_args(args), out, show=show)
        pairs = [(rp, problem.to_dict()) for rp, (problem, _, _) in zip(replays, plans,
                                                                           strict=True)]
    started = time.perf_counter()
    video_seconds = 0.0
    written = []
    for rp, problem_d in pairs:
        bar = FractionProgress(f"render {rp.inverse}", enabled=show)
        try:
            written += render_replay(_model_for(problem_d), rp, out, options, progress=bar)
        finally:
            bar.close()
        video_seconds += float(rp.t[-1]) / options.speed
    if len(pairs) > 1 and not args.no_grid:
        bar = FractionProgress("render grid", enabled=show)
        try:
            written.append(render_grid(_model_for(pairs[0][1]), [rp for rp, _ in pairs], out,
                                       options, progress=bar))
        finally:
            bar.close()
    elapsed = time.perf_counter() - started
    for path in written:
        print(f"wrote {path}")
    if video_seconds > 0:
        print(f"rendered {video_seconds:.1f} s of {width}x{height} video (plus previews"
              f"{'' if args.no_grid or len(pairs) < 2 else ' and the grid'}) in {elapsed:.1f} s")
    return 0
