"""`gljmpa simulate`: plan-then-replay, replay of saved plans, and its errors."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from gljmpa.app.cli import main  # noqa: E402
from gljmpa.validation.replay_file import load_replay  # noqa: E402

METRICS = ("phi_error", "ee_error", "max_phi_deviation", "max_ee_deviation",
           "angular_momentum_drift", "linear_momentum_drift")


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate")
    code = main(["simulate", "--inverse", "GLJI_AB", "--out", str(out), "--quiet", "--json"])
    return code, out


def test_simulate_plans_replays_and_writes(simulated, capsys):
    code, out = simulated
    assert code == 0
    data = json.loads((out / "validation.json").read_text())
    (entry,) = data["results"]
    assert entry["inverse"] == "GLJI_AB"
    # RK4 at 1 ms (docs/conventions.md §12: physics reproduces the plan to ~1e-7).
    assert entry["phi_error"] <= 1e-5 and entry["ee_error"] <= 1e-5
    assert entry["angular_momentum_drift"] <= 1e-9 and entry["linear_momentum_drift"] <= 1e-9
    for name in ("summary.json", "plan_GLJI_AB.npz", "replay_GLJI_AB.npz",
                 "mujoco_base_angle.png", "mujoco_joint_angles.png", "mujoco_end_effector.png",
                 "mujoco_momentum.png", "fig3_controls.png"):
        assert (out / name).is_file(), name
    replay, problem = load_replay(out / "replay_GLJI_AB.npz")
    assert problem.y_d.tolist() == [0.0, 0.6, 0.0]
    # The recorded end effector reaches the target (base frame) within the planner's tol.
    np.testing.assert_allclose(replay.ee_base[-1], [0.6, 0.0], atol=2e-6)
    assert replay.t[-1] == pytest.approx(20.0)


def test_simulate_replays_a_saved_plan_identically(simulated, tmp_path, capsys):
    _, out = simulated
    capsys.readouterr()
    code = main(["simulate", "--plan", str(out / "plan_GLJI_AB.npz"), "--out", str(tmp_path),
                 "--quiet", "--json"])
    assert code == 0
    replayed = json.loads(capsys.readouterr().out)["results"][0]
    original = json.loads((out / "validation.json").read_text())["results"][0]
    for key in METRICS:
        # the plan file stores λ exactly: the same replay, to round-off
        assert replayed[key] == pytest.approx(original[key], rel=1e-6, abs=1e-15), key


def test_simulate_rejects_a_corrupt_plan_file(tmp_path, capsys):
    bad = tmp_path / "plan.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    code = main(["simulate", "--plan", str(bad), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 2
    assert "corrupt or truncated" in capsys.readouterr().err


def test_simulate_rejects_a_missing_plan_file(tmp_path, capsys):
    code = main(["simulate", "--plan", str(tmp_path / "nope.npz"), "--quiet"])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--timestep", "0"], "timestep must be a positive finite number"),
    (["--timestep", "0.003"], "whole number of time steps"),
])
def test_simulate_bad_replay_options(tmp_path, capsys, argv, message):
    code = main(["simulate", "--out", str(tmp_path), "--quiet", *argv])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir()), "bad replay options must fail before planning"
