"""The installed package: one import root, layers that import only downwards, a pure core.

Each check runs in a fresh interpreter started outside the repository, so what it sees is the
installed distribution (``pip install .`` or ``pip install -e .``), not the source tree.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT_CONFIG = Path(__file__).resolve().parents[1] / "pyproject.toml"
GENERIC = ("planner", "models", "validation", "studies", "app")


def run_python(code: str, cwd: Path) -> str:
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_one_import_root_and_no_generic_top_level_names(tmp_path):
    code = f"""
import importlib.metadata, importlib.util, json
import gljmpa.planner, gljmpa.models, gljmpa.validation, gljmpa.studies, gljmpa.app
files = importlib.metadata.files("gljmpa") or []
print(json.dumps({{
    "missing": [n for n in {GENERIC!r} if importlib.util.find_spec(n) is not None],
    "top": sorted({{f.parts[0] for f in files if f.suffix == ".py" and len(f.parts) > 1}}),
    "planner": gljmpa.planner.__name__, "root": gljmpa.__name__}}))
"""
    seen = json.loads(run_python(code, tmp_path))
    assert seen["missing"] == [], f"top-level modules that must not exist: {seen['missing']}"
    assert set(seen["top"]) <= {"gljmpa"}, f"the distribution installs {seen['top']}"
    assert (seen["planner"], seen["root"]) == ("gljmpa.planner", "gljmpa")


def test_the_planner_loads_no_plotting_physics_cluster_or_progress_bars(tmp_path):
    code = """
import sys, json
import gljmpa.planner, gljmpa.planner.optimal
heavy = ("matplotlib", "mujoco", "dask", "distributed", "tqdm", "PIL", "imageio_ffmpeg")
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in heavy)))
"""
    assert json.loads(run_python(code, tmp_path)) == []


def test_import_contracts_are_kept(tmp_path):
    """import-linter: the layers contract (app → validation | studies → models → planner),
    the planner's forbidden imports, and no import cycles among sibling modules."""
    lint = shutil.which("lint-imports")
    if lint is None:
        pytest.fail("lint-imports (import-linter) is not installed: pip install '.[test]'")
    done = subprocess.run([lint, "--config", str(ROOT_CONFIG), "--no-cache"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "3 kept, 0 broken" in done.stdout


def test_console_script_and_module_entry_point(tmp_path):
    exe = shutil.which("gljmpa")
    assert exe is not None, "the gljmpa console script is not installed"
    for command in ([exe, "--help"], [sys.executable, "-m", "gljmpa", "--help"]):
        done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0, done.stderr
        assert "GLJMPA motion planning" in done.stdout


def test_the_command_line_imports_only_what_a_command_needs(tmp_path):
    """Building the parser (what ``gljmpa --help`` does) loads no numerics, physics or
    plotting; ``plan`` loads numba but neither MuJoCo nor the study engine."""
    code = """
import sys, json
from gljmpa.app.cli import build_parser
build_parser().format_help()
heavy = ("numba", "scipy", "matplotlib", "mujoco", "dask", "distributed", "tqdm")
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules if m.split(".")[0] in heavy})))
"""
    assert json.loads(run_python(code, tmp_path)) == []
    code = """
import sys, json
from gljmpa.app.cli import main
main(["plan", "--inverse", "GLJI_AB", "--max-iter", "3", "--no-figures", "--quiet",
      "--out", "out"])
heavy = ("numba", "mujoco", "dask", "distributed", "matplotlib")
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules if m.split(".")[0] in heavy})))
"""
    assert json.loads(run_python(code, tmp_path).splitlines()[-1]) == ["numba"]


def test_the_console_script_flushes_its_output_and_exit_status(tmp_path):
    """The entry point ends with os._exit: what it printed arrives whole, the status is kept."""
    done = subprocess.run([sys.executable, "-m", "gljmpa", "plan", "--inverse", "GLJI_AB",
                           "--max-iter", "3", "--no-figures", "--out", "out", "--json",
                           "--quiet"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 1, done.stderr  # three iterations do not converge
    assert json.loads(done.stdout)["results"][0]["status"] == "max_iter"
    done = subprocess.run([sys.executable, "-m", "gljmpa", "plan", "--horizon", "-1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
