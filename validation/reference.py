"""The planner's motion on a fine grid: the reference a physics replay tracks and is judged by.

From a plan (problem and λ) the reduced model is integrated on a uniform grid of spacing dt
with the sweep kernel (fixed-step DOP853, far more accurate than the replay), and

    x' = f(x) + g(x) u,        x'' = A(x, u) x' + g(x) u'                       (1), (3)

give the rates and accelerations; with u = P(t) λ and u' = P'(t) λ from the basis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gljmpa.planner.sweep import run_sweep
from gljmpa.planner.tableau import DOP853


@dataclass(frozen=True)
class ReferenceMotion:
    """States, rates, accelerations and outputs on t_k = k·dt, k = 0 … N (time-major)."""

    dt: float
    t: np.ndarray  # (N+1,)
    x: np.ndarray  # (N+1, n)
    xdot: np.ndarray  # (N+1, n)
    xddot: np.ndarray  # (N+1, n)
    y: np.ndarray  # (N+1, r)

    def index(self, time: float) -> int:
        """The grid index of ``time`` (which must lie on the grid up to round-off)."""
        return min(max(int(round(time / self.dt)), 0), self.t.size - 1)


def reference_motion(problem, lam: np.ndarray, dt: float) -> ReferenceMotion:
    """The plan λ of ``problem`` on a grid of spacing ``dt`` (T/dt must be an integer)."""
    steps = round(problem.T / dt)
    if steps < 1 or not math.isclose(steps * dt, problem.T, rel_tol=1e-9):
        raise ValueError(f"the horizon T = {problem.T:g} s is not a whole number of reference "
                         f"steps dt = {dt:g} s")
    system = problem.system
    sw = run_sweep(problem, None, lam, steps=steps, tableau=DOP853, sensitivities=False,
                   record=True)
    t = np.linspace(0.0, problem.T, steps + 1)
    u = problem.basis.controls(lam, t, system.m)
    udot = problem.basis.control_rates(lam, t, system.m)
    x = sw.xs
    xdot = np.empty_like(x)
    xddot = np.empty_like(x)
    y = np.empty((t.size, system.r))
    for k in range(t.size):
        g = system.g(x[k])
        xdot[k] = system.f(x[k]) + g @ u[k]
        xddot[k] = system.A(x[k], u[k]) @ xdot[k] + g @ udot[k]
        y[k] = system.k(x[k])
    return ReferenceMotion(dt=problem.T / steps, t=t, x=x, xdot=xdot, xddot=xddot, y=y)
