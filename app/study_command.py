"""``gljmpa study [FILE]``: run (or resume) a study on Dask and print its verdict."""

from __future__ import annotations

import argparse
import sys

from gljmpa.planner import strict_json

from .outputs import prepare_output_folder
from .report import counted


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "study", help="many problems x weightings x initial guesses on Dask, each compared "
                      "with the shortest trajectory the optimizer finds; resumable")
    p.add_argument("file", nargs="?", default=None,
                   help="study file (TOML), or a shipped study's name: default, descent (the "
                        "default study with the null-space descent); default: default")
    p.add_argument("--out", default=None,
                   help="output folder (default: study_<name>/); a rerun resumes it")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://host:8786 (default: a local "
                        "cluster, one worker process per core)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--in-process", action="store_true",
                   help="run every case in this process, in turn (no Dask)")
    p.add_argument("--add", action="store_true",
                   help="add this study's cases to a --out folder made by another study "
                        "(without it, such a folder is refused)")
    p.add_argument("--worker-timeout", type=float, default=60.0,
                   help="seconds the Dask cluster may have no worker before the study stops "
                        "with an error (default: 60)")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if not args.worker_timeout > 0:
        raise ValueError(f"--worker-timeout must be > 0 seconds, got {args.worker_timeout:g}")
    from gljmpa.studies.spec import load_study, study_path
    from gljmpa.studies.study import run_study
    from gljmpa.studies.summary import format_summary

    from .progress import task_progress
    from .study_figures import write_figures

    spec = load_study(study_path(args.file))
    out = prepare_output_folder(args.out or f"study_{spec.study.name}")
    result = run_study(spec, out, scheduler=args.scheduler, workers=args.workers,
                       in_process=args.in_process, progress=task_progress(not args.quiet),
                       add=args.add, worker_timeout=args.worker_timeout)
    write_figures(result.rows, out)
    if args.json:
        strict_json.dump(result.summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        plans = result.plans
        print(f"study {spec.study.name!r}: {counted(result.cases, 'case')}, {plans.finished} "
              f"planned now, {plans.skipped} already done, {plans.failed} failed; "
              f"{plans.tasks_per_second:.2f} plans/s on {counted(plans.workers, 'worker')}")
        print(format_summary(result.summary))
        tables = "cases.csv, optimal.csv" if result.optimal is not None else "cases.csv"
        print(f"wrote {out}/{tables}, summary.json, fig_*.png")
    return 0
