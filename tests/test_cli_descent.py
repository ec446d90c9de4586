"""The command line of the null-space descent and the end branch: `gljmpa plan --objective`,
`--end-branch`, their report, and their errors on bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_checks import one_error_line

from gljmpa.app.cli import main
from gljmpa.models import paper_problem
from gljmpa.models.src_ik import branch_of, ik_solutions, nearest_lift
from gljmpa.planner.io import load_plan


def _json_run(tmp_path, capsys, *argv):
    code = main(["plan", "--out", str(tmp_path), "--json", "--quiet", "--no-figures", *argv])
    captured = capsys.readouterr()
    return code, json.loads(captured.out) if captured.out else None, captured.err


def test_objective_json_fields_and_history(tmp_path, capsys):
    code, data, err = _json_run(tmp_path, capsys, "--inverse", "GLJI_AB", "--objective",
                                "length")
    assert code == 0, err
    (entry,) = data["results"]
    assert entry["status"] == "converged" and entry["error"] <= 1e-6
    assert entry["objective"] == "length" and entry["projected_gradient"] <= 1e-6
    # the length stays ∫‖x'‖dt of the final trajectory: recompute it from the saved samples
    saved = load_plan(tmp_path / "plan_GLJI_AB.npz")
    speeds = np.linalg.norm(np.gradient(saved["x"], saved["t"], axis=0), axis=1)
    assert entry["objective_value"] == entry["length"]
    assert np.trapezoid(speeds, saved["t"]) == pytest.approx(entry["length"], rel=1e-3)
    assert entry["branch"] == branch_of(saved["x"][-1])
    # the history: projected gradients of the descent's iterates, the plain solution first
    projected = saved["history_projected_gradient"]
    start = saved["history_error_norm"].size - projected.size
    assert 0 < start < entry["iterations"] and np.all(np.isfinite(projected))
    assert projected[-1] == pytest.approx(entry["projected_gradient"])
    assert saved["history_error_norm"][start] <= 1e-6  # it starts once ‖e‖ <= tol
    assert saved["history_length"][-1] < saved["history_length"][start]
    descent = entry["descent"]
    assert descent["status"] == "converged" and descent["iterations"] == projected.size - 1
    assert descent["start_value"] > entry["objective_value"]


def test_plain_plan_reports_no_objective(tmp_path, capsys):
    code, data, err = _json_run(tmp_path, capsys, "--inverse", "JP")
    assert code == 0, err
    (entry,) = data["results"]
    assert entry["objective"] is None and entry["objective_value"] is None
    assert entry["projected_gradient"] is None
    # the paper's problem ends elbow-down (sin θ2 > 0 at x(T))
    assert entry["branch"] == "elbow-down" and np.sin(entry["x_T"][2]) > 0


def test_end_branch_auto_table(tmp_path, capsys):
    # two threads whatever the machine: the first batch is the two nearest lifts (the two
    # smallest bounds, 2.00 and 2.94); every other end state's bound (>= 4.68) is above the
    # elbow-up plan's length (< 1.1 × 2.94), so the rest are pruned and the winner is decided
    # by those two plans, outcomes that stay the same under 1e-7 relative perturbations of λ0
    # (checked when this test was written). With one batch per core, a machine with more
    # cores would also plan far windings, whose branch can turn on round-off.
    code = main(["plan", "--inverse", "GLJI_AB", "--objective", "length", "--end-branch",
                 "auto", "--workers", "2", "--out", str(tmp_path), "--quiet", "--no-figures"])
    text = capsys.readouterr().out
    assert code == 0
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("inverse"))
    for column in ("objective", "|g|", "branch", "start"):
        assert column in header
    row = next(line for line in lines if line.startswith("GLJI_AB"))
    assert "converged" in row and "elbow-up" in row
    # the straight-line distance to the nearest elbow-up end state bounds the length below
    problem = paper_problem()
    x_end = nearest_lift(problem.x0, ik_solutions(problem.y_d)["elbow-up"])
    length = float(row.split()[5])
    assert length >= np.linalg.norm(x_end - problem.x0)
    # then every start: where it aimed, its status, where it ended, and whether it counted
    at = lines.index("starts of the end-branch search:")
    assert lines[at + 1].split() == ["inverse", "start", "aimed", "at", "status", "ended", "in",
                                     "score", "counted", "note"]
    rows = [line.split("  ") for line in lines[at + 3:at + 3 + 18]]
    assert all(r[0] == "GLJI_AB" for r in rows)
    cells = [[c.strip() for c in r if c.strip()] for r in rows]
    assert sum(c[-1] == "kept" for c in cells) == 1
    for c in cells:
        assert c[2] == c[1].split(" ")[0]  # the branch the start aimed at
        if c[3] == "pruned":
            assert c[4:6] == ["-", "-"] and c[6] == "no"
        else:
            assert c[4] in ("elbow-up", "elbow-down")


@pytest.mark.parametrize("choice, count", [
    ("auto", 18),  # 2 branches × 3 × 3 windings
    ("elbow-up", 9),  # that branch's 3 × 3 windings
])
def test_end_branch_search_json_lists_every_start(tmp_path, capsys, choice, count):
    code, data, err = _json_run(tmp_path, capsys, "--inverse", "JP", "--objective", "length",
                                "--end-branch", choice)
    assert code == 0, err
    (entry,) = data["results"]
    starts = entry["starts"]
    assert len(starts) == count
    for start in starts:  # the branch each aimed at, and (when planned) the one it ended in
        assert start["aim"] == start["label"].split(" ")[0]
        assert (start["branch"] is None) == (start["status"] == "pruned")
    if choice != "auto":
        assert all(s["label"].startswith(choice) for s in starts)
        assert entry["branch"] == choice
    # only converged plans that end in the branch asked for count (any branch for auto)
    for start in starts:
        assert start["counted"] == (start["status"] == "converged"
                                    and (choice == "auto" or start["branch"] == choice))
    best = entry["objective_value"]
    for start in starts:
        if start["status"] == "pruned":
            assert start["bound"] >= best
        elif start["counted"]:
            assert start["score"] >= best * (1 - 1e-12)
    assert entry["start"] in {s["label"] for s in starts if s["counted"]}
    assert entry["branch"] == branch_of(np.array(entry["x_T"]))


def test_end_branch_elbow_up_ends_there(tmp_path, capsys):
    code, data, err = _json_run(tmp_path, capsys, "--inverse", "GLJI_AB", "--end-branch",
                                "elbow-up", "--windings", "0")
    assert code == 0, err
    (entry,) = data["results"]
    assert entry["branch"] == "elbow-up" and np.sin(entry["x_T"][2]) < 0
    assert entry["start"] == "elbow-up" and "starts" not in entry  # one start, no search


@pytest.mark.parametrize("argv, message", [
    (["--eta", "-1"], "must be > 0"),
    (["--eta", "nan"], "not a finite number"),
    (["--eta", "0"], "must be > 0"),
    (["--objective-tol", "0"], "must be > 0"),
    (["--objective", "speed"], "invalid choice"),
    (["--end-branch", "auto", "--windings", "4"], "from 0 to 3, got 4"),
    (["--end-branch", "auto", "--windings=-1"], "from 0 to 3, got -1"),
    (["--end-branch", "auto", "--windings", "one"], "'one' is not a whole number"),
])
def test_bad_descent_options_stop_argparse(capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--objective", "length", *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--end-branch", "elbow-sideways"], "has no branch 'elbow-sideways'"),
    (["--model", "ssrms", "--end-branch", "auto"], "no known inverse-kinematics branches"),
    (["--max-descent", "0"], "max_descent must be an integer >= 1"),
    (["--windings", "1"], "--windings applies with --end-branch"),
    (["--end-branch", "nearest", "--windings", "1"], "does not apply to --end-branch nearest"),
])
def test_bad_end_branch_is_one_line_before_work(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    code = main(["plan", "--objective", "length", "--out", str(out), "--quiet", *argv])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2 and message in err
    assert not out.exists(), "nothing may be written for bad input"


def test_optimal_keeps_its_own_objective():
    """`gljmpa optimal --objective` is the optimizer's; the GLJMPA plans it compares with stay
    plain (the parser has no descent options for it)."""
    from gljmpa.app.arguments import options_from_args
    from gljmpa.app.cli import build_parser

    args = build_parser().parse_args(["optimal", "--objective", "energy"])
    assert args.objective == "energy" and not hasattr(args, "descent_objective")
    args.inverse = ["JP"]
    assert options_from_args(args).objective is None
    planned = build_parser().parse_args(["plan", "--objective", "energy"])
    assert options_from_args(planned).objective == "energy"
