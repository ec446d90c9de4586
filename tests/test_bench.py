"""`gljmpa bench`: rows chosen by name, figures as JSON, bad row names refused."""

from __future__ import annotations

import json

import pytest

from gljmpa.app.bench import ROW_NAMES
from gljmpa.app.cli import main


def test_one_row_as_json(capsys):
    assert main(["bench", "--rows", "sweep", "--repeats", "1", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"cores", "sweep"} and out["cores"] >= 1
    s = out["sweep"]["seconds"]
    assert 0 < s["min"] <= s["median"] <= s["max"] and s["runs"] == 3
    assert out["sweep"]["target"] is None and out["sweep"]["estimated_error"] < 1e-9


def test_the_replay_row_reports_the_agreement_with_the_planner(capsys):
    assert main(["bench", "--rows", "replays", "--repeats", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "six MuJoCo replays" in text and "≤ 1.5" in text
    assert "worst vs planner" in text


def test_the_generic_row_times_the_src_both_ways(capsys):
    assert main(["bench", "--rows", "generic", "--repeats", "1", "--json", "--quiet"]) == 0
    g = json.loads(capsys.readouterr().out)["generic"]
    for way in ("generic", "hand_written"):
        assert g[way]["plan"]["runs"] == 3 and g[way]["sweep_seconds"] > 0
    assert g["plan_ratio"] == pytest.approx(
        g["generic"]["plan"]["median"] / g["hand_written"]["plan"]["median"])


@pytest.mark.parametrize("rows", ["nonsense", "sweep,plot", ","])
def test_unknown_rows_are_refused(rows, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["bench", "--rows", rows])
    assert stop.value.code == 2
    assert "unknown bench row" in capsys.readouterr().err


def test_every_row_has_a_name_and_the_issue_rows_their_targets():
    from gljmpa.app.bench import ROWS

    targets = {name: target for name, _, target, _ in ROWS}
    assert ROW_NAMES[:5] == ("experiment", "replays", "plan", "simulate", "render")
    assert targets == {"experiment": 0.5, "replays": 1.5, "plan": 2.0, "simulate": 5.0,
                       "render": 1.6, "sweep": None, "oracle": None, "cold-start": None,
                       "generic": None, "descent": None, "constraints": None}
