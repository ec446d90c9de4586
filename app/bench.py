"""`gljmpa bench`: the figures of the speed table, each a median with min and max.

Rows (``--rows`` selects, in this order): the six-inverse experiment in this process, the six
MuJoCo replays in this process, whole processes ``gljmpa plan --inverse all``, ``gljmpa
simulate`` and ``gljmpa render`` (per second of video), then one sweep, the scipy oracle, a
cold start, the SRC planned through its MJCF (the generic model) against model (17), and the
null-space descent and ``--end-branch auto`` against the optimizer; and, asked for by name
(``--rows constraints``, some minutes), the constrained plans of issue 25's figures (SSRMS, SPOT,
the SRC with a joint range: :mod:`gljmpa.app.bench_constraints`). The
whole-process rows run the commands with their defaults (the paper's problem),
after the in-process rows have warmed the kernel cache. The measuring code is in
:mod:`gljmpa.app.bench_rows`, imported only when the command runs.
"""

from __future__ import annotations

import argparse
import os

from .arguments import add_problem_arguments, options_from_args, problem_from_args

#: (name, what is timed, target in seconds or None, unit).
ROWS = (
    ("experiment", "six-inverse experiment in-process", 0.5, "s"),
    ("replays", "six MuJoCo replays, 20 s each at 1 ms RK4", 1.5, "s"),
    ("plan", "`gljmpa plan --inverse all`, whole process", 2.0, "s"),
    ("simulate", "`gljmpa simulate`, whole process", 5.0, "s"),
    ("render", "`gljmpa render`, per second of 1280x720 30 fps video", 1.6, "s/s"),
    ("sweep", "one sweep (GLJI_AB, DOP853)", None, "ms"),
    ("oracle", "one scipy DOP853 oracle sweep (rtol 1e-12)", None, "ms"),
    ("cold-start", "new process: import and plan six, kernels from the disk cache", None, "s"),
    ("generic", "GLJI_AB plan of the SRC through its MJCF (generic path)", None, "s"),
    ("descent", "slowest plan with the null-space descent of the length", None, "s"),
    ("constraints", "slowest constrained SSRMS plan (issue 25's figures below)", None, "s"),
)
ROW_NAMES = tuple(name for name, *_ in ROWS)
#: The rows measured without ``--rows``: all but the long ``constraints`` (minutes).
DEFAULT_ROWS = tuple(name for name in ROW_NAMES if name != "constraints")


def _row_list(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in ROW_NAMES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown bench row(s) {', '.join(unknown) or '(none given)'}; "
            f"choose from {', '.join(ROW_NAMES)}")
    return names


def _positive(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 1000:
        raise argparse.ArgumentTypeError(f"repeats must be 1..1000, got {value}")
    return value


def add_parser(subparsers):
    """Register ``gljmpa bench``."""
    b = subparsers.add_parser("bench", help="time the experiment, the replays and the commands "
                                            "(medians, min and max)")
    add_problem_arguments(b)
    b.add_argument("--rows", type=_row_list, default=list(DEFAULT_ROWS),
                   help=f"comma-separated rows to measure, of {','.join(ROW_NAMES)} (default: "
                        "all but constraints, which takes minutes)")
    b.add_argument("--repeats", type=_positive, default=5,
                   help="timed repeats of the in-process rows (default: 5)")
    b.add_argument("--process-repeats", type=_positive, default=3,
                   help="runs of each whole-process row, and of the plans and sweeps of the "
                        "constraints row (default: 3)")
    b.add_argument("--json", action="store_true", help="print the figures as JSON")
    b.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    b.set_defaults(func=run)
    return b


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def bench(problem, options, rows, *, repeats: int = 5, process_repeats: int = 3,
          workers: int | None = None, progress=None) -> dict:
    """Measure ``rows`` (names from :data:`ROWS`); returns {row name: figures} and ``cores``."""
    from . import bench_rows as r

    say = progress or (lambda text: None)
    out: dict = {"cores": cores()}
    results = replays = None
    if {"experiment", "replays", "render"} & set(rows):
        say("bench: the six-inverse experiment")
        experiment = r.time_experiment(problem, options, repeats=repeats, workers=workers)
        results = experiment.pop("results")
        if "experiment" in rows:
            out["experiment"] = experiment
    if {"replays", "render"} & set(rows):
        say("bench: six MuJoCo replays")
        replay_row = r.time_replays(problem, results, repeats=repeats)
        replays = replay_row.pop("replay_objects")
        if "replays" in rows:
            out["replays"] = replay_row
    if "plan" in rows:
        say("bench: gljmpa plan --inverse all")
        out["plan"] = r.time_command(["plan", "--inverse", "all"], repeats=process_repeats)
    if "simulate" in rows:
        say("bench: gljmpa simulate")
        out["simulate"] = r.time_command(["simulate"], repeats=process_repeats)
    if "render" in rows:
        say("bench: gljmpa render")
        out["render"] = r.time_render(problem, replays[0], repeats=process_repeats)
    if "sweep" in rows or "oracle" in rows:
        say("bench: one sweep")
        sweep = r.time_sweep(problem, repeats=max(repeats, 3))
        if "sweep" in rows:
            out["sweep"] = sweep
        if "oracle" in rows:
            say("bench: the scipy oracle")
            oracle = r.time_oracle(problem, repeats=3)
            oracle["ratio_to_fast"] = oracle["seconds"]["median"] / sweep["seconds"]["median"]
            out["oracle"] = oracle
    if "cold-start" in rows:
        say("bench: cold start")
        out["cold-start"] = r.time_cold_start()
    if "generic" in rows:
        from gljmpa.models.src_model import SRCModel

        if isinstance(problem.system.model, SRCModel):
            say("bench: the SRC through the generic path")
            out["generic"] = r.time_generic(problem, options, repeats=max(3, repeats // 2))
        else:
            say("bench: the generic row compares with the SRC's model (17): skipped for "
                "--model")
    if "descent" in rows:
        from gljmpa.models.src_model import SRCModel

        if isinstance(problem.system.model, SRCModel):
            say("bench: the null-space descent and --end-branch auto against the optimizer")
            out["descent"] = r.time_descent(problem, options, repeats=max(3, repeats // 2))
        else:
            say("bench: the descent row needs the SRC's IK branches: skipped for --model")
    if "constraints" in rows:
        from . import bench_constraints

        say("bench: constraints (issue 25's figures; the row builds its own problems: SSRMS, "
            "SPOT, the SRC)")
        out["constraints"] = bench_constraints.time_constraints(repeats=process_repeats,
                                                                progress=say)
    for name, _, target, _ in ROWS:
        if name in out:
            out[name]["target"] = target
    return out


def _figure(seconds: float, unit: str) -> str:
    return f"{seconds * 1e3:.4f}" if unit == "ms" else f"{seconds:.3f}"


def _search_lines(rows: dict, what: str) -> list[str]:
    """One line per inverse of an ``--end-branch`` search with the descent."""
    return [f"  {name}: {row['length']:.6f} = {row['over_optimizer']:.5f} x the optimizer's "
            f"{what}, {row['branch']} from {row['start']!r} ({row['planned']} end states "
            f"planned), {row['seconds']['median']:.3f} s = {row['time_over_optimizer']:.3f} x "
            "its time" for name, row in rows.items()]


def format_bench(result: dict) -> str:
    """The table: what, median, min, max, runs, target; then each row's details."""
    lines = [f"gljmpa bench on {result['cores']} core(s); seconds unless marked",
             "", "| what | median | min | max | runs | target |", "|---|---|---|---|---|---|"]
    for name, what, target, unit in ROWS:
        if name not in result:
            continue
        s = result[name]["seconds"]
        mark = "" if target is None else (f"≤ {target:g}" + (" ✓" if s["median"] <= target
                                                            else " ✗"))
        lines.append(f"| {what} ({unit}) | {_figure(s['median'], unit)} | "
                     f"{_figure(s['min'], unit)} | {_figure(s['max'], unit)} | {s['runs']} | "
                     f"{mark} |")
    lines.append("")
    if "experiment" in result:
        e = result["experiment"]
        lines.append(f"experiment: {e['workers']} thread(s), {e['sweeps']} sweeps; one thread "
                     f"{e['serial_seconds']:.3f} s, {e['seconds_per_sweep_in_plan'] * 1e3:.3f} "
                     f"ms per sweep inside plan(); first run in this process "
                     f"{e['first_run_seconds']:.2f} s")
    if "replays" in result:
        p = result["replays"]
        w = p["worst"]
        lines.append(f"replays: {p['replays']} x {p['horizon']:g} s at {p['timestep']:g} s "
                     f"{p['integrator']}; worst vs planner: φ(T) {w['phi_error']:.1e} rad "
                     f"(max {w['max_phi_deviation']:.1e}), ee(T) {w['ee_error']:.1e} m (max "
                     f"{w['max_ee_deviation']:.1e}), momentum drift angular "
                     f"{w['angular_momentum_drift']:.1e}, linear "
                     f"{w['linear_momentum_drift']:.1e}")
    if "render" in result:
        r = result["render"]
        lines.append(f"render: {r['video_seconds']:g} s of video (MP4 and GIF preview) in "
                     f"{r['process_seconds']['median']:.2f} s (median)")
    if "sweep" in result:
        s = result["sweep"]
        lines.append(f"sweep: {s['inverse']}, {s['integrator']}, N = {s['steps']}, est. error "
                     f"{s['estimated_error']:.1e}")
    if "oracle" in result:
        o = result["oracle"]
        lines.append(f"oracle: {o['ratio_to_fast']:.0f}x the fast sweep; fast vs oracle: "
                     f"|dx(T)| = {o['x_T_error']:.1e}, |dZ(T)| = {o['Z_T_error']:.1e}")
    if "generic" in result:
        g = result["generic"]
        lines.append(f"generic: {g['plan_ratio']:.2f}x the hand-written model's plan "
                     f"({g['hand_written']['plan']['median']:.3f} s); one sweep "
                     f"{g['generic']['sweep_seconds'] * 1e3:.3f} ms, "
                     f"{g['sweep_ratio']:.2f}x model (17)'s")
    if "descent" in result:
        d = result["descent"]
        lines.append("descent (length), per inverse: plain → descent length, SLSQP's local "
                     "minimum from the plain solution, ‖e‖, ‖g‖, time over the plain plan's")
        for name, row in d["per_inverse"].items():
            lines.append(f"  {name}: {row['plain_length']:.6f} → {row['length']:.6f} "
                         f"({row['status']}), SLSQP {row['optimizer_local_length']:.6f} "
                         f"(rel. {row['relative_difference']:+.1e}), ‖e‖ "
                         f"{row['error']:.1e}, ‖g‖ {row['projected_gradient']:.1e}, "
                         f"{row['time_ratio']:.2f}x")
        lines.append(f"--end-branch auto: the optimizer's best {d['optimizer_best']:.6f} in "
                     f"{d['optimizer_seconds']['median']:.2f} s (median)")
        lines += _search_lines(d["auto"], "best")
        for branch, found in d.get("branches", {}).items():
            lines.append(f"--end-branch {branch}: the optimizer's best in it "
                         f"{found['optimizer_length']:.6f}")
            lines += _search_lines(found["per_inverse"], "best in the branch")
    if "cold-start" in result:
        c = result["cold-start"]
        lines.append(f"cold start: {c['python_seconds']:.2f} s after interpreter start-up")
    if "constraints" in result:
        from .bench_constraints import format_constraints

        lines += format_constraints(result["constraints"])
    return "\n".join(lines)


def run(args) -> int:
    import sys

    from gljmpa.planner import strict_json

    problem, options = problem_from_args(args), options_from_args(args)

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    result = bench(problem, options, args.rows, repeats=args.repeats,
                   process_repeats=args.process_repeats, workers=args.workers, progress=say)
    if args.json:
        strict_json.dump(result, sys.stdout, indent=2, default=str)
        sys.stdout.write("\n")
    else:
        print(format_bench(result))
    return 0
