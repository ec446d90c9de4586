"""`--model FILE.xml|NAME`: the commands plan (and replay) any free-floating robot from its
MJCF, with the example beside it; bad input named before any planning."""

from __future__ import annotations

import json
import os
import re
import shutil

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
from cli_checks import one_error_line  # noqa: E402

from gljmpa.app.cli import main  # noqa: E402
from gljmpa.models.mjcf_example import model_path  # noqa: E402


def test_plan_and_simulate_the_shipped_src_through_the_generic_path(tmp_path, capsys):
    code = main(["simulate", "--model", "src", "--inverse", "GLJI_AB", "--max-iter", "3",
                 "--no-require-converged", "--target-tol", "10", "--out", str(tmp_path),
                 "--quiet", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    row = data["results"][0]
    assert data["problem"]["model"]["kind"] == "mjcf"
    # MuJoCo against the reduced model derived from the same MJCF (its 1e-9 link inertias
    # included): far inside the hand-derived model's 3e-9 rad.
    assert row["phi_error"] < 1e-10 and row["ee_error"] < 1e-10
    assert row["angular_momentum_drift"] < 1e-12


def _copy_src(tmp_path, example: str | None):
    xml = tmp_path / "robot.xml"
    shutil.copy(model_path("src"), xml)
    if example is not None:
        (tmp_path / "robot.example.toml").write_text(example)
    return str(xml)


@pytest.mark.parametrize("example,argv,message", [
    (None, [], "no site 'ee'"),
    (None, ["--ee-site", "end_effector"], "no target for robot.xml: give --target \\(3 numbers"),
    ('ee_site = "end_effector"\ntarget = [0, 0.6]\n', [], "y_d must"),
    ('ee_site = "end_effector"\ntarget = [0, 0.6, 0]\nmomentum = [1, 2]\n', [],
     "momentum is 1 finite number"),
    ('ee_site = "end_effector"\nspeed = 3\n', [], "unknown key\\(s\\) speed"),
    ('ee_site = "end_effector"\ntarget = [0, "a", 0]\n', [], "list of finite numbers"),
    ('ee_site = \n', [], "not valid TOML"),
    ('ee_site = "end_effector"\ngamma = "big"\n', [], "gamma must be a finite number, got 'big'"),
    ('ee_site = "end_effector"\nhorizon = [20]\n', [],
     r"horizon must be a finite number, got \[20\] \(one number, not a list\)"),
    ('ee_site = "end_effector"\nx0 = 0.3\n', [],
     r"x0 must be a list of finite numbers, got 0.3 \(one number is written "
     r"\[0.3\]\)"),
    ('ee_site = "end_effector"\ntarget = [0, 0.6, 0]\ngamma = 3\n', [], "gamma"),
    ('ee_site = "end_effector"\ntarget = [0, 1.5, 0]\n', [],
     "target end effector \\(1.5, 0\\) is at distance 1.5 m from the joint 'theta1', outside "
     "the arm's reach \\[0.019, 1.219\\] m"),
    ('ee_site = "end_effector"\n', ["--target", "0", "0.01", "0"], "outside the arm's reach"),
])
def test_bad_model_input_is_named_before_planning(tmp_path, capsys, example, argv, message):
    xml = _copy_src(tmp_path, example)
    code = main(["plan", "--model", xml, *argv, "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 2
    err = one_error_line(capsys.readouterr().err)
    assert re.search(message, err), err
    assert not (tmp_path / "out").exists()


def test_the_shipped_spatial_arm_plans_and_replays_its_example(tmp_path, capsys):
    """`gljmpa simulate --model ssrms`: the SSRMS-type arm's example (γ and the MuJoCo step
    from its example file), planned to 1e-6 and replayed in MuJoCo: the base's orientation and
    the end effector within 1e-7 of the planner, the momentum kept to 1e-10, the target
    reached as closely as the plan (‖e‖ ≤ 1e-6)."""
    code = main(["simulate", "--model", "ssrms", "--inverse", "GLJI_AB", "--out", str(tmp_path),
                 "--quiet", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    row = data["results"][0]
    assert data["replay"]["timestep"] == 0.00025 and row["plan_status"] == "converged"
    assert row["max_phi_deviation"] <= 1e-7 and row["max_ee_deviation"] <= 1e-7
    assert row["angular_momentum_drift"] <= 1e-10 and row["linear_momentum_drift"] <= 1e-10
    assert row["target_phi_error"] <= 1e-6 and row["target_ee_error"] <= 1e-6


def test_inverses_are_those_table_i_defines_for_the_robot(tmp_path, capsys):
    """A 7-joint arm: by default the inverses Table I defines for (n, m) = (11, 7), GLJI2 and
    GLJI3 (defined for the SRC's shape only) left out; asking for one fails before planning."""
    from gljmpa.app.arguments import fit_inverses
    from gljmpa.app.cli import build_parser
    from gljmpa.models.mjcf_example import mjcf_problem
    from gljmpa.planner.names import TABLE_I

    system = mjcf_problem("ssrms").system
    args = build_parser().parse_args(["plan", "--model", "ssrms"])
    args.inverse = list(TABLE_I)  # what the command line makes of no --inverse
    fit_inverses(args, system)
    assert args.inverse == ["JP", "LJI", "GLJI1", "GLJI_AB"]
    code = main(["plan", "--model", "ssrms", "--inverse", "JP,GLJI2", "--out",
                 str(tmp_path / "out"), "--quiet"])
    assert code == 2
    assert "GLJI2 is defined in Table I for n = 3, m = 2 only" in one_error_line(
        capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


def test_a_missing_model_file(tmp_path, capsys):
    assert main(["plan", "--model", str(tmp_path / "none.xml"), "--out", str(tmp_path)]) == 2
    assert "no MJCF file" in capsys.readouterr().err


@pytest.mark.parametrize("argv,message", [
    (["--momentum", "0.1"], "--momentum applies to --model robots"),
    (["--ee-site", "tip"], "--ee-site applies to --model robots"),
    (["--target", "0", "0.6"], "--target takes 3 numbers for the SRC robot"),
])
def test_model_options_without_a_model(tmp_path, capsys, argv, message):
    assert main(["plan", *argv, "--out", str(tmp_path), "--quiet"]) == 2
    assert message in capsys.readouterr().err


def test_fig6_draws_the_end_effector_of_planar_and_spatial_robots():
    """Fig. 6 plots x_e against y_e: after φ for the SRC and a planar MJCF robot, after the
    rotation vector for a spatial one (whose output is (r_x, r_y, r_z, x_e, y_e, z_e))."""
    import numpy as np

    from gljmpa.app.paper_figures import output_path_figure
    from gljmpa.models.mjcf_robot import MJCFRobot
    from gljmpa.models.paper import paper_problem
    from gljmpa.planner import FourierBasis, PlanningProblem

    spatial = MJCFRobot(xml="""<mujoco><option gravity="0 0 0"/><worldbody>
      <body name="base"><freejoint name="free"/>
        <inertial pos="0 0 0" mass="10" diaginertia="1 1 1"/>
        <body name="l1" pos="0.5 0 0"><joint name="q1" type="hinge" axis="0 1 0"/>
          <inertial pos="0.2 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
          <site name="ee" pos="0.4 0 0"/></body>
      </body></worldbody></mujoco>""")
    x0 = np.array([1.0, 0.0, 0.0, 0.0, 0.2])
    y_d = np.array([0.0, 0.1, 0.0, 0.75, 0.0, -0.05])
    problem = PlanningProblem(system=spatial.system, x0=x0, y_d=y_d,
                              basis=FourierBasis(T=1.0, harmonics=3), lambda0=np.zeros(7))
    for prob, x_e, y_e in ((problem, y_d[3], y_d[4]),
                           (paper_problem(), paper_problem().y_d[1], paper_problem().y_d[2])):
        ax = output_path_figure([], prob).axes[0]
        target = ax.lines[-1]
        assert (target.get_xdata()[0], target.get_ydata()[0]) == (x_e, y_e)
        assert ax.get_xlabel() == "x_e [m]" and ax.get_ylabel() == "y_e [m]"
