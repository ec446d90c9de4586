"""The command line: `gljmpa plan` outputs, and its errors on bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gljmpa.app.cli import main
from gljmpa.planner.io import load_plan


def test_plan_json_summary_and_files(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["plan", "--inverse", "GLJI_AB,JP", "--out", str(out), "--json", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    data = json.loads(captured.out)
    assert set(data) >= {"problem", "results"}
    # The paper's problem, Sec. V.
    assert data["problem"]["y_d"] == [0.0, 0.6, 0.0]
    assert data["problem"]["x0"] == pytest.approx([0.0, 0.0, np.pi / 8])
    assert data["problem"]["T"] == 20.0
    assert [r["inverse"] for r in data["results"]] == ["GLJI_AB", "JP"]
    for entry in data["results"]:
        assert entry["status"] == "converged"
        assert entry["error"] <= 1e-6
        assert len(entry["lambda"]) == 10
        assert entry["length"] > 0 and entry["iterations"] > 0
    assert json.loads((out / "summary.json").read_text()) == data
    for name in ("fig3_controls", "fig4_states", "fig5_length", "fig6_end_effector"):
        png = (out / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    saved = load_plan(out / "plan_GLJI_AB.npz")
    # y(T) of the saved trajectory is the target (independent of the reported error).
    assert np.allclose(saved["y"][-1], [0.0, 0.6, 0.0], atol=1e-6)
    assert saved["x"].shape == (saved["t"].size, 3) and saved["u"].shape == (saved["t"].size, 2)
    assert saved["history_error_norm"].size == data["results"][0]["iterations"] + 1
    assert not list(out.glob("*.tmp")), "temporary files left behind"


def test_plan_table_output(tmp_path, capsys):
    code = main(["plan", "--inverse", "GLJI_AB", "--out", str(tmp_path), "--quiet",
                 "--no-figures"])
    text = capsys.readouterr().out
    assert code == 0
    header = next(line for line in text.splitlines() if line.startswith("inverse"))
    for column in ("status", "iterations", "error", "length"):
        assert column in header
    assert any(line.startswith("GLJI_AB") and "converged" in line for line in text.splitlines())


def test_unknown_inverse_is_rejected(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--inverse", "NOPE"])
    assert exc.value.code == 2
    assert "unknown inverse 'NOPE'" in capsys.readouterr().err


def test_unreachable_target_gives_reach(tmp_path, capsys):
    code = main(["plan", "--target", "0", "2", "0", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "outside the arm's reach" in err and "[0.019, 1.219]" in err
    assert not any(tmp_path.iterdir()), "nothing may be written for a rejected target"


@pytest.mark.parametrize("argv, message", [
    (["--gamma", "0"], "gamma must be > 0"),
    (["--gamma", "1.5"], "gamma must be <= 1"),
    (["--tol", "-1"], "tol must be > 0"),
    (["--harmonics", "-1"], "harmonics must be >= 0"),
    (["--horizon", "0"], "horizon T must be positive"),
])
def test_bad_options_are_errors(tmp_path, capsys, argv, message):
    code = main(["plan", "--out", str(tmp_path), "--quiet", *argv])
    assert code == 2
    assert message in capsys.readouterr().err


def test_non_numeric_target(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--target", "0", "nan", "0"])
    assert "not a finite number" in capsys.readouterr().err


def test_plan_method_flow_json(tmp_path, capsys):
    code = main(["plan", "--method", "flow", "--inverse", "GLJI_AB", "--out", str(tmp_path),
                 "--json", "--quiet", "--no-figures"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    (entry,) = data["results"]
    assert entry["method"] == "flow" and entry["status"] == "converged"
    assert entry["error"] <= 1e-10 and entry["max_defect"] >= 0.0


def test_harmonics_zero_is_rejected_before_planning(tmp_path, capsys):
    code = main(["plan", "--harmonics", "0", "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("gljmpa: error: the basis is too small") and err.count("\n") == 1
    assert not (tmp_path / "run").exists()  # nothing was planned or written
