"""Strict JSON (issue 24, item 5): every JSON file and ``--json`` output parses with a strict
parser; a number that is not finite is ``null``, and the object that held it says so.

The strict parser is the standard library's with ``parse_constant`` refusing the three bare
tokens Python's json writes for non-finite floats (RFC 8259 has none of them).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import gljmpa.app.plan_command as plan_command
from gljmpa.app.cli import main
from gljmpa.planner.atomic import write_json
from gljmpa.planner.io import json_header
from gljmpa.studies.table import format_value

#: The quick plan of these tests: the paper's problem over T = 2 s.
QUICK = ["--inverse", "GLJI_AB", "--horizon", "2", "--quiet", "--no-figures"]


def strict_loads(text: str):
    """JSON parsed strictly: a bare NaN, Infinity or -Infinity fails."""
    def refuse(token: str):
        raise AssertionError(f"not strict JSON: bare {token}")

    return json.loads(text, parse_constant=refuse)


def test_non_finite_numbers_are_written_as_null_and_named(tmp_path):
    data = {"status": "diverged", "error": math.nan, "length": math.inf, "energy": -math.inf,
            "gamma": np.float32(0.5), "iterations": np.int64(7), "ok": np.bool_(False),
            "lambda": np.array([1.0, np.nan, 2.0, np.inf]), "pair": (0.25, math.nan),
            "nested": {"drift": np.float64(np.nan), "fine": 3.0},
            "runs": [{"phi": math.inf}, {"phi": 1.5}]}
    path = write_json(tmp_path / "result.json", data)
    back = strict_loads(path.read_text(encoding="utf-8"))
    assert back["status"] == "diverged"
    assert (back["error"], back["length"], back["energy"]) == (None, None, None)
    assert back["gamma"] == 0.5 and back["iterations"] == 7 and back["ok"] is False
    assert back["lambda"] == [1.0, None, 2.0, None] and back["pair"] == [0.25, None]
    assert back["non_finite"] == {
        "error": "NaN", "length": "Infinity", "energy": "-Infinity",
        "lambda": "2 of 4 entries not finite (1 Infinity, 1 NaN), written as null",
        "pair": "1 of 2 entries not finite (1 NaN), written as null"}
    assert back["nested"] == {"drift": None, "fine": 3.0, "non_finite": {"drift": "NaN"}}
    assert back["runs"] == [{"phi": None, "non_finite": {"phi": "Infinity"}}, {"phi": 1.5}]


def test_finite_values_are_written_unchanged(tmp_path):
    """Nothing finite changes: the strict writer's text parses to what json.dumps's does."""
    data = {"x": [0.1 + 0.2, 1e-300, -2.5e17], "n": 3, "s": "φ", "none": None, "d": {"k": [1]}}
    path = write_json(tmp_path / "finite.json", data)
    assert strict_loads(path.read_text(encoding="utf-8")) == json.loads(json.dumps(data))


def test_a_table_cell_holding_a_list_is_strict_json():
    """studies/table.py wrote list cells with allow_nan=True: [1.0, NaN]."""
    assert strict_loads(format_value([1.0, math.nan, np.inf])) == [1.0, None, None]
    assert strict_loads(format_value(np.array([0.5, -np.inf]))) == [0.5, None]


def test_a_plan_whose_error_estimate_is_unknown_gives_strict_json(tmp_path, capsys,
                                                                   monkeypatch):
    """A plan result whose integration-error estimate is +inf (not measured: the case of a
    plan that stopped early) reaches summary.json, --json and the plan file as null, with the
    reason in the result's entry."""
    real = plan_command.run_plans

    def unknown_estimate(*args, **kwargs):
        return [dataclasses.replace(r, integration_error=math.inf) for r in real(*args,
                                                                                 **kwargs)]

    monkeypatch.setattr(plan_command, "run_plans", unknown_estimate)
    out = tmp_path / "out"
    code = main(["plan", *QUICK, "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    printed = strict_loads(captured.out)
    (entry,) = printed["results"]
    assert entry["integration_error"] is None
    assert entry["non_finite"] == {"integration_error": "Infinity"}
    assert strict_loads((out / "summary.json").read_text(encoding="utf-8")) == printed
    with np.load(out / "plan_GLJI_AB.npz") as archive:
        assert strict_loads(str(archive["summary"]))["integration_error"] is None


def test_a_json_header_nested_too_deeply_names_its_file():
    """json's decoder recursed out of the stack: 'maximum recursion depth exceeded', no file."""
    deep = {"summary": np.array("[" * 100_000 + "]" * 100_000)}
    with pytest.raises(ValueError, match=r"plan file 'deep\.npz' has a malformed summary "
                                         r"header: JSON nested too deeply"):
        json_header(deep, "summary", "plan file 'deep.npz'")


def test_a_study_fingerprint_nested_too_deeply_names_its_file(tmp_path):
    from gljmpa.studies.fingerprint import FINGERPRINT, StudyFolderError, check_folder
    from gljmpa.studies.spec import load_study, study_path

    (tmp_path / FINGERPRINT).write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(StudyFolderError, match=rf"{FINGERPRINT}' is not a study fingerprint"):
        check_folder(load_study(study_path(None)), tmp_path)


def test_a_study_file_nested_too_deeply_names_its_file():
    from gljmpa.studies.spec import StudyFileError, parse_study

    text = '[study]\nname = "deep"\nseed = 1\nx = ' + "[" * 5000 + "]" * 5000 + "\n"
    with pytest.raises(StudyFileError, match=r"^deep\.toml: arrays or tables nested too deeply"):
        parse_study(text, "deep.toml")
