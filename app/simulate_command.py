"""``gljmpa simulate``: plan (or load plans), replay each in MuJoCo, report and plot.

Every plan is judged twice: MuJoCo against the planner (does the reduced model hold?) and
against the target y_d (does the plan do its job?). A plan read from a file is re-evaluated by
the planner against the target its file names, so a plan that stopped early, or whose target was
edited, is marked ``not converged``. The exit status is 0 only when every plan converged and
every replay ends within ``--target-tol`` of the target; ``--no-require-converged`` replays and
reports unconverged plans without failing on them.

Every replay is also audited against the robot's limits (:mod:`gljmpa.validation.
constraint_audit`, from MuJoCo's own queries; the limits: the MJCF's, with the plan file's
``constraints.limits`` or else the ``--model`` example's ``[limits]``); a violation fails the
run (exit 1, each named), unless the replay (``--constraints none``) or the plan (its file's
``constraints.mode``) was made without constraints.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from gljmpa.models.names import INTEGRATORS
from gljmpa.planner import strict_json
from gljmpa.planner.atomic import write_json

from .arguments import (
    add_output_arguments,
    add_problem_arguments,
    finite,
    options_from_args,
    problem_from_args,
)
from .figure_sets import submit_validation_figures
from .figure_workers import FigureWriter
from .outputs import RunManifest, prepare_output_folder
from .report import (
    audit_shown,
    constraint_table,
    counted,
    plan_report,
    validation_table,
    wrote_line,
)

if TYPE_CHECKING:
    import numpy as np


@dataclass(frozen=True)
class PlanToReplay:
    """One plan and what the planner says of it: converged, and its error ‖e‖ at λ."""

    problem: object
    lam: np.ndarray
    inverse: str
    label: str  # unique in the run: the inverse, with -2, -3, … for repeats
    status: str
    error: float
    source: str | None  # the plan file, if it came from one
    constraints: dict | None = None  # the plan file's "constraints" (mode, limits), if any


def add_parser(subparsers) -> argparse.ArgumentParser:
    v = subparsers.add_parser("simulate", help="plan (or --plan FILE), then replay every plan "
                                               "in MuJoCo; validation table, figures, replay NPZ")
    add_problem_arguments(v)
    add_simulate_arguments(v)
    add_output_arguments(v, json_help="print the validation JSON to stdout")
    v.set_defaults(func=run)
    return v


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("MuJoCo replay")
    g.add_argument("--plan", nargs="+", metavar="FILE",
                   help="replay plan files written by `gljmpa plan` instead of planning")
    g.add_argument("--timestep", type=finite, default=None,
                   help="MuJoCo time step [s] (default 1e-3, or the --model example's)")
    g.add_argument("--mj-integrator", choices=INTEGRATORS, default="RK4",
                   help="MuJoCo integrator (default: RK4)")
    g.add_argument("--a1", type=finite, default=0.0, help="linear momentum x [kg m/s] (0)")
    g.add_argument("--a2", type=finite, default=0.0, help="linear momentum y [kg m/s] (0)")
    g.add_argument("--kp", type=finite, default=100.0, help="joint tracking P gain (100)")
    g.add_argument("--kd", type=finite, default=20.0, help="joint tracking D gain (20)")
    g.add_argument("--replay-mode", choices=("fast", "exact"), default="fast",
                   help="fast: arm torques computed along the plan, rollout in C, in threads "
                        "(default); exact: computed torque with PD at every RK4 stage, in a "
                        "Python callback (slow; --kp, --kd apply)")
    g.add_argument("--require-converged", action=argparse.BooleanOptionalAction, default=True,
                   help="exit 1 if a plan did not converge (default; --no-require-converged "
                        "replays and reports such plans without failing)")
    g.add_argument("--target-tol", type=finite, default=1e-5,
                   help="exit 1 if a replay ends farther than this from the target y_d, in φ "
                        "[rad] or the end effector [m] (default 1e-5)")
    g.add_argument("--max-replay-steps", type=int, default=10_000_000,
                   help="MuJoCo steps a replay may take at most (default 1e7)")
    g.add_argument("--max-archive-mib", type=finite, default=512,
                   help="largest plan or replay file read, uncompressed [MiB] (default 512)")
    g.add_argument("--no-figures", action="store_true",
                   help="skip the figures: Figs. 3-6 of new plans and the MuJoCo figures")


def replay_options_from_args(args: argparse.Namespace, plans=None):
    """The replay's options; its time step: --timestep, else the --model robot's example's,
    else the one the ``plans``' robots carry, else 1 ms."""
    from gljmpa.validation.replay_options import (  # no numerics loaded
        ReplayOptions,
        robot_timestep,
    )

    from .arguments import example_value

    timestep = args.timestep if args.timestep is not None else example_value(args, "timestep")
    if timestep is None and plans:
        timestep = robot_timestep([p.problem.system.model for p in plans])
    return ReplayOptions(timestep=ReplayOptions.timestep if timestep is None else timestep,
                         integrator=args.mj_integrator, a1=args.a1,
                         a2=args.a2, kp=args.kp, kd=args.kd, max_steps=args.max_replay_steps,
                         mode=args.replay_mode, torque_limit=_every_joint_torque(args),
                         constraints=args.constraints)


def _every_joint_torque(args: argparse.Namespace) -> float | None:
    """``--torque-limit T`` given once for every joint: the replay also refuses a plan that
    needs more (before MuJoCo runs); per joint, the audit names each joint beyond its limit."""
    values = dict(getattr(args, "joint_torque_limit", None) or [])
    return values.get(None) if len(values) == 1 else None


def _labels(inverses: list[str]) -> list[str]:
    """Unique labels: repeats of an inverse become JP, JP-2, JP-3, …"""
    seen: Counter[str] = Counter()
    out = []
    for name in inverses:
        seen[name] += 1
        out.append(name if seen[name] == 1 else f"{name}-{seen[name]}")
    return out


def plan_constraints(path, max_mib: float) -> dict | None:
    """The ``constraints`` a plan file's JSON carries (its summary's, else its problem's): the
    mode and the limits it was planned with; None in a file that has none."""
    from gljmpa.planner.io import load_plan

    data = load_plan(path, max_mib=max_mib)
    found = data["summary"].get("constraints", data["problem"].get("constraints"))
    if found is None:
        return None
    if not isinstance(found, dict) or not isinstance(found.get("limits", {}), dict) or (
            found.get("mode", "auto") not in ("auto", "none")):
        raise ValueError(f"plan file {str(path)!r}: its constraints must be an object with "
                         "a mode 'auto' or 'none' and the limits as an object")
    return found


def plans_from_files(args: argparse.Namespace) -> list[PlanToReplay]:
    """The plans of ``--plan``, each re-evaluated against its file's target."""
    from gljmpa.planner import PlanOptions, plan
    from gljmpa.validation.plan_file import load_plan_file

    loaded = [load_plan_file(path, max_mib=args.max_archive_mib) for path in args.plan]
    plans = []
    for (problem, lam, inverse), label, path in zip(loaded, _labels([x[2] for x in loaded]),
                                                    args.plan, strict=True):
        check = plan(problem, "JP", PlanOptions(max_iter=0, tol=args.tol), lambda0=lam)
        plans.append(PlanToReplay(problem, lam, inverse, label,
                                  "converged" if check.converged else "not converged",
                                  check.error_norm, str(path),
                                  plan_constraints(path, args.max_archive_mib)))
    return plans


def robot_limits(args: argparse.Namespace, problem, options, constraints: dict | None):
    """(the replay's MuJoCo model of ``problem``'s robot, the limits its replay is audited
    against): the MJCF's (:func:`gljmpa.models.limits.limits_of`) with the plan file's
    ``constraints.limits`` if it has them, else the ``--model`` example's ``[limits]``
    (ValueError naming a bad value, before any replay)."""
    from dataclasses import replace

    from gljmpa.models.limits import limits_of, stored_torques, with_overrides
    from gljmpa.validation.replay import robot_of

    from .arguments import example_value

    robot = robot_of(problem)
    mj_model = robot.mujoco_model(target=problem.y_d, timestep=options.timestep,
                                  integrator=options.integrator)
    limits = limits_of(robot, mj_model)
    table = None if constraints is None else constraints.get("limits")
    if table is None:
        return mj_model, with_overrides(limits, robot, mj_model,
                                        **(example_value(args, "limits") or {}))
    known = ("joint_range", "rate", "torque", "clearance", "pairs")
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ValueError(f"the plan's constraints.limits has unknown key(s) "
                         f"{', '.join(unknown)}; known: {', '.join(known)}")
    torque = stored_torques(robot, mj_model, table.get("torque") or {})
    limits = with_overrides(limits, robot, mj_model, joint_range=table.get("joint_range"),
                            rate=table.get("rate") or None, clearance=table.get("clearance"))
    bounds = {**limits.torque, **torque}
    return mj_model, replace(limits, torque=bounds)


def planned(args: argparse.Namespace, problem, plan_options, manifest: RunManifest, *,
            show_progress: bool, figures=None) -> list[PlanToReplay]:
    """New plans of ``problem`` (their plan outputs written, Figs. 3–6 queued on
    ``figures``)."""
    from .plan_command import checked_torques, run_plans, write_plan_outputs

    options, results = plan_options, run_plans(args, problem, plan_options,
                                               show_progress=show_progress)
    results = checked_torques(problem, results)  # the plan's own torque check, as `plan`'s
    write_plan_outputs(Path(args.out), problem, options, results, manifest, figures=figures)
    if not args.json:
        print(plan_report(problem, options, results))
        print()
    return [PlanToReplay(problem, r.lam, r.inverse, r.inverse,
                         "converged" if r.converged else "not converged", r.error_norm, None)
            for r in results]


def replay_all(plans: list[PlanToReplay], options, out: Path, manifest: RunManifest, *,
               show: bool) -> list:
    """Replay every plan in MuJoCo (fast mode: all at once, in threads), saving
    replay_<label>.npz in ``out``."""
    from gljmpa.validation.replay import replay_many
    from gljmpa.validation.replay_file import save_replay

    from .progress import FractionProgress

    for p in plans:
        if p.status != "converged":
            print(f"gljmpa: {p.label} did not converge (‖e‖ = {p.error:.3g}); replaying it "
                  "all the same", file=sys.stderr)
    bar = FractionProgress(f"MuJoCo ({counted(len(plans), 'replay')}, {options.mode})",
                           enabled=show)
    try:
        replays = replay_many([(p.problem, p.lam, p.label) for p in plans], options,
                              progress=bar)
    finally:
        bar.close()
    for p, rp in zip(plans, replays, strict=True):
        manifest.add(save_replay(out / f"replay_{p.label}.npz", rp, p.problem))
    return replays


def check_replay_arguments(args: argparse.Namespace):
    """The replay's options, checked (before any work: no numerics are loaded); returns them."""
    if not args.target_tol > 0:
        raise ValueError(f"--target-tol must be > 0, got {args.target_tol:g}")
    if not args.max_archive_mib > 0:
        raise ValueError(f"--max-archive-mib must be > 0, got {args.max_archive_mib:g}")
    return replay_options_from_args(args)


def run(args: argparse.Namespace) -> int:
    options = check_replay_arguments(args)  # bad input fails before any work is done
    # The figure processes start next: their imports overlap the planning and the replays.
    with (contextlib.nullcontext() if args.no_figures else FigureWriter()) as figures:
        return _run(args, options, figures)


def _run(args: argparse.Namespace, options, figures: FigureWriter | None) -> int:
    show = not args.quiet
    plans = plans_from_files(args) if args.plan else None
    if plans:
        options = replay_options_from_args(args, plans)  # the time step the plans carry
    problem = plan_options = None
    if plans is None:
        problem, plan_options = problem_from_args(args), options_from_args(args)
    for T in [p.problem.T for p in plans] if plans else [problem.T]:
        options.steps_for(T)  # a time step that does not fit the horizon fails here too
    # the limits each replay is audited against, checked before any work
    audited = ([robot_limits(args, p.problem, options, p.constraints) for p in plans] if plans
               else [robot_limits(args, problem, options, None)])
    out = prepare_output_folder(args.out)
    with RunManifest(out, "simulate") as manifest:
        if plans is None:
            plans = planned(args, problem, plan_options, manifest, show_progress=show,
                            figures=figures)
            audited = audited * len(plans)
        replays = replay_all(plans, options, out, manifest, show=show)
        metrics = [{**rp.metrics(), "label": p.label, "inverse": p.inverse,
                    "plan_status": p.status, "plan_error": p.error, "plan_file": p.source,
                    "constraints": audit_replay(p, rp, mj_model, limits, options)}
                   for p, rp, (mj_model, limits) in zip(plans, replays, audited, strict=True)]
        data = {"problem": plans[0].problem.to_dict(), "replay": {
            "mode": options.mode, "timestep": options.timestep,
            "integrator": options.integrator, "a1": options.a1, "a2": options.a2,
            "kp": options.kp, "kd": options.kd, "constraints": options.constraints},
            "target_tol": args.target_tol, "results": metrics}
        manifest.add(write_json(out / "validation.json", data))
        if figures is not None:
            from gljmpa.validation.base_state import ee_part

            submit_validation_figures(figures, replays, out, target=ee_part(
                replays[0].spatial, plans[0].problem.y_d))
            manifest.add(*figures.finish())
    unconverged = [m["label"] for m in metrics if m["plan_status"] != "converged"]
    missed = [m["label"] for m in metrics
              if max(m["target_phi_error"], m["target_ee_error"]) > args.target_tol]
    if args.json:
        strict_json.dump(data, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        momentum = (f"L = ({', '.join(f'{v:g}' for v in replays[0].a3)}), p = ({options.a1:g}, "
                    f"{options.a2:g}, 0)" if replays[0].spatial else
                    f"a3 = {replays[0].a3:g}, (a1, a2) = ({options.a1:g}, {options.a2:g})")
        print(f"MuJoCo replay ({options.mode}): {options.integrator}, time step "
              f"{options.timestep:g} s, {momentum}")
        print(validation_table(metrics))
        audits = [m["constraints"] for m in metrics]
        if any(audit_shown(a) for a in audits):
            print(f"Constraints in MuJoCo (contacts, joint and force limits "
                  f"{'on' if options.constraints == 'auto' else 'off'}):")
            print(constraint_table(metrics))
        print(wrote_line(out, manifest.files))
    if missed:
        print(f"gljmpa: the replays of {', '.join(missed)} end farther than --target-tol "
              f"{args.target_tol:g} from the target", file=sys.stderr)
    if unconverged and args.require_converged:
        print(f"gljmpa: not converged: {', '.join(unconverged)} (--no-require-converged "
              "replays such plans without failing)", file=sys.stderr)
    violated = False
    for m in metrics:
        audit = m["constraints"]
        note = "" if audit["enforced"] else f" (not enforced: {audit['unenforced_because']})"
        for line in audit["violations"]:
            print(f"gljmpa: {m['label']}: {line}{note}", file=sys.stderr)
        violated = violated or (audit["enforced"] and bool(audit["violations"]))
    return 1 if missed or violated or (unconverged and args.require_converged) else 0


def audit_replay(plan: PlanToReplay, replay, mj_model, limits, options) -> dict:
    """The constraints' audit of one replay (:func:`~gljmpa.validation.constraint_audit.
    audit_constraints`), with whether its violations fail the run: not when the replay or the
    plan was made without constraints (``--constraints none``, the plan file's mode)."""
    from gljmpa.validation.constraint_audit import audit_constraints

    audit = audit_constraints(mj_model, plan.problem.system.model, replay, limits)
    because = ("the replay's --constraints none" if options.constraints == "none" else
               "the plan was made with --constraints none"
               if (plan.constraints or {}).get("mode", "auto") == "none" else None)
    return {**audit, "enforced": because is None, "unenforced_because": because}
