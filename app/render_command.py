"""``gljmpa render``: MuJoCo replays rendered to MP4 videos, GIF previews and a grid."""

from __future__ import annotations

import argparse
import contextlib
import time

from .arguments import (
    add_output_arguments,
    add_problem_arguments,
    finite,
    options_from_args,
    problem_from_args,
)
from .figure_workers import FigureWriter
from .outputs import RunManifest, prepare_output_folder
from .report import counted, wrote_line
from .simulate_command import (
    add_simulate_arguments,
    check_replay_arguments,
    planned,
    plans_from_files,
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
    g.add_argument("--max-frames", type=int, default=100_000,
                   help="frames a video may have at most (default 100000)")
    g.add_argument("--render-workers", type=int, default=None,
                   help="MuJoCo renderer processes (default: one per core; 1: in this process)")
    add_output_arguments(r, json_help=None)
    r.set_defaults(func=run)
    return r


def _replays_from_files(args: argparse.Namespace) -> list:
    """(Replay, problem) of each ``--replay`` file; ``--inverse``, if given, selects."""
    from gljmpa.validation.replay_file import load_replay

    loaded = [load_replay(path, max_mib=args.max_archive_mib) for path in args.replay]
    if not args.inverse_given:
        return loaded
    chosen = [(rp, problem) for rp, problem in loaded
              if rp.inverse.split("-")[0] in set(args.inverse)]
    if not chosen:
        held = ", ".join(f"{path} holds {rp.inverse}"
                         for path, (rp, _) in zip(args.replay, loaded, strict=True))
        raise ValueError(f"no replay of {', '.join(args.inverse)} among the files given "
                         f"({held})")
    return chosen


def run(args: argparse.Namespace) -> int:
    from gljmpa.validation.gl import select_backend

    # MuJoCo takes its OpenGL backend from MUJOCO_GL when first imported, and reading a --model
    # robot or a replay file imports it: choose (EGL, else OSMesa) before anything else.
    select_backend()
    from gljmpa.validation.video_options import RenderOptions, parse_size

    width, height = parse_size(args.size)
    options = RenderOptions(width=width, height=height, fps=args.fps, speed=args.speed,
                            max_frames=args.max_frames, workers=args.render_workers)
    show = not args.quiet
    replay_options = check_replay_arguments(args)
    pairs = _replays_from_files(args) if args.replay else None
    plans = plans_from_files(args) if pairs is None and args.plan else None
    if plans:
        replay_options = replay_options_from_args(args, plans)  # the time step they carry
    if pairs is not None:
        durations = [float(rp.t[-1]) for rp, _ in pairs]
    else:
        problem, plan_options = ((None, None) if plans is not None
                                 else (problem_from_args(args), options_from_args(args)))
        horizons = [p.problem.T for p in plans] if plans is not None else [problem.T]
        for T in horizons:
            replay_options.steps_for(T)
        durations = horizons
    for duration in durations:
        options.frame_count(duration)  # a video too long to render fails here, not midway
    out = prepare_output_folder(args.out)
    from gljmpa.validation.render import render_videos

    from .progress import FractionProgress

    with RunManifest(out, "render") as manifest:
        if pairs is None:
            if plans is None:
                with (contextlib.nullcontext() if args.no_figures
                      else FigureWriter(1)) as figures:  # the cores are the renderers'
                    plans = planned(args, problem, plan_options, manifest,
                                    show_progress=show, figures=figures)
                    if figures is not None:
                        manifest.add(*figures.finish())
            replays = replay_all(plans, replay_options, out, manifest, show=show)
            pairs = [(rp, p.problem) for rp, p in zip(replays, plans, strict=True)]
        started = time.perf_counter()
        items = [(problem.system.model.mujoco_model(target=problem.y_d), problem.system.model,
                  rp) for rp, problem in pairs]
        renderers = ("one renderer process per core" if options.workers is None
                     else counted(options.workers, "renderer process"))
        bar = FractionProgress(f"render ({counted(len(items), 'replay')}, {renderers})",
                               enabled=show)
        try:
            grid = len(items) > 1 and not args.no_grid
            manifest.add(*render_videos(items, out, options, grid=grid, progress=bar))
        finally:
            bar.close()
        video_seconds = sum(float(rp.t[-1]) / options.speed for rp, _ in pairs)
        elapsed = time.perf_counter() - started
    print(wrote_line(out, manifest.files))
    if video_seconds > 0:
        print(f"rendered {video_seconds:.1f} s of {width}x{height} video (plus previews"
              f"{'' if args.no_grid or len(pairs) < 2 else ' and the grid'}) in {elapsed:.1f} s")
    return 0
