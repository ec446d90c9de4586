"""examples/plan_then_simulate.py: it runs, its numbers meet the physics, and the README shows it.

Bounds: docs/conventions.md §12 (a physics replay reproduces the planner to well below 1e-7 and
conserves the momenta to round-off); the planner stops at ‖e‖ ≤ 1e-6 (§3), so the target is met
to that.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "plan_then_simulate.py"


def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, f"{pattern!r} not in the output:\n{text}"
    return float(match.group(1))


def test_plan_then_simulate_runs_and_checks_out(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "out")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    out = done.stdout
    assert "GLJI(AB): converged" in out
    number = r"([0-9.]+e[-+][0-9]+)"
    assert _number(rf"vs planner at T: base angle {number}", out) <= 1e-7
    assert _number(rf"vs planner at T: .* end effector {number}", out) <= 1e-7
    assert _number(rf"vs target at T: +base angle {number}", out) <= 1e-6
    assert _number(rf"vs target at T: .* end effector {number}", out) <= 1e-6
    assert _number(rf"angular {number}", out) <= 1e-10
    assert _number(rf"linear {number}", out) <= 1e-10
    gif = tmp_path / "out" / "plan_GLJI_AB.gif"
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_the_readme_shows_the_example_as_its_first_python_block():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    first = re.search(r"```python\n(.*?)```", readme, flags=re.S).group(1)
    body = SCRIPT.read_text(encoding="utf-8").split('"""', 2)[2].lstrip("\n")
    assert first == body
