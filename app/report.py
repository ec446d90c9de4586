"""Text and JSON reports: the planning table, the validation and constraints tables, the JSON
summary."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gljmpa.planner.result import PlanResult

_PLAN_COLUMNS = ("inverse", "status", "iterations", "sweeps", "error", "length", "time [s]")
_VALIDATION_COLUMNS = ("plan", "converged", "phi err T", "max |dphi|", "ee err T", "max |dee|",
                       "joint err", "|phi - phi_d|", "|ee - ee_d|", "|L - a3|", "|p - a|",
                       "wall [s]")


def counted(count: int, noun: str, plural: str | None = None) -> str:
    """``1 replay``, ``2 replays``: a count with its noun in the number it takes."""
    if count != 1:
        noun = plural or noun + ("es" if noun.endswith("s") else "s")
    return f"{count} {noun}"


def text_table(columns, rows, *, left: int = 1,
               right: Callable[[int, str], bool] | None = None) -> str:
    """Columns padded to their widest cell, a rule under the header. The first ``left`` columns
    are left-aligned, the rest right-aligned; or ``right(i, cell)`` decides per cell."""
    widths = [max(len(c), *(len(row[i]) for row in rows)) if rows else len(c)
              for i, c in enumerate(columns)]
    right = right or (lambda i, cell: i >= left)

    def line(cells) -> str:
        return "  ".join(cell.rjust(w) if right(i, cell) else cell.ljust(w)
                         for i, (cell, w) in enumerate(zip(cells, widths, strict=True)))

    return "\n".join([line(columns), "  ".join("-" * w for w in widths), *map(line, rows)])


def results_table(results: list[PlanResult]) -> str:
    """The results table: inverse, status, iterations, sweeps, final ‖e‖, trajectory length
    ∫‖x'‖dt; with a null-space descent the objective's value and the norm of its projected
    gradient ‖g‖; the IK branch the plan ends in (and the start it came from) where known."""
    objective = next((r.objective for r in results if r.objective is not None), None)
    branches = any(r.branch is not None for r in results)
    starts = any(r.start is not None for r in results)
    columns = list(_PLAN_COLUMNS[:-1])
    if objective is not None:
        columns += ["objective", "|g|"]
    columns += ["branch"] * branches + ["start"] * starts + [_PLAN_COLUMNS[-1]]
    rows = []
    for r in results:
        row = [r.inverse, r.status.value, str(r.iterations), str(r.sweeps),
               f"{r.error_norm:.3e}", f"{r.length:.6f}"]
        if objective is not None:
            row += ["-" if r.objective_value is None else f"{r.objective_value:.6f}",
                    "-" if r.projected_gradient is None else f"{r.projected_gradient:.1e}"]
        row += [r.branch or "-"] * branches + [r.start or "-"] * starts
        rows.append((*row, f"{r.wall_time:.2f}"))
    text_columns = {0, 1} | {i for i, c in enumerate(columns) if c in ("branch", "start")}
    return text_table(columns, rows, right=lambda i, cell: i not in text_columns)


def method_line(results: list[PlanResult], gamma: float) -> str:
    """Which GLJMPA answer the results are: the flow's limit or the iteration with its γ, and
    the null-space descent that followed."""
    method = ("the flow's limit (12)" if results and results[0].method == "flow"
              else f"iteration (13), γ = {gamma:g}")
    descent = next((r.descent for r in results if r.descent is not None), None)
    if descent is not None:
        method += f", then null-space descent of the {descent.objective}"
    return method


def problem_line(problem) -> str:
    """The problem in one line: its name, target, horizon and the robot's momentum."""
    model = problem.system.model
    about = f", {model.describe()}" if model is not None else ""
    return f"{problem.name}: y_d = {problem.y_d.tolist()}, T = {problem.T:g} s{about}"


def plan_report(problem, options, results: list[PlanResult]) -> str:
    """The problem in one line, then the results table (and the constraints' figures)."""
    return (f"{problem_line(problem)}, {method_line(results, options.gamma)}\n"
            + results_table(results) + constraints_lines(results))


def _figure(value, unit: str, digits: str = ".4g") -> str:
    return "-" if value is None else f"{value:{digits}}{unit}"


def _torque_figure(c: dict) -> str:
    """", |tau|/limit R (joint J)" where the plan's torques, planned within their limits,
    were checked against them by MuJoCo's inverse dynamics."""
    if "max_torque_ratio" not in c:
        return ""
    if c.get("max_torque_joint") is None:
        return ", torques: no torque limits to check"
    return f", |tau|/limit {_figure(c['max_torque_ratio'], '')} ({c['max_torque_joint']})"


def constraints_lines(results: list[PlanResult]) -> str:
    """Per plan with constraints: the smallest joint margin, the largest |rate|/limit, the
    smallest clearance (on the check's instants), and each violation or the verdict."""
    lines = []
    for r in results:
        c = r.constraints
        if c is None:
            continue
        verdict = "all met" if c["admissible"] and not c["violations"] else "VIOLATED"
        lines.append(f"{r.inverse}: constraints {verdict} on {c['instants']} instants: joint "
                     f"margin {_figure(c['joint_margin'], ' rad')}, |rate|/limit "
                     f"{_figure(c['max_rate_ratio'], '')}, clearance "
                     f"{_figure(c['min_clearance'], ' m')}"
                     + (f" (required {c['clearance']:g} m)" if c["clearance"] else "")
                     + _torque_figure(c))
        lines += [f"  violated: {v}" for v in c["violations"]]
        if c["status"] not in ("met",):
            lines.append(f"  {c['status']}: {c['detail']}")
    return "".join("\n" + line for line in lines)


def validation_table(metrics: list[dict]) -> str:
    """Per replay: whether the plan converged; MuJoCo against the planner (errors at T, largest
    deviations, joint tracking) and against the target y_d; momentum drift; wall time."""
    rows = [(m.get("label", m["inverse"]),
             "yes" if m.get("plan_status", "converged") == "converged" else "NO",
             *(f"{m[k]:.2e}" for k in (
                 "phi_error", "max_phi_deviation", "ee_error", "max_ee_deviation",
                 "joint_tracking_error", "target_phi_error", "target_ee_error",
                 "angular_momentum_drift", "linear_momentum_drift")),
             f"{m['wall_time']:.2f}") for m in metrics]
    return text_table(_VALIDATION_COLUMNS, rows, left=2)


_CONSTRAINT_COLUMNS = ("plan", "min clearance [m]", "between", "at t [s]", "joint margin [rad]",
                       "|rate|/limit", "|tau|/limit", "asked/limit", "contact steps",
                       "first contact [s]")


def audit_shown(audit: dict) -> bool:
    """Whether a replay's constraints' audit has anything to show (a limit, or a contact)."""
    keys = ("min_clearance", "joint_margin", "max_rate_ratio", "max_torque_ratio",
            "max_commanded_torque_ratio")
    contacts = audit.get("contacts") or {}
    return any(audit.get(k) is not None for k in keys) or bool(contacts.get("steps"))


def constraint_table(metrics: list[dict]) -> str:
    """Per replay, its constraints' audit (``metrics[i]["constraints"]``): the minimum
    clearance, its pair and time; the smallest joint-limit margin; the largest rate and torque
    (applied, asked) over their limits; the steps with contacts and the first one ("-": no
    such limit)."""
    def number(value, spec: str) -> str:
        return "-" if value is None else format(value, spec)

    rows = []
    for m in metrics:
        a = m["constraints"]
        contacts = a.get("contacts") or {}
        rows.append((m.get("label", m["inverse"]), number(a["min_clearance"], ".4f"),
                     "-" if a["min_clearance_pair"] is None else "/".join(a["min_clearance_pair"]),
                     number(a["min_clearance_time"], ".2f"), number(a["joint_margin"], ".4f"),
                     number(a["max_rate_ratio"], ".3f"), number(a["max_torque_ratio"], ".3f"),
                     number(a["max_commanded_torque_ratio"], ".3f"),
                     str(contacts.get("steps", "-")),
                     number(contacts.get("first_time"), ".2f")))
    return text_table(_CONSTRAINT_COLUMNS, rows, right=lambda i, cell: i not in (0, 2))


def wrote_line(folder, files: list[str]) -> str:
    """``wrote out/: summary.json, plan_{GLJI_AB,JP}.npz, …, manifest.json``: every file a run
    committed (its manifest's list, in the order written, then the manifest), those of one
    kind (``plan_*.npz``) in braces."""
    groups: dict[tuple[str, str | None], list[str]] = {}
    for name in [*files, "manifest.json"]:
        head, sep, rest = name.partition("_")
        stem, dot, suffix = rest.rpartition(".")
        key = (head, suffix) if sep and dot and "/" not in name else (name, None)
        groups.setdefault(key, []).append(stem)
    names = [head if suffix is None else f"{head}_{stems[0]}.{suffix}" if len(stems) == 1
             else f"{head}_{{{','.join(stems)}}}.{suffix}"
             for (head, suffix), stems in groups.items()]
    return f"wrote {folder}/: {', '.join(names)}"


def summary(problem, options, results: list[PlanResult]) -> dict:
    """The JSON summary: ``{"problem": …, "options": …, "results": […]}``."""
    return {
        "problem": problem.to_dict(),
        "options": {k: getattr(options, k) for k in options.__dataclass_fields__},
        "results": [r.to_dict() for r in results],
    }
