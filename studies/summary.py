"""The verdict of a study on the paper's conjecture: is GLJI(AB) the shortest?

Cases are compared within a **comparison**: the same problem (target, x0, a3, T, basis),
method (and γ), objective of the null-space descent (or none) and initial guess, so that only
the weighting differs. In each comparison where GLJI(AB) converged, its rank (1 = shortest) is
counted among the converged Table I inverses and among all converged weightings (named, sampled
and families); lengths within a relative 1e-9 tie (1e-5 after a descent, whose minima are
reached to the feasibility tolerance). Its length over the optimizer's best for the problem
(over both IK branches, and in the branch GLJI(AB) reached) measures how far from the shortest
trajectory it is; the number of distinct lengths the Table I inverses end with says whether the
choice of inverse changes which minimum is reached.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Mapping

from gljmpa.planner.weights import TABLE_I

from .table import cell_number as _number

AB = "GLJI_AB"
TIE_RTOL = 1e-9
#: Plans that went on to a local minimum of their objective (null-space descent) reach it to
#: within the feasibility tolerance, which moves the length by about 1e-6 relative: lengths this
#: close are one minimum.
DESCENT_TIE_RTOL = 1e-5


def _stats(values: list[float]) -> dict | None:
    values = [v for v in values if math.isfinite(v)]
    if not values:
        return None
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "count": len(values)}


def _rank(length: float, others: Iterable[float], rtol: float = TIE_RTOL) -> int:
    return 1 + sum(1 for o in others if o < length * (1 - rtol))


def comparisons(rows: Iterable[Mapping]) -> dict[tuple, list[Mapping]]:
    """Converged cases grouped by (problem, method, γ, objective, guess)."""
    groups: dict[tuple, list[Mapping]] = {}
    for row in rows:
        key = (row["problem_key"], row["method"], str(row.get("gamma") or ""),
               row.get("objective") or "none", row["guess"])
        groups.setdefault(key, [])
        if row.get("plan_status") == "converged" and math.isfinite(_number(row.get("length"))):
            groups[key].append(row)
    return groups


def _distinct(lengths: Iterable[float], rtol: float) -> int:
    """How many different values ``lengths`` hold, values within ``rtol`` of the smallest of a
    group being one (one local minimum reached twice)."""
    count, representative = 0, -math.inf
    for length in sorted(lengths):
        if length > representative * (1 + rtol):  # the first one exceeds −inf
            count, representative = count + 1, length
    return count


def _verdict(per_comparison: list[dict], ab_missing: int) -> dict:
    n = len(per_comparison)

    def fraction(predicate) -> float | None:
        return sum(1 for c in per_comparison if predicate(c)) / n if n else None

    return {
        "comparisons": n,
        "comparisons_without_converged_ab": ab_missing,
        "ab_shortest_among_named": fraction(lambda c: c["rank_named"] == 1),
        "ab_shortest_among_all": fraction(lambda c: c["rank_all"] == 1),
        "ab_rank_named": _stats([c["rank_named"] for c in per_comparison]),
        "ab_rank_all": _stats([c["rank_all"] for c in per_comparison]),
        "ab_over_opt": _stats([c["ab_over_opt"] for c in per_comparison]),
        "ab_over_same_branch_opt": _stats([c["ab_over_same_branch_opt"]
                                           for c in per_comparison]),
        "ab_in_optimal_branch": fraction(lambda c: c["ab_branch"] == c["opt_branch"]),
        "named_reach_one_minimum": fraction(lambda c: c["distinct_minima_named"] == 1),
        "distinct_minima_named": _stats([c["distinct_minima_named"] for c in per_comparison]),
    }


def _named(records: list[dict], studied: set) -> dict:
    """Per Table I inverse: how often it is the shortest of them, its ratios to the optimum."""
    return {name: {
        "shortest_among_named": sum(r["won"] for r in records if r["name"] == name),
        "length_over_opt": _stats([r["over_opt"] for r in records if r["name"] == name]),
        "length_over_same_branch_opt": _stats([r["over_same"] for r in records
                                               if r["name"] == name]),
    } for name in TABLE_I if name in studied}


def summarize(rows: list[Mapping]) -> dict:
    """Counts, ranks and ratios answering the conjecture (module docstring), JSON-able: over
    every comparison (``verdict``, ``named``), and per setting of objective and initial guess
    (``by_setting``, keyed ``"<objective>/<guess>"``)."""
    statuses: dict[str, int] = {}
    for row in rows:
        status = row.get("plan_status") or (row.get("status") or "missing")
        statuses[status] = statuses.get(status, 0) + 1
    per_comparison: list[dict] = []
    records: list[dict] = []  # one per converged Table I case
    missing: dict[str, int] = {}
    for (problem, method, gamma, objective, guess), members in comparisons(rows).items():
        setting = f"{objective}/{guess}"
        tie = TIE_RTOL if objective == "none" else DESCENT_TIE_RTOL
        lengths = {r["weighting_name"]: _number(r["length"]) for r in members}
        named = {k: v for k, v in lengths.items() if k in TABLE_I}
        shortest = min(named.values()) if named else math.nan
        for r in members:
            if r["weighting_name"] in TABLE_I:
                records.append({
                    "setting": setting, "name": r["weighting_name"],
                    "won": named[r["weighting_name"]] <= shortest * (1 + tie),
                    "over_opt": _number(r.get("length_over_opt")),
                    "over_same": _number(r.get("length_over_same_branch_opt"))})
        ab = next((r for r in members if r["weighting_name"] == AB), None)
        if ab is None:
            missing[setting] = missing.get(setting, 0) + 1
            continue
        length = _number(ab["length"])
        best_named = min(named.items(), key=lambda kv: kv[1])
        best_all = min(lengths.items(), key=lambda kv: kv[1])
        per_comparison.append({
            "problem_key": problem, "method": method, "gamma": gamma or None,
            "objective": objective, "guess": guess, "setting": setting,
            "target": [_number(ab["target_phi"]), _number(ab["target_x"]),
                       _number(ab["target_y"])],
            "ab_length": length, "ab_branch": ab.get("branch"),
            "rank_named": _rank(length, [v for k, v in named.items() if k != AB], tie),
            "of_named": len(named),
            "rank_all": _rank(length, [v for k, v in lengths.items() if k != AB], tie),
            "of_all": len(lengths),
            "distinct_minima_named": _distinct(named.values(), tie),
            "shortest_named": best_named[0], "shortest_all": best_all[0],
            "shortest_all_length": best_all[1],
            "ab_over_opt": _number(ab.get("length_over_opt")),
            "ab_over_same_branch_opt": _number(ab.get("length_over_same_branch_opt")),
            "opt_branch": ab.get("opt_branch"),
        })
    studied = {row.get("weighting_name") for row in rows}  # a robot's study may have fewer
    settings = dict.fromkeys([c["setting"] for c in per_comparison] + list(missing))
    return {
        "verdict": _verdict(per_comparison, sum(missing.values())),
        "statuses": statuses,
        "named": _named(records, studied),
        "by_setting": {
            setting: {"verdict": _verdict([c for c in per_comparison
                                           if c["setting"] == setting],
                                          missing.get(setting, 0)),
                      "named": _named([r for r in records if r["setting"] == setting],
                                      studied)}
            for setting in settings},
        "per_comparison": per_comparison,
    }


def format_summary(summary: dict) -> str:
    """A few lines for the terminal."""
    v = summary["verdict"]
    lines = ["cases by status: " + ", ".join(f"{k} {c}" for k, c in
                                              sorted(summary["statuses"].items()))]
    if not v["comparisons"]:
        lines.append("no comparison with a converged GLJI(AB) plan")
        return "\n".join(lines)

    def pct(x) -> str:
        return "n/a" if x is None else f"{100 * x:.0f} %"

    lines.append(f"GLJI(AB) is the shortest of the Table I inverses in "
                 f"{pct(v['ab_shortest_among_named'])} of {v['comparisons']} comparisons, "
                 f"of all weightings in {pct(v['ab_shortest_among_all'])}")
    rank = v["ab_rank_all"]
    if rank:
        lines.append(f"its rank among all weightings: median {rank['median']:g} "
                     f"(best {rank['min']:g}, worst {rank['max']:g})")
    ratio = v["ab_over_opt"]
    if ratio:
        lines.append(f"its length over the optimizer's shortest: median {ratio['median']:.3f} "
                     f"(min {ratio['min']:.3f}, max {ratio['max']:.3f}); in the optimizer's "
                     f"branch in {pct(v['ab_in_optimal_branch'])}")
    wins = ", ".join(f"{k} {d['shortest_among_named']}" for k, d in summary["named"].items())
    lines.append(f"shortest among Table I, by inverse: {wins}")
    settings = summary.get("by_setting", {})
    if len(settings) > 1:
        lines.append("by objective/guess: GLJI(AB) over the optimizer's shortest (median; in "
                     "the branch it reached), and how often the Table I inverses reach one "
                     "minimum")
        for name, setting in settings.items():
            sv = setting["verdict"]
            if not sv["comparisons"]:
                continue
            over, same = sv["ab_over_opt"], sv["ab_over_same_branch_opt"]
            lines.append(f"  {name}: {over['median']:.3f} (in its branch "
                         f"{same['median']:.3f}), one minimum in "
                         f"{pct(sv['named_reach_one_minimum'])} of {sv['comparisons']}"
                         if over and same else f"  {name}: {sv['comparisons']} comparisons")
    return "\n".join(lines)
