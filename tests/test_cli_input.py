"""The command line's handling of what is typed (issue 24, items 5 and 8): negative numbers in
every notation reach the option's own check; bad arguments are refused before any numerics are
imported; warnings are one line each; ``--version``.

What an option must say is written out here from the option's documented range; which modules
a refusal loaded is read from ``sys.modules`` of a fresh interpreter, never from timing.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest
from cli_checks import one_error_line

import gljmpa
from gljmpa.app.cli import build_parser, main, warning_line
from gljmpa.app.report import counted

#: A negative number in each notation float() reads; argparse's own pattern took the first
#: three for options ("expected one argument").
NEGATIVE = ("-1e-4", "-1E+3", "-inf", "-.5", "-2")
#: Modules a refusal must not have loaded.
NUMERICS = ("numba", "scipy", "mujoco", "matplotlib", "dask")


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _numeric_options() -> list[tuple[str, str]]:
    """(command, option) for every option of every subcommand whose type reads a number."""
    found = []
    for command, parser in _subcommands().items():
        for action in parser._actions:
            if not action.option_strings or action.type is None or action.nargs == 0:
                continue
            try:
                value = action.type("1")
            except (argparse.ArgumentTypeError, ValueError, TypeError):
                continue
            if isinstance(value, int | float) and not isinstance(value, bool):
                found.append((command, action.option_strings[-1]))
    return found


NUMERIC_OPTIONS = _numeric_options()


def test_the_numeric_options_are_found():
    """The introspection sees the options named in the issue (so the next test tests them)."""
    assert {("execute", "--angle-noise"), ("plan", "--tol"), ("plan", "--harmonics"),
            ("simulate", "--timestep"), ("render", "--fps"), ("optimal", "--smoothing"),
            ("bench", "--repeats"), ("study", "--workers")} <= set(NUMERIC_OPTIONS)


@pytest.mark.parametrize("command, option", NUMERIC_OPTIONS)
def test_a_negative_number_reaches_the_options_own_check(command, option, capsys):
    parser = _subcommands()[command]
    action = next(a for a in parser._actions if option in a.option_strings)
    for text in NEGATIVE:
        capsys.readouterr()
        try:
            parsed = parser.parse_args([option, text])
        except SystemExit as stop:
            err = capsys.readouterr().err
            assert stop.code == 2
            assert "expected" not in err and "unrecognized" not in err, (text, err)
            assert f"argument {option}" in err and text in err, (text, err)
            assert err.count("\n") == 1, err  # one line, like every error of gljmpa
        else:  # the type took it: the number itself arrived
            value = getattr(parsed, action.dest)
            value = value[0] if isinstance(value, list) else value
            assert value == float(text), (text, value)


def test_a_negative_noise_in_scientific_notation_gets_its_own_message(tmp_path, capsys):
    """The issue's case: `--angle-noise -1e-4` was argparse's "expected one argument"."""
    out = tmp_path / "out"
    code = main(["execute", "--angle-noise", "-1e-4", "--out", str(out), "--quiet"])
    assert code == 2
    assert "angle_noise must be >= 0, got -0.0001" in one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_negative_numbers_are_values_of_a_list_option():
    parsed = _subcommands()["plan"].parse_args(["--target", "-1e-1", "0.6", "-.2", "--tol",
                                                "1e-8"])
    assert parsed.target == [-0.1, 0.6, -0.2] and parsed.tol == 1e-8


#: Refusals of argument values, each with what its message must name (the documented range).
REFUSALS = [
    (["plan", "--harmonics", "-1"], "--harmonics must be >= 0, got -1"),
    (["plan", "--tol", "nan"], "'nan' is not a finite number"),
    (["plan", "--tol", "-1e-4"], "tol must be > 0, got -0.0001"),
    (["plan", "--gamma", "0"], "gamma must be > 0"),
    (["plan", "--gamma", "1.5"], "gamma must be <= 1"),
    (["plan", "--max-iter", "-1"], "max_iter must be an integer >= 0, got -1"),
    (["plan", "--steps", "0"], "steps must be an integer >= 1, got 0"),
    (["plan", "--horizon", "-1e-3"], "horizon T must be positive"),
    (["plan", "--workers", "0"], "--workers must be >= 1, got 0"),
    (["plan", "--x0", "1", "2"], "--x0 takes 3 numbers for the SRC robot, got 2"),
    (["plan", "--windings", "1"], "--windings applies with --end-branch"),
    (["plan", "--model", "ssrms", "--tol", "-1"], "tol must be > 0"),
    (["simulate", "--timestep", "0"], "timestep must be a positive finite number"),
    (["simulate", "--target-tol", "-1e-5"], "--target-tol must be > 0"),
    (["render", "--fps", "-1e1"], "fps must be a positive number"),
    (["study", "--workers", "0"], "--workers must be >= 1, got 0"),
    # options that were accepted when unused (no --method flow, no --plan)
    (["plan", "--flow-rtol", "-1e-8"], "--flow-rtol must be > 0, got -1e-08"),
    (["plan", "--max-coefficients", "-1"], "--max-coefficients must be >= 1, got -1"),
    (["simulate", "--max-archive-mib", "-1"], "--max-archive-mib must be > 0, got -1"),
    (["render", "--max-archive-mib", "-.5"], "--max-archive-mib must be > 0, got -0.5"),
]


def test_refusals_load_no_numerics(tmp_path):
    """Each refusal, in one fresh interpreter in turn: exit status 2, one error line, nothing
    written, and none of numba, scipy, MuJoCo, matplotlib or Dask imported by then (they took
    2-5 s to load before the check that refuses)."""
    code = f"""
import contextlib, io, json, sys
from gljmpa.app.cli import main
seen = []
for argv, _ in {REFUSALS!r}:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            status = main([*argv, "--out", "out", "--quiet"])
        except SystemExit as stop:
            status = stop.code
    loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set({NUMERICS!r}))
    seen.append([status, err.getvalue(), loaded])
print(json.dumps(seen))
"""
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for (argv, message), (status, err, loaded) in zip(REFUSALS, json.loads(done.stdout),
                                                       strict=True):
        assert status == 2, (argv, err)
        assert message in err and err.count("\n") == 1, (argv, err)
        assert loaded == [], f"{argv} loaded {loaded} before refusing"
    assert not (tmp_path / "out").exists()


def test_a_warning_is_one_line(tmp_path):
    """A plan on 4 fixed sweep steps warns that its integration error exceeds the tolerance:
    one `gljmpa: warning:` line, no file path, no line of source."""
    done = subprocess.run([sys.executable, "-m", "gljmpa", "plan", "--inverse", "GLJI_AB",
                           "--horizon", "2", "--steps", "4", "--max-iter", "3", "--quiet",
                           "--no-figures", "--out", "out"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode in (0, 1), done.stderr
    warned = [line for line in done.stderr.splitlines() if "warning" in line.lower()]
    assert warned, done.stderr
    for line in warned:
        assert line.startswith("gljmpa: warning: ") and "exceeds" in line, done.stderr
        assert "(RuntimeWarning in gljmpa)" in line
    assert ".py" not in done.stderr and "warnings.warn" not in done.stderr, done.stderr


def test_a_warning_from_a_library_names_the_package_not_the_path():
    line = warning_line("overflow encountered in multiply\n  x = a * b", RuntimeWarning,
                        "/usr/lib/python3.11/site-packages/numpy/_core/fromnumeric.py")
    assert line == ("gljmpa: warning: overflow encountered in multiply x = a * b "
                    "(RuntimeWarning in numpy)")


def test_main_restores_the_warning_display(tmp_path, capsys):
    import warnings

    before = warnings.showwarning, warnings.formatwarning
    main(["plan", "--harmonics", "-1", "--out", str(tmp_path / "out")])
    assert (warnings.showwarning, warnings.formatwarning) == before


def test_version_is_cheap(tmp_path):
    code = f"""
import contextlib, io, json, sys
from gljmpa.app.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        main(["--version"])
    except SystemExit as stop:
        status = stop.code
print(json.dumps([status, out.getvalue(),
                  sorted({{m.split(".")[0] for m in sys.modules}} & set({NUMERICS!r}))]))
"""
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    status, printed, loaded = json.loads(done.stdout)
    assert (status, printed, loaded) == (0, f"gljmpa {gljmpa.__version__}\n", [])


@pytest.mark.parametrize("count, noun, text", [
    (1, "replay", "1 replay"), (6, "replay", "6 replays"), (0, "case", "0 cases"),
    (1, "renderer process", "1 renderer process"),
    (2, "renderer process", "2 renderer processes"),
])
def test_counts_take_their_nouns_number(count, noun, text):
    assert counted(count, noun) == text
