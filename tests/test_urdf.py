"""A URDF robot made free-floating (gljmpa.models.urdf): a URDF written from a shipped robot
(same bodies, masses, inertias, joints) plans as the shipped MJCF does, to 1e-12, and through
the command line; bad input is named."""

from __future__ import annotations

import json
import shutil

import mujoco
import numpy as np
import pytest
from cli_checks import one_error_line
from urdf_writer import urdf_of

from gljmpa.app.cli import main
from gljmpa.models import MJCFRobot
from gljmpa.models import floating_kinematics as fk
from gljmpa.models.mjcf_example import mjcf_problem, model_path
from gljmpa.planner import PlanOptions, plan
from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import get_tableau

CASES = {"spot": ("end_effector", "planar"), "ssrms": ("ee", "free")}


def _urdf(tmp_path, name):
    """The shipped robot ``name`` as a URDF in ``tmp_path``, its example beside it (the base
    named in it)."""
    site, base = CASES[name]
    path = tmp_path / f"{name}.urdf"
    path.write_text(urdf_of(mujoco.MjModel.from_xml_path(str(model_path(name))), site))
    example = model_path(name).with_name(f"{name}_robot.example.toml").read_text()
    (tmp_path / f"{name}.example.toml").write_text(f'base = "{base}"\n' + example)
    return path


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_urdf_robot_is_the_shipped_robot(tmp_path, name):
    """The same reduced model (f, g, k at random states) and the same plans of the example:
    λ and the motion x(t) to 1e-12 for SPOT (the same numbers, bit for bit). The SSRMS-type
    arm's MJCF lists its links' principal inertias unsorted (0.8854, 0.0531, 0.8854); MuJoCo's
    URDF reader sorts them and turns the principal frame by 90°, whose quaternion
    (√½, √½, 0, 0) is rounded: the inertia differs by 1e-16 relative, which the 60 s plan's
    iteration amplifies (measured: 3e-9 of λ's and of x(t)'s largest entry, JP): there both are
    held to 1e-6 of it, the same solution of the iteration (another one is O(1) away)."""
    shipped = mjcf_problem(name)
    urdf = mjcf_problem(str(_urdf(tmp_path, name)))
    p1, p2 = shipped.system.params, urdf.system.params
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.uniform(-1.5, 1.5, size=shipped.system.n)
        if name == "ssrms":
            x[:4] /= np.linalg.norm(x[:4])
        for fn in (fk.drift, fk.input_matrix, fk.output):
            np.testing.assert_allclose(fn(x, p2), fn(x, p1), rtol=0, atol=1e-12)
    options = PlanOptions(gamma=0.5)
    for inverse in ("GLJI_AB", "JP"):
        a, b = plan(shipped, inverse, options), plan(urdf, inverse, options)
        assert a.converged and b.converged and a.iterations == b.iterations
        exact = name == "spot"
        tol = 1e-12 if exact else 1e-6
        np.testing.assert_allclose(b.lam, a.lam, rtol=0, atol=tol * np.max(np.abs(a.lam)))
        xa, xb = (run_sweep(p, None, r.lam, steps=400, tableau=get_tableau("rk4"),
                            sensitivities=False, record=True).xs
                  for p, r in ((shipped, a), (urdf, b)))
        np.testing.assert_allclose(xb, xa, rtol=0, atol=tol * np.max(np.abs(xa)))


def test_a_urdf_robot_is_planned_from_the_command_line(tmp_path, capsys):
    path = _urdf(tmp_path, "spot")
    out = tmp_path / "out"
    code = main(["plan", "--model", str(path), "--inverse", "JP", "--constraints", "none",
                 "--out", str(out), "--quiet", "--json"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    shipped = plan(mjcf_problem("spot"), "JP", PlanOptions(gamma=0.5))
    np.testing.assert_allclose(result["results"][0]["lambda"], shipped.lam, rtol=0, atol=1e-12)


@pytest.mark.parametrize("argv,message", [
    ([], "a URDF robot needs its floating base: --base free or planar"),
    (["--base", "free", "--ee-site", "nowhere"], "the URDF has no link 'nowhere'"),
])
def test_bad_urdf_input_is_named(tmp_path, capsys, argv, message):
    path = tmp_path / "robot.urdf"
    path.write_text(urdf_of(mujoco.MjModel.from_xml_path(str(model_path("spot"))),
                            "end_effector"))
    shutil.copy(model_path("spot").with_name("spot_robot.example.toml"),
                tmp_path / "robot.example.toml")
    code = main(["plan", "--model", str(path), "--out", str(tmp_path / "out"), "--quiet",
                 *argv])
    assert code == 2
    assert message in one_error_line(capsys.readouterr().err)


def test_a_base_for_an_mjcf_is_refused():
    with pytest.raises(ValueError, match="--base applies to a URDF robot"):
        MJCFRobot.from_file(model_path("spot"), ee_site="end_effector", base="planar")
