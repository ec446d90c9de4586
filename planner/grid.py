"""The sweep's step count N during one plan: chosen at λ0, kept accurate as λ moves.

Every iterate, not only the last, must be integrated accurately: the iteration's path, and so the
solution it lands on, depends on it. :class:`SweepGrid` owns N and counts the sweeps of a plan:

* at λ0, N is the smallest N_MIN · 2^j whose step-doubling error estimate is ≤ ``sweep_tol``
  (:func:`~gljmpa.planner.steps.choose_steps`);
* at a check, the estimate at the current iterate (one extra sweep with 2N steps) is compared
  with ``REFINE_FACTOR × sweep_tol``: above it N is refined and the iterate evaluated again;
  where half as many steps would do, N is halved (:meth:`SweepGrid.coarsen`);
* when refining stops at the round-off floor (more steps no longer help), the floor is
  accepted from then on; when N would exceed ``max_steps`` the plan stops as ``inaccurate``.

The Euler iteration checks whenever λ has travelled ``RECHECK_DISTANCE`` of (1 + ‖λ‖) since
the last check, every ``RECHECK_EVERY`` iterations, and at convergence; the flow checks every
accepted point of its path.
"""

from __future__ import annotations

import math

import numpy as np

from .evaluation import Evaluation, evaluation
from .options import PlanOptions
from .result import PlanStop, Status
from .smallmath import norm2
from .steps import N_MIN, choose_steps, refine_steps, richardson_error
from .sweep import SweepResult, run_sweep
from .tableau import get_tableau

#: Euler re-verifies N when λ has moved by this fraction of (1 + ‖λ‖) since the last check ...
RECHECK_DISTANCE = 0.05
#: ... or this many iterations after it.
RECHECK_EVERY = 50
#: N is refined when the estimated sweep error exceeds this factor × sweep_tol.
REFINE_FACTOR = 10.0


class SweepGrid:
    """Sweeps of one plan at the current step count N (fixed, or kept accurate).

    Parameters
    ----------
    problem : PlanningProblem
    weights : LagrangianWeights
    options : PlanOptions        integrator, steps (None: automatic), sweep_tol, max_steps
    lam0 : (s,) array            where N is chosen
    sweep_tol : float, optional  overrides ``options.sweep_tol`` (the flow tightens it)
    steps : int, optional        start from this N, known to be accurate at λ0 (a plan that
                                 goes on from another's end), instead of choosing it
    smoothing : float, optional  with it, the sweeps compute the objectives' gradients too, ε
                                 being the length's smoothing (the null-space descent)

    Raises
    ------
    ValueError
        The sweep at λ0 is not finite with any N, or cannot reach ``sweep_tol``.
    """

    def __init__(self, problem, weights, options: PlanOptions, lam0: np.ndarray, *,
                 sweep_tol: float | None = None, steps: int | None = None,
                 smoothing: float | None = None):
        self.problem, self.weights = problem, weights
        self.tableau = get_tableau(options.integrator)
        self.tol = options.sweep_tol if sweep_tol is None else sweep_tol
        self.max_steps = options.max_steps
        self.automatic = options.steps is None
        self.at_floor = False  # refinement reached the round-off floor above the target
        self.sweeps = 0
        self.gradients, self.smoothing = smoothing is not None, smoothing or 0.0
        if steps is not None:
            self.steps = int(steps)
        elif self.automatic:
            self.steps, _, self.sweeps = choose_steps(problem, weights, lam0, self.tableau,
                                                      self.tol, self.max_steps)
        else:
            self.steps = options.steps
        self._checked_at, self._checked_iteration, self._travelled = lam0.copy(), 0, 0.0

    #: the iterates' sweeps record x(t_k) and Z(t_k) (the constraints' samples)
    record = False

    def sweep(self, lam: np.ndarray, steps: int | None = None, *, record: bool = False
              ) -> SweepResult:
        self.sweeps += 1
        return run_sweep(self.problem, self.weights, lam, steps=steps or self.steps,
                         tableau=self.tableau, smoothing=self.smoothing,
                         gradients=self.gradients, record=record, record_sensitivities=record)

    def evaluate(self, lam: np.ndarray, where: str) -> Evaluation:
        """e and J at λ from one sweep; :class:`PlanStop` (diverged) when not finite."""
        ev = evaluation(self.problem, lam, self.sweep(lam, record=self.record))
        if ev is None:
            raise PlanStop(Status.DIVERGED, f"non-finite sweep {where}")
        return ev

    def accuracy(self, ev: Evaluation) -> float:
        """Step-doubling estimate of the sweep error at ``ev`` (one sweep with 2N steps)."""
        fine = self.sweep(ev.lam, 2 * ev.sweep.steps)
        estimate = richardson_error(ev.sweep, fine, self.tableau.order)
        return estimate if math.isfinite(estimate) else math.inf

    def due(self, iteration: int, converged: bool) -> bool:
        """Whether the Euler iteration should verify N now (module docstring)."""
        scale = 1.0 + norm2(self._checked_at)
        return self.automatic and (converged or iteration - self._checked_iteration
                                   >= RECHECK_EVERY or self._travelled > RECHECK_DISTANCE * scale)

    def moved(self, distance: float) -> None:
        """λ moved by ``distance`` (the norm of a step)."""
        self._travelled += distance

    def refine(self, ev: Evaluation, accuracy: float, where: str, *, iteration: int = 0
               ) -> bool:
        """Refine N if ``accuracy`` exceeds REFINE_FACTOR × tol; True when it did (evaluate the
        iterate again). Raises :class:`PlanStop` (inaccurate) when N may not grow."""
        self._checked_at, self._checked_iteration, self._travelled = ev.lam.copy(), iteration, 0.0
        if not self.automatic or self.at_floor or accuracy <= REFINE_FACTOR * self.tol:
            return False
        at = f"{where} (‖λ‖ = {norm2(ev.lam):.3g})"
        if 2 * self.steps > self.max_steps:
            raise PlanStop(Status.INACCURATE, f"{at} the sweep needs more than max_steps = "
                           f"{self.max_steps} steps (estimated error {accuracy:.3g} with "
                           f"{self.steps})")
        try:
            self.steps, estimate, used = refine_steps(self.problem, self.weights, ev.lam,
                                                      self.tableau, self.tol, 2 * self.steps,
                                                      self.max_steps)
        except ValueError as exc:
            raise PlanStop(Status.INACCURATE, f"{at}: {exc}") from None
        self.sweeps += used
        # refine_steps stops (and warns) at the round-off floor: accept it from now on
        self.at_floor = estimate > REFINE_FACTOR * self.tol
        return True

    def coarsen(self, ev: Evaluation) -> None:
        """Halve N when half as many steps meet the target at ``ev`` (λ may have left a region
        that needed many)."""
        if self.steps > N_MIN:
            coarse = self.sweep(ev.lam, self.steps // 2)
            if richardson_error(coarse, ev.sweep, self.tableau.order) <= self.tol:
                self.steps //= 2
