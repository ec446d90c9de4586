"""`gljmpa execute`: plans run on the mismatched plant, its JSON, its Monte Carlo on Dask, and
the bad input it refuses before any work."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
from cli_checks import one_error_line

from gljmpa.app.cli import main


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    out = tmp_path_factory.mktemp("execute")
    return main(["execute", "--out", str(out), "--quiet", "--json"]), out


def test_execute_prints_the_runs_schema(executed, capsys):
    code, out = executed
    assert code == 0
    data = json.loads((out / "execution.json").read_text())
    assert [r["inverse"] for r in data["runs"]] == ["GLJI_AB", "JP"]
    for run in data["runs"]:
        assert set(run) == {"inverse", "seed", "status", "open_loop", "closed_loop",
                            "torque_limit", "gain_scale", "friction_over_limit", "findings"}
        assert set(run["open_loop"]) == {"ee_error", "phi_error", "saturated_seconds",
                                         "scaled_seconds", "joint_margin", "rate_ratio",
                                         "peak_torque"}
        assert set(run["closed_loop"]) == {
            "ee_error", "phi_error", "replans", "replan_seconds_median", "sweeps", "within",
            "saturated_seconds", "scaled_seconds", "joint_margin", "rate_ratio", "peak_torque",
            "peak_applied_torque",
            "rejected_replans", "max_switch_step", "identification"}
        assert run["status"] == "ok" and run["closed_loop"]["within"]
        assert run["torque_limit"] is None and run["closed_loop"]["saturated_seconds"] == 0
        assert run["gain_scale"] == 1 and run["closed_loop"]["scaled_seconds"] == 0
        assert "saturation" not in {f["cause"] for f in run["findings"]}
        fit = run["closed_loop"]["identification"]
        assert set(fit) == {"residual", "relative", "noise", "ratio", "moved", "moved_max"}
        assert run["seed"] == 0 and run["closed_loop"]["replans"] == 20
        assert run["closed_loop"]["ee_error"] <= 1e-3 and run["closed_loop"]["phi_error"] <= 1e-3
        assert run["open_loop"]["phi_error"] > 0.1
    assert data["plant"]["payload"] == 0.3 and data["plant"]["momentum_error"] == 0.1
    for name in ("execute_errors.png", "execution.json", "manifest.json", "execute_series.npz"):
        assert (out / name).is_file()
    with np.load(out / "execute_series.npz", allow_pickle=False) as series:
        for kind in ("open", "closed"):  # no limit: the motors apply what is commanded
            np.testing.assert_allclose(series[f"JP_{kind}_applied_torque"],
                                       series[f"JP_{kind}_commanded_torque"], rtol=1e-12)
        errors = series["GLJI_AB_closed_errors"]
        assert errors.shape == (series["GLJI_AB_closed_t"].size, 2)
        assert errors[-1, 0] == pytest.approx(data["runs"][0]["closed_loop"]["ee_error"],
                                              rel=1e-12)


def test_a_monte_carlo_runs_on_dask_and_resumes(tmp_path, capsys):
    args = ["execute", "--inverse", "JP", "--runs", "2", "--seed", "5", "--out", str(tmp_path),
            "--quiet", "--json", "--workers", "2"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)["runs"]
    assert [(r["inverse"], r["seed"]) for r in first] == [("JP", 5), ("JP", 6)]
    journal = (tmp_path / "execute_journal.csv").read_text()
    assert journal.count("\n") == 3  # header and two rows
    assert main(args) == 0  # resumed: nothing left to run, the same rows
    again = json.loads(capsys.readouterr().out)["runs"]
    assert again == first
    assert (tmp_path / "execute_journal.csv").read_text() == journal
    assert (tmp_path / "execute_final_errors.png").is_file()


@pytest.mark.parametrize("argv,message", [
    (["--replan-period", "3"], "does not divide the horizon"),
    (["--replan-period", "40"], "exceeds the horizon"),
    (["--angle-noise=-1e-4"], "angle_noise must be >= 0"),
    (["--link-scale", "1.5"], "link_scale must lie in [0, 1)"),
    (["--runs", "0"], "--runs must lie in"),
    (["--payload", "1e308"], "payload must lie in [0, 10]"),
    (["--base-drag", "1e300", "--base-angular-drag", "0"], "base_drag must lie in [0, 1000]"),
    (["--runs", "100000"], "give --yes to run it"),
    (["--replan-latency", "20"], "the replan latency 20 s is not shorter than the horizon"),
])
def test_bad_execution_input_fails_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    code = main(["execute", "--out", str(out), "--quiet", *argv])
    assert code == 2
    assert message in one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_noise_that_is_not_a_number_is_refused_by_the_parser(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["execute", "--out", str(tmp_path / "out"), "--rate-noise", "nan"])
    assert stop.value.code == 2
    assert "'nan' is not a finite number" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_execute_writes_the_ghost_video(tmp_path, capsys):
    assert main(["execute", "--inverse", "JP", "--video", "--out", str(tmp_path), "--quiet"]) == 0
    for name in ("execute_JP.mp4", "execute_JP.gif"):
        assert (tmp_path / name).stat().st_size > 10_000
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert "execute_JP.mp4" in json.dumps(manifest)


def test_a_perturbation_with_several_values_is_an_axis(tmp_path, capsys):
    args = ["execute", "--inverse", "JP", "--payload", "0", "0.3", "--out", str(tmp_path),
            "--quiet", "--json", "--workers", "2"]
    assert main(args) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert [(r["plant"], r["seed"]) for r in runs] == [("payload=0", 0), ("payload=0.3", 0)]
    data = json.loads((tmp_path / "execution.json").read_text())
    assert data["plants"]["payload=0"]["payload"] == 0.0
    assert data["plants"]["payload=0.3"]["payload"] == 0.3
    assert set(data["summary"]) == {"JP (payload=0)", "JP (payload=0.3)"}
    details = {r["plant"]: r for r in data["run_details"]}
    assert details["payload=0"]["payload_mass"] == 0.0
    assert details["payload=0.3"]["payload_mass"] == pytest.approx(0.45)  # 0.3 × link 2's 1.5 kg


def strict_json(text: str):
    """json.loads refusing NaN and Infinity (RFC 8259)."""
    def refuse(token):
        raise ValueError(f"not JSON: {token}")
    return json.loads(text, parse_constant=refuse)


def test_a_simulation_that_diverges_says_so_in_strict_json(tmp_path, capsys):
    """Issue 24: viscous friction 1e3 on the paper's arm is beyond RK4 at 1 ms; the run is
    'diverged', its errors null (never NaN), stdout and execution.json strict JSON."""
    code = main(["execute", "--plant", "nominal", "--viscous", "1000", "--inverse", "JP",
                 "--out", str(tmp_path), "--quiet", "--json"])
    captured = capsys.readouterr()
    assert code == 1
    run, = strict_json(captured.out)["runs"]
    assert run["status"] == "diverged" and run["closed_loop"]["ee_error"] is None
    assert run["findings"][0]["cause"] == "diverged"
    assert "diverged" in captured.err
    data = strict_json((tmp_path / "execution.json").read_text())
    assert data["summary"]["JP"]["diverged"] == 1


def test_the_cost_of_a_monte_carlo_is_said_first(tmp_path, capsys):
    """--runs 100000 (over an hour by the stated estimate) is refused without --yes; the
    message gives the estimate: runs × inverses pairs, the seconds per pair, the workers."""
    from gljmpa.app.execute_command import CONFIRM_SECONDS, PAIR_SECONDS

    code = main(["execute", "--runs", "100000", "--workers", "2", "--out",
                 str(tmp_path / "out")])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2 and not (tmp_path / "out").exists()
    hours = PAIR_SECONDS * 200_000 / 2 / 3600
    assert "200000 pairs" in err and "2 worker(s)" in err and f"{hours:.1f} h" in err
    assert hours * 3600 > CONFIRM_SECONDS


def test_execute_help_states_its_own_default_inverses(capsys):
    with pytest.raises(SystemExit):
        main(["execute", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: GLJI_AB, JP)" in text and "(default: all)" not in text


def test_a_run_that_misses_says_why(tmp_path, capsys):
    """Issue 24: a 0.05 N m limit, below what the plan itself needs: exit 1, and the run says,
    on stderr and in its JSON, that it saturated and that its replans were rejected."""
    code = main(["execute", "--inverse", "JP", "--torque-limit", "0.05", "--out", str(tmp_path),
                 "--quiet", "--json"])
    captured = capsys.readouterr()
    assert code == 1
    run, = strict_json(captured.out)["runs"]
    assert not run["closed_loop"]["within"] and run["torque_limit"] == 0.05
    assert run["closed_loop"]["saturated_seconds"] > 0
    assert run["closed_loop"]["peak_applied_torque"] <= 0.05 * (1 + 1e-12)
    assert run["closed_loop"]["peak_torque"] > 0.05
    assert run["closed_loop"]["rejected_replans"]["over the torque limit"] >= 1
    causes = {f["cause"] for f in run["findings"]}
    assert {"saturation", "plan over the limit", "rejected replans"} <= causes
    assert "JP seed 0 replanned missed the tolerances" in captured.err
    assert "saturation: replanned: the commanded torque exceeded the limit 0.05 N m" in captured.err


@pytest.mark.parametrize("value", ["soon", "-0.1", "nan"])
def test_a_bad_replan_latency_is_refused_by_the_parser(tmp_path, capsys, value):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        main(["execute", "--out", str(out), "--quiet", f"--replan-latency={value}"])
    assert stop.value.code == 2
    assert "is neither 'measured' nor a number of seconds >= 0" in capsys.readouterr().err
    assert not out.exists()
