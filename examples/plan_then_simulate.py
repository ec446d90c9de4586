"""Plan the paper's motion with GLJI(AB), replay it in MuJoCo, and check it.

The library API only: the paper's problem (Sec. V) → GLJMPA (13) with one inverse → a MuJoCo
replay on the free-floating robot with angular momentum a3 → the agreement with the planner and
the target, the momentum audit → a GIF of the motion. Run it with

    python examples/plan_then_simulate.py [OUT_DIR]
"""

import os
import sys
from pathlib import Path

import numpy as np

from gljmpa.models import paper_problem
from gljmpa.planner import plan
from gljmpa.validation.gl import select_backend

select_backend()  # headless OpenGL (EGL, else OSMesa): before MuJoCo is first imported

from gljmpa.validation.render import write_gif  # noqa: E402
from gljmpa.validation.replay import replay  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
problem = paper_problem()  # SRC robot, x0 = (0, 0, π/8) → y_d = (0, 0.6, 0), T = 20 s
result = plan(problem, "GLJI_AB")  # γ = 0.02, stop at ‖e‖ ≤ 1e-6
print(f"GLJI(AB): {result.status.value} after {result.iterations} iterations, "
      f"‖e‖ = {result.error_norm:.2e}, length {result.length:.6f}")

run = replay(problem, result.lam)  # RK4, 1 ms, computed torque on the arm joints
m = run.metrics()
phi_target, ee_target = problem.y_d[0], problem.y_d[1:]
print(f"MuJoCo vs planner at T: base angle {m['phi_error']:.1e} rad, "
      f"end effector {m['ee_error']:.1e} m")
print(f"MuJoCo vs target at T:  base angle {abs(run.phi[-1] - phi_target):.1e} rad, "
      f"end effector {np.linalg.norm(run.ee_base[-1] - ee_target):.1e} m")
print(f"momentum drift: angular {m['angular_momentum_drift']:.1e} kg m²/s, "
      f"linear {m['linear_momentum_drift']:.1e} kg m/s")

robot = problem.system.model
path = write_gif(robot.mujoco_model(target=problem.y_d), robot, run, out / "plan_GLJI_AB.gif")
print(f"wrote {os.fspath(path)}")
