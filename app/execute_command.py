"""``gljmpa execute``: plans executed on a mismatched robot, open loop and replanned.

Plans are made as ``gljmpa plan`` makes them (same problem and planning options), then each is
run on a plant that differs from the planner's model (:mod:`gljmpa.validation.plant`; with no
perturbation option, issue 14's plant), open loop and with shrinking-horizon replanning
(:mod:`gljmpa.validation.execution`). ``--runs N`` draws N plants (seeds ``--seed`` …
``--seed`` + N − 1) and runs them as a study task each on Dask (a local cluster by default,
``--scheduler`` for a running one), journaled in the output folder: a rerun with the same
folder resumes. A perturbation option given several values is an axis of that study: every
combination of the values given is a plant, run with every seed, and each run's ``plant``
names its values. Outputs: ``execution.json`` (every run, and the first seed's replans),
``execute_errors.png`` and ``execute_series.npz`` (errors and signals against time, the first
seed), and with several runs ``execute_journal.csv``, ``execute_runs.csv`` and
``execute_final_errors.png``. Every run says what it saw (saturation, rejected replans, the
learnt model's fit, noise, a diverged simulation: :mod:`gljmpa.validation.diagnosis`) on
stderr and as ``findings`` in its JSON. A Monte Carlo's cost is estimated before it starts
(:data:`PAIR_SECONDS`); above :data:`CONFIRM_SECONDS` it needs ``--yes``. The exit status is 0
when the closed-loop runs end within ``--ee-tol`` and ``--phi-tol`` of the target in at least
``--required`` of the runs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

from gljmpa.planner import strict_json
from gljmpa.planner.atomic import write_json
from gljmpa.validation.estimators import ESTIMATORS

from .arguments import (
    add_output_arguments,
    add_problem_arguments,
    finite,
    options_from_args,
    positive_or_zero,
)

#: What a run's JSON says of its identification: model (17)'s (``moved`` per coefficient) or
#: a tree's (``rank`` of ``parameters``, ``held`` directions, ``learnt`` and why not).
IDENTIFICATION_KEYS = ("residual", "relative", "noise", "ratio", "moved", "moved_max", "rank",
                       "parameters", "held", "learnt", "reason", "estimator")
#: The inverses executed when --inverse is not given.
DEFAULT_INVERSES = ("GLJI_AB", "JP")
#: Wall time of one plant's pair of runs (open loop, then replanned) of a 20 s horizon on one
#: core: issue 14's 400 pairs took 6 min 7 s on 2 workers; the estimate scales it with T.
PAIR_SECONDS = 1.8
#: A Monte Carlo estimated to take longer than this needs --yes.
CONFIRM_SECONDS = 3600.0

#: Perturbation options: (flag, field of Perturbation, help).
PERTURBATIONS = (
    ("--payload", "payload", "payload at the end effector, a fraction of the mass of the link "
                             "carrying it"),
    ("--payload-radius", "payload_radius", "its sphere's radius [m] (0.05)"),
    ("--link-scale", "link_scale", "each link's mass and inertia times U[1 − s, 1 + s]"),
    ("--base-scale", "base_scale", "the base's, the same"),
    ("--viscous", "viscous", "joint viscous friction [N m s/rad]"),
    ("--coulomb", "coulomb", "joint Coulomb friction [N m]"),
    ("--base-drag", "base_drag", "base linear drag [N s/m]"),
    ("--base-angular-drag", "base_angular_drag", "base angular drag [N m s/rad]"),
    ("--torque-limit", "torque_limit", "actuator torque limit [N m]"),
    ("--angle-noise", "angle_noise", "σ of the measured angles [rad]"),
    ("--rate-noise", "rate_noise", "σ of the measured rates [rad/s]"),
    ("--momentum-error", "momentum_error", "the plant's momentum is (1 + this) × the "
                                           "planner's"),
)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "execute", help="plan (default: GLJI_AB and JP), then run each plan on a mismatched "
                        "robot in MuJoCo, open loop and with replanning every --replan-period; "
                        "--runs N: a Monte Carlo on Dask")
    add_problem_arguments(p, torque=False)  # its --torque-limit: the plant's motors
    for action in p._actions:  # execute's own default (run): say it
        if action.dest == "inverse":
            action.help = ("a Table I name, a comma-separated list, or 'all' (default: "
                           f"{', '.join(DEFAULT_INVERSES)})")
    g = p.add_argument_group(
        "plant (default: issue 14's: --plant target)",
        "An option given several values is an axis of the study: every combination of the "
        "values given is a plant, each run with every seed.")
    g.add_argument("--plant", choices=("target", "nominal"), default="target",
                   help="target: +30 %% payload, ±20 %% links, viscous friction 0.01, noise 1e-4, "
                        "momentum 10 %% off; nominal: the planner's own model, measured exactly. "
                        "The options below change single errors of it")
    for flag, _, text in PERTURBATIONS:
        g.add_argument(flag, type=finite, nargs="+", default=None, metavar="V", help=text)
    e = p.add_argument_group("execution")
    e.add_argument("--replan-period", type=finite, default=1.0,
                   help="Δt of the closed loop [s] (default 1); must divide T")
    e.add_argument("--min-horizon", type=finite, default=None,
                   help="no replan with less of the horizon left [s] (default: Δt)")
    e.add_argument("--replan-latency", type=_latency, default=0.0, metavar="measured|S",
                   help="apply a replan only after its computation time has passed in simulated "
                        "time, the old plan held meanwhile: 'measured' (its own wall time; not "
                        "reproducible) or S seconds (default 0: at once)")
    e.add_argument("--no-identify", action="store_true",
                   help="replan with the nominal model, not the momentum law learnt from the "
                        "motion (model (17)'s coefficients for the SRC; the identifiable "
                        "inertial combinations and momentum for any MJCF robot)")
    e.add_argument("--estimator", choices=ESTIMATORS, default="plain",
                   help="an MJCF robot's learnt model from plain least squares (default) or "
                        "corrected ones, which subtract the measurement noise's bias: better "
                        "where the noise biases the rows (the SSRMS-type arm), worse where it "
                        "does not (SPOT; docs/conventions.md §17)")
    e.add_argument("--video", action="store_true",
                   help="also write execute_<inverse>.mp4 (and .gif) of the first plant: open "
                        "loop and replanned side by side, the plan as made drawn as a ghost")
    e.add_argument("--seed", type=int, default=0, help="seed of the first plant (default 0)")
    e.add_argument("--runs", type=int, default=1, help="plants drawn (default 1)")
    e.add_argument("--yes", action="store_true",
                   help=f"run a Monte Carlo estimated to take more than "
                        f"{CONFIRM_SECONDS / 3600:g} h (the estimate is printed first)")
    e.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="--runs > 1: a running Dask scheduler (default: a local cluster)")
    e.add_argument("--ee-tol", type=finite, default=1e-3,
                   help="end-effector tolerance at T [m] (1e-3)")
    e.add_argument("--phi-tol", type=finite, default=1e-3,
                   help="base orientation tolerance at T [rad] (1e-3)")
    e.add_argument("--required", type=finite, default=0.95,
                   help="fraction of closed-loop runs that must end within both (0.95)")
    add_output_arguments(p, json_help="print {\"runs\": [...]} to stdout")
    p.set_defaults(func=run)
    return p


def perturbations_from_args(args: argparse.Namespace) -> list[tuple[str, object]]:
    """The plants the options describe: ``[(label, Perturbation)]``, every combination of the
    values given (an option with several values is an axis); the label names the values that
    vary (``"plant"`` when nothing does)."""
    import itertools

    from gljmpa.validation.plant import NOMINAL, TARGET_PLANT, Perturbation

    base = (TARGET_PLANT if args.plant == "target" else NOMINAL).to_dict()
    given = [(name, getattr(args, flag.lstrip("-").replace("-", "_")))
             for flag, name, _ in PERTURBATIONS]
    given = [(name, values) for name, values in given if values is not None]
    axes = [(name, values) for name, values in given if len(values) > 1]
    plants = []
    for combination in itertools.product(*[values for _, values in given]):
        fields = dict(base)
        fields.update({name: value for (name, _), value in zip(given, combination,
                                                               strict=True)})
        label = ",".join(f"{name}={fields[name]:g}" for name, _ in axes) or "plant"
        plants.append((label, Perturbation(**fields)))
    if len(plants) > 1000:
        raise ValueError(f"{len(plants)} plants: the perturbation axes allow 1000 at most")
    return plants


def execute_options_from_args(args: argparse.Namespace):
    from gljmpa.validation.execution import ExecuteOptions

    return ExecuteOptions(replan_period=args.replan_period, min_horizon=args.min_horizon,
                          identify=not args.no_identify, replan_latency=args.replan_latency,
                          estimator=args.estimator)


def _latency(value: str) -> float | str:
    """``--replan-latency``: 'measured' or seconds >= 0 (argparse type)."""
    from gljmpa.validation.execution import MEASURED

    if value == MEASURED:
        return MEASURED
    try:
        return positive_or_zero(value)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{value!r} is neither {MEASURED!r} nor a number of "
                                         f"seconds >= 0") from None


def _checked(args: argparse.Namespace) -> None:
    if args.runs < 1 or args.runs > 100_000:
        raise ValueError(f"--runs must lie in [1, 100000], got {args.runs}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    for flag in ("ee_tol", "phi_tol"):
        if not getattr(args, flag) > 0:
            raise ValueError(f"--{flag.replace('_', '-')} must be > 0")
    if not 0 < args.required <= 1:
        raise ValueError(f"--required must lie in (0, 1], got {args.required:g}")
    if args.runs == 1 and args.scheduler is not None:
        raise ValueError("--scheduler applies to --runs > 1")


def cost_estimate(args: argparse.Namespace, T: float, plants: int) -> tuple[float, int, int]:
    """(seconds, pairs, workers): the Monte Carlo's estimated wall time, PAIR_SECONDS × (T / 20
    s) × pairs / workers, pairs = plants × inverses × runs."""
    workers = args.workers or os.cpu_count() or 1
    pairs = plants * len(args.inverse) * args.runs
    return PAIR_SECONDS * (T / 20.0) * pairs / workers, pairs, workers


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _check_cost(args: argparse.Namespace, T: float, plants: int) -> None:
    """Print what a Monte Carlo will cost; refuse one above CONFIRM_SECONDS without --yes."""
    if args.runs == 1 and plants == 1:
        return
    seconds, pairs, workers = cost_estimate(args, T, plants)
    text = (f"{pairs} pairs of runs (open loop and replanned) × about {PAIR_SECONDS * T / 20:.2g}"
            f" s each / {workers} worker(s): about {_duration(seconds)}")
    if seconds > CONFIRM_SECONDS and not args.yes:
        raise ValueError(f"--runs {args.runs}: {text}, more than "
                         f"{_duration(CONFIRM_SECONDS)}; give --yes to run it")
    if not args.quiet:
        print(f"execute: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from .arguments import problem_from_args
    from .outputs import RunManifest, prepare_output_folder
    from .plan_command import run_plans

    if args.video:
        from gljmpa.validation.gl import select_backend

        # MuJoCo takes its OpenGL backend from MUJOCO_GL when first imported: choose it first
        select_backend()
    _checked(args)
    plants = perturbations_from_args(args)  # bad input fails before any work
    perturbation = plants[0][1]
    options = execute_options_from_args(args)
    if not args.inverse_given:  # the command line's default is all of Table I
        args.inverse = list(DEFAULT_INVERSES)
    problem = problem_from_args(args)
    options.check(problem.T)
    _check_cost(args, problem.T, len(plants))
    plan_options = options_from_args(args)
    out = prepare_output_folder(args.out)
    show = not args.quiet
    with RunManifest(out, "execute") as manifest:
        results = run_plans(args, problem, plan_options, show_progress=show)
        unconverged = [r.inverse for r in results if not r.converged]
        if unconverged:
            raise ValueError(f"not converged: {', '.join(unconverged)}: nothing to execute "
                             "(raise --max-iter, or change γ)")
        first = _first_seed(problem, results, perturbation, args.seed, options, out, manifest,
                            show)
        if args.video:
            _videos(problem, first, args.seed, out, manifest, show)
        if args.runs == 1 and len(plants) == 1:
            rows = [row for row, _, _ in first.values()]
        else:
            rows = _monte_carlo(args, problem, results, plants, options, out, manifest)
        runs = [_json_run(row, args.ee_tol, args.phi_tol, len(plants) > 1) for row in rows]
        summary = _summary(rows, args.ee_tol, args.phi_tol)
        # write_json writes strict JSON: a non-finite value null, named under non_finite
        data = {"problem": problem.to_dict(), "plant": perturbation.to_dict(),
                "plants": {label: p.to_dict() for label, p in plants},
                "execution": options.to_dict(), "summary": summary, "runs": runs,
                "run_details": rows,
                "replans": {inverse: [r.to_dict() for r in pair[1].replans]
                            for inverse, (_, pair, _) in first.items()}}
        manifest.add(write_json(out / "execution.json", data))
    if args.json:
        strict_json.dump({"runs": runs}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(_report(summary, args))
        print(f"wrote {out}/execution.json, execute_*.png" + (
            ", execute_journal.csv, execute_runs.csv" if args.runs > 1 else ""))
    for line in _finding_lines(runs):
        print(f"gljmpa: {line}", file=sys.stderr)
    ok = all(s["closed_within"] >= args.required for s in summary.values())
    if not ok:
        print(f"gljmpa: fewer than {args.required:.0%} of the replanned runs end within "
              f"{args.ee_tol:g} m and {args.phi_tol:g} rad of the target", file=sys.stderr)
    return 0 if ok else 1


#: Runs whose findings are printed one by one (the rest are counted).
LISTED_RUNS = 10


def _finding_lines(runs: list[dict]) -> list[str]:
    """What the runs saw, for stderr: a line per run that missed its tolerance or saw a
    finding (the first LISTED_RUNS), then the count of each cause over all."""
    noted = [r for r in runs if r["findings"] or not r["closed_loop"]["within"]]
    lines = []
    for r in noted[:LISTED_RUNS]:
        plant = f" {r['plant']}" if "plant" in r else ""
        c = r["closed_loop"]
        verdict = ("within the tolerances" if c["within"] else
                   "missed the tolerances" + ("" if c["ee_error"] is None else
                                              f" ({c['ee_error']:.2g} m, "
                                              f"{c['phi_error']:.2g} rad)"))
        said = [f"{f['cause']}: {f['detail']}" for f in r["findings"]]
        fit = c["identification"]
        causes = {f["cause"] for f in r["findings"]}
        if fit and fit["ratio"] is not None and not c["within"] and "model fit" not in causes:
            said.append(f"the learnt law fits (residual {fit['ratio']:.3g}× the noise's), its "
                        f"coefficients moved up to {fit['moved_max']:.0%} from nominal")
        lines.append(f"{r['inverse']} seed {r['seed']}{plant} replanned {verdict}: "
                     + "; ".join(said))
    if len(noted) > LISTED_RUNS:
        counts: dict[str, int] = {}
        for r in noted:
            for f in r["findings"]:
                counts[f["cause"]] = counts.get(f["cause"], 0) + 1
        lines.append(f"... and {len(noted) - LISTED_RUNS} more; over all {len(runs)} runs: "
                     + ", ".join(f"{n} {cause}" for cause, n in counts.items()))
    return lines


def _first_seed(problem, results, perturbation, seed, options, out: Path, manifest,
                show: bool) -> dict:
    """Run the first seed here, for the time series: {inverse: (row, (open, closed), λ)}."""
    from gljmpa.validation.execution_task import row_of, run_pair

    from .execute_figures import error_figure
    from .figure_tools import save_figure

    done = {}
    for result in results:
        if show:
            print(f"executing {result.inverse} on plant seed {seed} (open loop, then "
                  "replanned) ...", file=sys.stderr, flush=True)
        pair = run_pair(problem, result.lam, result.inverse, perturbation, seed, options)
        done[result.inverse] = (row_of(result.inverse, seed, *pair,
                                       angle_noise=perturbation.angle_noise), pair, result.lam)
    runs = {inverse: pair for inverse, (_, pair, _) in done.items()}
    manifest.add(save_figure(error_figure(runs), out / "execute_errors.png"))
    manifest.add(_save_series(out / "execute_series.npz", runs))
    return done


def _save_series(path: Path, runs: dict) -> Path:
    """The first seed's time series, per inverse and loop: ``<inverse>_<open|closed>_<name>``
    for t, y (the plant's output), y_ref (the plan in charge), errors (end effector, base
    orientation to y_d), commanded_torque (the controller's), applied_torque (MuJoCo's
    actuator_force: the commanded one clipped to the torque limit) and angular_momentum (the
    plant's, about its centre of mass)."""
    from gljmpa.planner.atomic import atomic_write

    arrays = {}
    for inverse, pair in runs.items():
        for run in pair:
            kind = "closed" if run.closed_loop else "open"
            for name, value in (("t", run.t), ("y", run.y), ("y_ref", run.y_ref),
                                ("errors", run.t_errors), ("commanded_torque", run.torque),
                                ("applied_torque", run.applied_torque),
                                ("angular_momentum", run.angular_momentum)):
                arrays[f"{inverse}_{kind}_{name}"] = np.asarray(value, dtype=float)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    return atomic_write(path, write)


def _videos(problem, first: dict, seed: int, out: Path, manifest, show: bool) -> None:
    from gljmpa.validation.execution_video import execution_video
    from gljmpa.validation.video_options import RenderOptions

    from .progress import FractionProgress

    robot = problem.system.model
    for inverse, (_, (open_run, closed_run), lam) in first.items():
        bar = FractionProgress(f"video {inverse}", enabled=show)
        try:
            manifest.add(execution_video(out / f"execute_{inverse}.mp4", robot, problem, lam,
                                         open_run, closed_run, label=f"{inverse}, plant {seed}:",
                                         progress=bar))
            # the GIF preview: smaller, 10 frames per second
            manifest.add(execution_video(out / f"execute_{inverse}.gif", robot, problem, lam,
                                         open_run, closed_run, label=f"{inverse}, plant {seed}:",
                                         size=(400, 240), gif=True,
                                         options=RenderOptions(fps=10.0)))
        finally:
            bar.close()


def _monte_carlo(args, problem, results, plants, options, out: Path, manifest) -> list:
    from gljmpa.studies.engine import journal_columns, run_tasks
    from gljmpa.studies.table import Journal, read_table, write_table
    from gljmpa.validation.execution_task import COLUMNS, payload, run_execution

    from .execute_figures import final_error_figure
    from .figure_tools import save_figure
    from .progress import task_progress

    tasks = []
    for label, perturbation in plants:
        for result in results:
            for seed in range(args.seed, args.seed + args.runs):
                task = payload(problem, result.lam, result.inverse, perturbation, seed, options,
                               plant=label)
                digest = hashlib.sha256(json.dumps(task, sort_keys=True).encode()).hexdigest()
                tasks.append((f"{result.inverse}/{seed}/{digest[:16]}", task))
    columns = journal_columns(COLUMNS)
    journal = Journal(out / "execute_journal.csv", columns)
    report = run_tasks(tasks, run_execution, journal=journal, scheduler=args.scheduler,
                       workers=args.workers, progress=task_progress(not args.quiet),
                       label="execute")
    manifest.add(out / "execute_journal.csv")
    wanted = {key for key, _ in tasks}
    rows = [r for r in read_table(out / "execute_journal.csv") if r["key"] in wanted]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(rows)} runs failed, e.g. {failed[0]['key']}: "
                           f"{failed[0]['error']}")
    typed = [_typed(r) for r in rows]
    order = {label: i for i, (label, _) in enumerate(plants)}
    typed.sort(key=lambda r: (order.get(r["plant"], len(order)), r["inverse"], r["seed"]))
    manifest.add(write_table(out / "execute_runs.csv", rows, columns, "key"))
    manifest.add(save_figure(final_error_figure(typed, args.ee_tol, args.phi_tol),
                             out / "execute_final_errors.png"))
    if not args.quiet:
        print(f"{report.finished} runs now, {report.skipped} already done, on "
              f"{report.workers} worker(s), {report.wall_time:.1f} s", file=sys.stderr)
    return typed


#: Journal columns that hold numbers (an empty cell: None), integers, and JSON.
_FLOATS = ("open_ee_error", "open_phi_error", "closed_ee_error", "closed_phi_error",
           "replan_seconds_median", "payload_mass", "torque_limit", "plan_peak_feedforward",
           "open_saturated_seconds", "closed_saturated_seconds", "open_peak_torque",
           "closed_peak_torque", "closed_peak_applied", "max_switch_step", "angle_noise",
           "replan_latency_median", "open_scaled_seconds", "closed_scaled_seconds",
           "gain_scale", "friction_over_limit", "open_joint_margin", "closed_joint_margin",
           "open_rate_ratio", "closed_rate_ratio")
_INTEGERS = ("seed", "replans", "rejected", "sweeps", "skipped_replans", "learnt_fallbacks",
             "plan_over_limit")
_JSON = ("plant_momentum", "rejected_reasons", "identification")


def _typed(row: dict) -> dict:
    out = dict(row)
    for name in _FLOATS:
        out[name] = float(row[name]) if row[name] != "" else None
    for name in _INTEGERS:
        out[name] = int(row[name])
    for name in _JSON:
        out[name] = json.loads(row[name]) if row[name] != "" else None
    return out


def _group(row: dict) -> str:
    """The summary's group of a row: its inverse, and its plant when the study has several."""
    return row["inverse"] if row.get("plant", "plant") == "plant" else (
        f"{row['inverse']} ({row['plant']})")


def _json_run(row: dict, ee_tol: float, phi_tol: float, with_plant: bool = False) -> dict:
    from gljmpa.validation.diagnosis import findings, within

    extra = {"plant": row["plant"]} if with_plant else {}
    fit = row["identification"]
    return {"inverse": row["inverse"], "seed": int(row["seed"]), **extra,
            "status": row["run_status"],
            "open_loop": {"ee_error": row["open_ee_error"], "phi_error": row["open_phi_error"],
                          "saturated_seconds": row["open_saturated_seconds"],
                          "scaled_seconds": row["open_scaled_seconds"],
                          "joint_margin": row["open_joint_margin"],
                          "rate_ratio": row["open_rate_ratio"],
                          "peak_torque": row["open_peak_torque"]},
            "closed_loop": {"ee_error": row["closed_ee_error"],
                            "phi_error": row["closed_phi_error"], "replans": row["replans"],
                            "replan_seconds_median": row["replan_seconds_median"],
                            "sweeps": row["sweeps"], "within": within(row, ee_tol, phi_tol),
                            "saturated_seconds": row["closed_saturated_seconds"],
                            "scaled_seconds": row["closed_scaled_seconds"],
                            "joint_margin": row["closed_joint_margin"],
                            "rate_ratio": row["closed_rate_ratio"],
                            "peak_torque": row["closed_peak_torque"],
                            "peak_applied_torque": row["closed_peak_applied"],
                            "rejected_replans": row["rejected_reasons"] or {},
                            "max_switch_step": row["max_switch_step"],
                            "identification": None if not fit else {
                                key: fit[key] for key in IDENTIFICATION_KEYS if key in fit}},
            "torque_limit": row["torque_limit"], "gain_scale": row["gain_scale"],
            "friction_over_limit": row["friction_over_limit"],
            "findings": findings(row, ee_tol, phi_tol)}


def _summary(rows: list[dict], ee_tol: float, phi_tol: float) -> dict:
    """Per group: the runs, the fraction within both tolerances, the statistics of the finite
    errors (a diverged run has none; ``diverged`` counts them), what was seen how often."""
    from gljmpa.validation.diagnosis import findings, within

    out = {}
    for group in dict.fromkeys(_group(r) for r in rows):
        mine = [r for r in rows if _group(r) == group]

        def stats(key: str) -> dict:
            v = np.array([r[key] for r in mine if r[key] is not None], dtype=float)
            if v.size == 0:
                return {"median": None, "p95": None, "max": None}
            return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
                    "max": float(np.max(v))}

        seen: dict[str, int] = {}
        for r in mine:
            for cause in dict.fromkeys(f["cause"] for f in findings(r, ee_tol, phi_tol)):
                seen[cause] = seen.get(cause, 0) + 1
        out[group] = {"runs": len(mine),
                      "closed_within": float(np.mean([within(r, ee_tol, phi_tol)
                                                      for r in mine])),
                      **{key: stats(key) for key in (
                          "open_ee_error", "open_phi_error", "closed_ee_error",
                          "closed_phi_error", "replan_seconds_median")},
                      "rejected_replans": int(sum(r["rejected"] for r in mine)),
                      "diverged": sum(r["run_status"] != "ok" for r in mine),
                      "runs_with": seen}
    return out


def _report(summary: dict, args) -> str:
    changed = any(getattr(args, flag.lstrip("-").replace("-", "_")) is not None
                  for flag, _, _ in PERTURBATIONS)
    lines = [f"execution on the plant ({args.plant}{' + options' if changed else ''}), "
             f"replanning every {args.replan_period:g} s; medians (95th percentiles) over "
             f"{next(iter(summary.values()))['runs']} plant(s):",
             "| inverse | open loop: ee [m] | φ [rad] | replanned: ee [m] | φ [rad] | within "
             "tolerance | replan [ms] |",
             "|---|---|---|---|---|---|---|"]
    for inverse, s in summary.items():
        def cell(key, scale=1.0):
            if s[key]["median"] is None:
                return "–"
            return f"{s[key]['median'] * scale:.3g} ({s[key]['p95'] * scale:.3g})"
        lines.append(f"| {inverse} | {cell('open_ee_error')} | "
                     f"{cell('open_phi_error')} | {cell('closed_ee_error')} | "
                     f"{cell('closed_phi_error')} | {s['closed_within']:.0%} | "
                     f"{cell('replan_seconds_median', 1e3)} |")
    return "\n".join(lines)
