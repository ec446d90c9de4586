"""Sizes are limited by what the machine can do, checked before any work (issue 24, item 7).

The growth model and its limits are in gljmpa.planner.checks (and docs/conventions.md). The
cases below are the issue's: each took minutes and gigabytes, or ended in a MemoryError
traceback; each is now one line, exit 2, in a few seconds (imports included), nothing written.
"""

from __future__ import annotations

import time
from pathlib import Path

from cli_checks import one_error_line

from gljmpa.app.cli import main
from gljmpa.planner.checks import (
    MAX_COMPILE_SECONDS,
    MAX_SWEEP_SECONDS,
    check_sweep,
    sweep_estimate,
)

#: Seconds a refusal may take: the imports before the checks, on a loaded machine.
PROMPT = 10.0


def _refused(argv: list[str], out: Path, capsys) -> str:
    started = time.monotonic()
    code = main([*argv, "--out", str(out), "--quiet", "--no-figures"])
    elapsed = time.monotonic() - started
    err = one_error_line(capsys.readouterr().err)
    assert code == 2, err
    assert elapsed < PROMPT, f"took {elapsed:.1f} s"
    assert not out.exists(), "the refused run wrote"
    return err


def test_steps_beyond_the_machines_memory_are_refused(tmp_path, capsys):
    """The issue's --steps 1e8: the basis tables alone are 3.5 N · 12 stages · 5 doubles,
    1.7e11 bytes per plan."""
    err = _refused(["plan", "--inverse", "GLJI_AB", "--steps", "100000000", "--max-steps",
                    "100000000"], tmp_path / "out", capsys)
    assert "N = 100000000 steps" in err and "memory grows as N·s" in err
    gb = float(err.split("needs about ")[1].split(" GB")[0])
    assert gb >= 8 * 3.5e8 * 12 * 5 / 1e9 * 0.99


def test_a_basis_beyond_the_machine_is_refused(tmp_path, capsys):
    """The issue's --harmonics 300 (s = 1202): up to 65536 steps of DOP853."""
    err = _refused(["plan", "--inverse", "GLJI_AB", "--harmonics", "300"], tmp_path / "out",
                   capsys)
    assert "s = 1202 coefficients" in err and "--max-steps" in err


def test_a_sweep_too_slow_for_reasonable_time_is_refused():
    """One DOP853 sweep of s = 1202 at 65536 steps needs at least the multiply-adds of W's
    update, 65536 · 12 · 5 · 1202² / 2 ≈ 2.8e12: minutes on one core at any speed of today."""
    seconds, _ = sweep_estimate(3, 2, 601, 65536, 12)
    assert seconds > MAX_SWEEP_SECONDS
    assert seconds >= 65536 * 12 * 5 * 1202**2 / 2 / 1e11  # at most 1e11 multiply-adds per s
    try:
        check_sweep(3, 2, 601, 65536, 12, 1, "s = 1202")
    except ValueError as exc:
        assert "s = 1202" in str(exc)
    else:
        raise AssertionError("not refused")


def _chain(k: int) -> str:
    """A planar chain of k hinged links on a floating base (slide, slide, hinge)."""
    links = "".join(f'<body name="l{i}" pos="{0.08 if i == 1 else 0.3} 0 0">'
                    f'<joint name="q{i}" type="hinge" axis="0 0 1"/>'
                    f'<inertial pos="0.15 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'
                    for i in range(1, k + 1))
    return ('<mujoco><option gravity="0 0 0"/><worldbody><body name="base">'
            '<joint name="bx" type="slide" axis="1 0 0"/>'
            '<joint name="by" type="slide" axis="0 1 0"/>'
            '<joint name="phi" type="hinge" axis="0 0 1"/>'
            '<inertial pos="0 0 0" mass="10" diaginertia="1 1 1"/>'
            f'{links}<site name="ee" pos="0.3 0 0"/>{"</body>" * k}</body></worldbody>'
            '</mujoco>')


def test_a_chain_too_long_to_compile_is_refused(tmp_path, capsys):
    """The issue's 63-hinge chain (under the 64-body limit): 6.4 GB and more than 5 minutes
    loading the kernels. The compile grows as n³, so it is refused before any compile."""
    model = tmp_path / "chain63.xml"
    model.write_text(_chain(63))
    err = _refused(["plan", "--model", str(model), "--ee-site", "ee", "--momentum", "0",
                    "--target", "0", "1", "1", "--x0", *["0.1"] * 64], tmp_path / "out",
                   capsys)
    assert "too large to compile" in err and "n = 64 states" in err
    assert f"{MAX_COMPILE_SECONDS:.0f} s" in err



def _study(tmp_path: Path, problem: str, method: str = "") -> Path:
    path = tmp_path / "big.toml"
    path.write_text(f'[study]\nname = "big"\nseed = 1\n\n[targets]\nkind = "list"\n'
                    f'points = [[0.0, 0.6, 0.0]]\n\n[problem]\n{problem}\n\n'
                    f'[method]\ngamma = [0.5]\n{method}\n')
    return path


def test_a_study_whose_cases_exceed_the_machine_is_refused_when_read(tmp_path):
    """A study's cases go to workers that would each run for hours: the same limits, checked
    when the file is read (naming the key to change), before any case is planned."""
    import pytest

    from gljmpa.studies.spec import StudyFileError, load_study

    # line 14 is max_steps = 1e8's
    with pytest.raises(StudyFileError, match=r"line 14: .*GB for its sweeps.*\[method\] max_st"):
        load_study(_study(tmp_path, "harmonics = 2", "max_steps = 100000000"))
    load_study(_study(tmp_path, "harmonics = 2", "max_steps = 4096"))  # the paper's sizes pass


def test_a_study_of_a_robot_too_large_to_compile_is_refused_when_read(tmp_path):
    import pytest

    from gljmpa.studies.spec import StudyFileError, load_study

    (tmp_path / "chain63.xml").write_text(_chain(63))
    study = _study(tmp_path, 'model = "chain63.xml"\nee_site = "ee"\nmomentum = [[0.0]]')
    with pytest.raises(StudyFileError, match="too large to compile.*n = 64 states"):
        load_study(study)
