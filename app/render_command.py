"""``gljmpa render``: MuJoCo replays rendered to MP4 videos, GIF previews and a grid."""

from __future__ import annotations

import argparse
import time

from .arguments import add_output_arguments, add_problem_arguments, finite
from .simulate_command import (
    add_simulate_arguments,
    plans_to_replay,
    replay_all,
    replay_options_from_args,
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    r = subparsers.add_parser("render", help="plan and replay (or --replay FILE), then render "
                                             "MP4 videos, GIF previews and a side-by-side grid")
    add_problem_arguments(r)
    add_simulate_arguments(r)
    g = r.add_argument_group("video")
    g.add_argument("--replay", nargs="+", metavar="FILE",
                   help="render replay files written by `gljmpa simulate` (no planning)")
    g.add_argument("--fps", type=finite, default=30.0, help="frames per second (default: 30)")
    g.add_argument("--size", default="1280x720", help="frame size WxH (default: 1280x720)")
    g.add_argument("--speed", type=finite, default=2.0,
                   help="time-lapse factor, simulated s per video s (default: 2; the motion "
                        "takes 20 s)")
    g.add_argument("--no-grid", action="store_true",
                   help="skip the side-by-side video of all inverses")
    add_output_arguments(r, json_help=None)
    r.set_defaults(func=run)
    return r


def run(args: argparse.Namespace) -> int:
    from gljmpa.validation.gl import select_backend
    from gljmpa.validation.video_options import RenderOptions, check_writable, parse_size

    width, height = parse_size(args.size)
    options = RenderOptions(width=width, height=height, fps=args.fps, speed=args.speed)
    out = check_writable(args.out)
    select_backend()  # before MuJoCo is imported
    from gljmpa.models.robot import problem_from_dict
    from gljmpa.validation.render import render_grid, render_replay
    from gljmpa.validation.replay_file import load_replay

    from .progress import FractionProgress

    show = not args.quiet
    if args.replay:
        loaded = [(rp, problem_from_dict(prob)) for rp, prob in map(load_replay, args.replay)]
        wanted = set(args.inverse)
        pairs = [(rp, prob) for rp, prob in loaded if rp.inverse in wanted] or loaded
    else:
        plans = plans_to_replay(args, show_progress=show)
        replays = replay_all(plans, replay_options_from_args(args), out, show=show)
        pairs = [(rp, problem) for rp, (problem, _, _) in zip(replays, plans, strict=True)]
    started = time.perf_counter()
    video_seconds = 0.0
    written = []
    for rp, problem in pairs:
        robot = problem.system.model
        bar = FractionProgress(f"render {rp.inverse}", enabled=show)
        try:
            written += render_replay(robot.mujoco_model(target=problem.y_d), robot, rp, out,
                                     options, progress=bar)
        finally:
            bar.close()
        video_seconds += float(rp.t[-1]) / options.speed
    if len(pairs) > 1 and not args.no_grid:
        bar = FractionProgress("render grid", enabled=show)
        problem = pairs[0][1]
        robot = problem.system.model
        try:
            written.append(render_grid(robot.mujoco_model(target=problem.y_d), robot,
                                       [rp for rp, _ in pairs], out, options, progress=bar))
        finally:
            bar.close()
    elapsed = time.perf_counter() - started
    for path in written:
        print(f"wrote {path}")
    if video_seconds > 0:
        print(f"rendered {video_seconds:.1f} s of {width}x{height} video (plus previews"
              f"{'' if args.no_grid or len(pairs) < 2 else ' and the grid'}) in {elapsed:.1f} s")
    return 0
