"""Text and JSON reports of a set of plans."""

from __future__ import annotations

from .result import PlanResult

_COLUMNS = ("inverse", "status", "iterations", "sweeps", "error", "length", "time [s]")


def results_table(results: list[PlanResult]) -> str:
    """The results table: inverse, status, iterations, final ‖e‖, trajectory length ∫‖x'‖dt."""
    rows = [
        (r.inverse, r.status.value, str(r.iterations), str(r.sweeps), f"{r.error_norm:.3e}",
         f"{r.length:.6f}", f"{r.wall_time:.2f}")
        for r in results
    ]
    widths = [max(len(c), *(len(row[i]) for row in rows)) for i, c in enumerate(_COLUMNS)]
    lines = ["  ".join(c.ljust(w) if i < 2 else c.rjust(w)
                       for i, (c, w) in enumerate(zip(_COLUMNS, widths, strict=True)))]
    lines.append("  ".join("-" * w for w in widths))
    for row in rows:
        lines.append("  ".join(cell.ljust(w) if i < 2 else cell.rjust(w)
                               for i, (cell, w) in enumerate(zip(row, widths, strict=True))))
    return "\n".join(lines)


def summary(problem, options, results: list[PlanResult]) -> dict:
    """The JSON summary: ``{"problem": …, "options": …, "results": […]}``."""
    return {
        "problem": problem.to_dict(),
        "options": {k: getattr(options, k) for k in options.__dataclass_fields__},
        "results": [r.to_dict() for r in results],
    }
