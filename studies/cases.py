"""A study expanded into cases: one planning problem × weighting × method × initial guess each.

Expansion order (fixed; :attr:`Case.index` is the position in it), outermost first::

    target  ×  x0  ×  a3 (an MJCF robot's momentum)  ×  T  ×  weighting  ×  (method, γ)  ×  guess

- targets: grid — φ, then x, then y (row-major over ``phi × x × y``); random — in drawing
  order (each point crossed with ``phi`` unless ``phi_range`` gives it its own φ); list — as
  listed;
- weightings: the named ones as listed, then ``random-000`` …, then the families as listed,
  each α as listed;
- methods: each Euler γ as listed, then the flow, in the order of ``[method] kind``;
- guesses: in the order of ``[initial_guess] kinds``, ``"random"`` expanding to
  ``random-0`` … ``random-(k−1)``.

Randomness comes from the study seed only, one independent stream per purpose
(``default_rng([seed, stream])``), so adding random guesses does not change the sampled targets
or weightings:

==========  ======================================================================
stream 0    random targets (``[targets] kind = "random"``)
stream 1    random weightings (:func:`gljmpa.studies.sampler.sample_weights`)
stream 2    random guess k: ``default_rng([seed, 2, k])``, the same vector for every problem
            (of the same size s)
==========  ======================================================================

A target outside the arm's reach (possible for grid and list targets) is not an error: its
cases are kept with :attr:`Case.rejected` set to the reason, so that the table records them.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, replace

import numpy as np

from gljmpa.models.end_branch import end_branch_starts
from gljmpa.models.mjcf_example import example_lambda0
from gljmpa.models.names import CONSTRAINT_MODES
from gljmpa.models.paper import paper_lambda0, paper_problem
from gljmpa.models.robot import model_from_dict
from gljmpa.models.robot_constraints import constrained_problem
from gljmpa.models.src_ik import BRANCHES, ik_solutions
from gljmpa.models.src_params import SRCParameters
from gljmpa.planner.basis import FourierBasis
from gljmpa.planner.problem import MAX_COEFFICIENTS, PlanningProblem
from gljmpa.planner.weights import LagrangianWeights, named_weights

from .sampler import family_weights, sample_weights, weighting_from_spec, weighting_spec
from .spec import StudySpec

#: Random streams under the study seed (module docstring).
TARGET_STREAM, WEIGHTING_STREAM, GUESS_STREAM = 0, 1, 2

#: Hex digits of the case and problem keys (sha1 of canonical JSON).
KEY_DIGITS = 16


def end_branch_search(guess: str) -> str | None:
    """The ``--end-branch`` choice a search guess plans, None for a guess of one λ0:
    ``"auto"`` → ``"auto"`` (every branch), ``"auto-<branch>"`` → that branch (its windings)."""
    if guess == "auto":
        return "auto"
    branch = guess.removeprefix("auto-")
    return branch if branch != guess and branch in BRANCHES else None


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _digest(value) -> str:
    return hashlib.sha1(_canonical(value).encode("utf-8")).hexdigest()[:KEY_DIGITS]


def _floats(values) -> tuple[float, ...]:
    return tuple(float(v) + 0.0 for v in values)  # + 0.0: −0.0 → 0.0, one key per value


@dataclass(frozen=True)
class Case:
    """One planning run of a study, every axis value flat and JSON-able.

    Attributes
    ----------
    index : int                position in the expansion (module docstring)
    key : str                  16 hex digits of sha1 of the case's parameters (every field
                               below but ``rejected``), independent of ``index``
    problem_key : str          the same of the problem part (model, target, x0, a3 or
                               momentum, T, harmonics; an MJCF robot's text by its digest)
    model : str                ``"src"``, or the MJCF robot as the study names it
    target : (r,) tuple        y_d (the SRC's (φ, x_e, y_e))
    x0 : (n,) tuple            initial state (the SRC's (φ, θ1, θ2))
    a3 : float or None         the SRC's angular momentum (None for an MJCF robot)
    T : float                  horizon
    harmonics : int            Fourier harmonics per input
    weighting : dict           :func:`gljmpa.studies.sampler.weighting_spec` (read-only)
    weighting_name : str
    method : str               ``"euler"`` or ``"flow"``
    gamma : float or None      Euler step γ (None for the flow)
    tol : float, max_iter : int, max_steps : int   stopping tolerance, caps (PlanOptions)
    guess : str                ``"paper"``, ``"zero"``, ``"random-k"``, ``"elbow-up"``,
                               ``"elbow-down"``, or a search (:func:`end_branch_search`):
                               ``"auto"`` (every branch and winding, the best converged plan
                               kept), ``"auto-elbow-up"``, ``"auto-elbow-down"`` (that
                               branch's windings)
    guess_seed : int or None   the study seed, for random guesses only
    guess_scale : float or None   standard deviation of a random guess's coefficients
    rejected : str or None     why the case cannot run (e.g. an unreachable target)
    momentum : tuple or None   an MJCF robot's momentum (planar (a3,); spatial L)
    robot : dict or None       an MJCF robot's description (MJCFRobot.to_dict), so that a
                               worker rebuilds it without the study's files
    objective : str or None    the null-space descent's objective (None: the plain plan; then
                               not in the key, so plain cases keep the keys they had)
    constraints : str          ``"auto"`` (the robot's limits imposed, as ``gljmpa plan``) or
                               ``"none"``; an MJCF robot's "auto" is in the problem key with
                               ``limits`` ("none" is not: its cases keep the keys they had);
                               the SRC declares no limits, so it is not in its key
    limits : dict or None      with "auto", the MJCF robot's example's ``[limits]`` table
    """

    index: int
    key: str
    problem_key: str
    model: str
    target: tuple[float, ...]
    x0: tuple[float, ...]
    a3: float | None
    T: float
    harmonics: int
    weighting: dict
    weighting_name: str
    method: str
    gamma: float | None
    tol: float
    max_iter: int
    guess: str
    max_steps: int = 4096
    guess_seed: int | None = None
    guess_scale: float | None = None
    rejected: str | None = None
    max_coefficients: int = MAX_COEFFICIENTS  # a size guard only: not part of the key
    momentum: tuple[float, ...] | None = None
    robot: dict | None = None  # in the key by its text's digest (problem_parameters)
    robot_digest: str = ""  # that digest, when the expansion computed it once for all cases
    objective: str | None = None
    constraints: str = CONSTRAINT_MODES[0]
    limits: dict | None = None

    def __hash__(self) -> int:  # the weighting dict is unhashable; the key stands for it all
        return hash(self.key)

    def parameters(self) -> dict:
        """The case's parameters, the content of :attr:`key` (JSON-able)."""
        return {
            "problem": self.problem_parameters(),
            "weighting": self.weighting, "method": self.method, "gamma": self.gamma,
            "tol": self.tol, "max_iter": self.max_iter, "max_steps": self.max_steps,
            "guess": self.guess,
            "guess_seed": self.guess_seed, "guess_scale": self.guess_scale,
            **({"objective": self.objective} if self.objective is not None else {}),
        }

    def problem_parameters(self) -> dict:
        """The problem part, the content of :attr:`problem_key`."""
        if self.robot is None:
            return {"model": self.model, "target": list(self.target), "x0": list(self.x0),
                    "a3": self.a3, "T": self.T, "harmonics": self.harmonics}
        constrained = ({"constraints": self.constraints, "limits": self.limits or {}}
                       if self.constraints != "none" else {})
        return {"model": self.model, "robot": self.robot_digest or _digest(self.robot),
                "target": list(self.target),
                "x0": list(self.x0), "momentum": list(self.momentum), "T": self.T,
                "harmonics": self.harmonics, **constrained}

    def problem(self) -> PlanningProblem:
        """The planning problem (the paper's SRC problem, or the MJCF robot's, with this case's
        values), with the constraints :attr:`constraints` asks for, built as ``gljmpa plan``
        builds them (:func:`gljmpa.models.robot_constraints.constrained_problem`; the SRC's
        problem has none).

        Its ``lambda0`` is the paper's (the robot example's); pass :meth:`lambda0` to the
        planner.

        Raises
        ------
        ValueError
            A rejected case (the message gives the reason).
        """
        if self.rejected is not None:
            raise ValueError(f"case {self.key} is rejected: {self.rejected}")
        if self.robot is not None:
            robot = model_from_dict({**self.robot, "momentum": list(self.momentum)})
            basis = FourierBasis(T=self.T, harmonics=self.harmonics)
            problem = robot.problem(x0=self.x0, y_d=self.target, T=self.T,
                                    harmonics=self.harmonics,
                                    lambda0=example_lambda0(robot.system.m, basis),
                                    name=f"{robot.name}: case {self.index}",
                                    max_coefficients=self.max_coefficients)
        else:
            problem = paper_problem(a3=self.a3, T=self.T, x0=self.x0, y_d=self.target,
                                    harmonics=self.harmonics,
                                    max_coefficients=self.max_coefficients)
        return constrained_problem(problem, self.constraints, example=self.limits)

    def weights(self) -> LagrangianWeights:
        """The weighting, rebuilt from its spec."""
        return weighting_from_spec(self.weighting)

    def lambda0(self, problem: PlanningProblem) -> np.ndarray:
        """The initial guess λ0, (s,), for ``problem`` (from :meth:`problem`).

        ``paper``: the paper's λ0 (u1 = u2 = 0.04 sin ωt); ``zero``; ``random-k``:
        ``guess_scale · N(0, I)`` from ``default_rng([guess_seed, 2, k])``, the same for every
        problem; ``elbow-up`` / ``elbow-down``:
        :func:`gljmpa.planner.warm_start.straight_line_lambda` towards the branch's IK solution
        lifted nearest to x0.
        """
        s = problem.s
        if self.guess == "paper":
            if self.robot is not None:
                lam0 = example_lambda0(problem.system.m, problem.basis)
                return np.zeros(s) if lam0 is None else lam0
            return paper_lambda0(self.harmonics)
        if self.guess == "zero":
            return np.zeros(s)
        if self.guess.startswith("random-"):
            k = int(self.guess.removeprefix("random-"))
            rng = np.random.default_rng([self.guess_seed, GUESS_STREAM, k])
            return self.guess_scale * rng.standard_normal(s)
        if self.guess in BRANCHES:  # the straight line to the branch's nearest end state
            return end_branch_starts(problem, self.guess, windings=0)[0].lambda0
        if end_branch_search(self.guess) is not None:
            raise ValueError(f"case {self.key}: guess {self.guess!r} is several starts "
                             "(gljmpa.models.end_branch.end_branch_starts), not one λ0")
        raise ValueError(f"case {self.key}: unknown guess {self.guess!r}")

    def row(self) -> dict:
        """Flat columns for a table: scalars as they are, lists and dicts as JSON strings.

        ``key`` is left out: the engine (studies.engine) writes the task key, this case's
        :attr:`key`, in its own ``key`` column.
        """
        spatial = len(self.target) == 6  # (rotation vector, end effector): a spatial robot's
        phi = math.hypot(*self.target[:3]) if spatial else self.target[0]
        ee = self.target[3:5] if spatial else self.target[1:3]
        return {
            "index": self.index, "problem_key": self.problem_key, "model": self.model,
            "target_phi": phi, "target_x": ee[0], "target_y": ee[1],
            "target": json.dumps(list(self.target)),
            "momentum": None if self.momentum is None else json.dumps(list(self.momentum)),
            "x0": json.dumps(list(self.x0)), "a3": self.a3,
            "T": self.T, "harmonics": self.harmonics, "weighting_name": self.weighting_name,
            "weighting": _canonical(self.weighting), "method": self.method,
            "gamma": self.gamma, "tol": self.tol, "max_iter": self.max_iter,
            "max_steps": self.max_steps, "objective": self.objective or "none",
            "guess": self.guess, "rejected": self.rejected, "constraints": self.constraints,
        }


# -- the axes ---------------------------------------------------------------------------------


def _targets(spec: StudySpec, reach: tuple[float, float, tuple[float, float]]
             ) -> list[tuple[float, ...]]:
    """The targets, in expansion order; ``reach`` = (inner, outer, centre): the planar arm's
    annulus in the base frame, where random targets are drawn."""
    axes = spec.targets
    if axes.kind == "grid":
        return [_floats((phi, x, y)) for phi in axes.phi for x in axes.x for y in axes.y]
    if axes.kind == "list":
        return [_floats(point) for point in axes.points]
    # uniform by area in the annulus inner <= r <= outer: r² uniform on [inner², outer²]
    rng = np.random.default_rng([spec.study.seed, TARGET_STREAM])
    inner, outer, (cx, cy) = reach
    out = []
    for _ in range(axes.count):
        radius = math.sqrt(rng.uniform(inner**2, outer**2))
        angle = rng.uniform(-math.pi, math.pi)
        x, y = cx + radius * math.cos(angle), cy + radius * math.sin(angle)
        if axes.phi_range is not None:
            out.append(_floats((rng.uniform(*axes.phi_range), x, y)))
        else:
            out.extend(_floats((phi, x, y)) for phi in axes.phi)
    return out


def _weightings(spec: StudySpec, n: int, m: int) -> list[tuple[str, dict]]:
    """(name, spec) of every weighting, in expansion order, for a system of n states and m
    inputs."""
    axes = spec.weightings
    weights = [named_weights(name, n, m) for name in axes.named]
    rng = np.random.default_rng([spec.study.seed, WEIGHTING_STREAM])
    weights += sample_weights(rng, n, m, axes.random, prefix="random")
    weights += [family_weights(f.family, alpha) for f in axes.families for alpha in f.alpha]
    return [(w.name, weighting_spec(w)) for w in weights]


def _methods(spec: StudySpec) -> list[tuple[str, float | None, str | None]]:
    """(method, γ, objective) in the order kind × γ × objective."""
    out: list[tuple[str, float | None, str | None]] = []
    objectives = [None if o == "none" else o for o in spec.method.objective]
    for kind in spec.method.kind:
        gammas = [float(g) for g in spec.method.gamma] if kind == "euler" else [None]
        out += [(kind, gamma, objective) for gamma in gammas for objective in objectives]
    return out


def _guesses(spec: StudySpec) -> list[str]:
    out = []
    for kind in spec.initial_guess.kinds:
        if kind == "random":
            out += [f"random-{k}" for k in range(spec.initial_guess.random)]
        else:
            out.append(kind)
    return out


def _rejection(target, params: SRCParameters | None, system=None) -> str | None:
    """Why ``target`` cannot be planned for (the SRC's IK, or the robot's reach check), or
    None."""
    try:
        if params is not None:
            ik_solutions(target, params)
        elif system.target_check is not None:
            system.target_check(np.asarray(target, dtype=float))
    except ValueError as exc:
        return str(exc)
    return None


def expand_cases(spec: StudySpec) -> list[Case]:
    """All cases of a study, in the fixed order of the module docstring; deterministic.

    Parameters
    ----------
    spec : StudySpec
        From :func:`gljmpa.studies.spec.load_study` or :func:`gljmpa.studies.spec.parse_study`.

    Returns
    -------
    list of Case
        Cases of unreachable targets included, with ``rejected`` set.
    """
    if spec.case_count > spec.study.max_cases:  # a spec built in code, not parsed
        raise ValueError(f"the study expands to {spec.case_count:,} cases, above the limit of "
                         f"{spec.study.max_cases:,} (StudyInfo.max_cases raises it)")
    robot = spec.problem.robot
    if robot is None:
        params, system = SRCParameters(), None
        reach = (*params.reach, (0.0, 0.0))
        momenta = [{"a3": float(a3) + 0.0} for a3 in spec.problem.a3]
        n, m = 3, 2
    else:
        params, system = None, model_from_dict(robot).system
        arm = system.model.reach
        reach = (arm.inner, arm.outer, (float(arm.centre[0]), float(arm.centre[1])))
        momenta = [{"momentum": list(_floats(v))} for v in spec.problem.momentum]
        n, m = system.n, system.m
    seed = spec.study.seed
    targets = _targets(spec, reach)
    weightings = _weightings(spec, n, m)
    methods = _methods(spec)
    guesses = _guesses(spec)
    cases: list[Case] = []
    robot_digest = "" if robot is None else _digest(robot)  # once, not once per case
    for target in targets:
        rejected = _rejection(target, params, system)
        for x0 in spec.problem.x0:
            for momentum in momenta:
                for T in spec.problem.T:
                    problem = {"model": spec.problem.model, "target": list(target),
                               "x0": list(_floats(x0)), **momentum,
                               "T": float(T) + 0.0, "harmonics": int(spec.problem.harmonics)}
                    problem_key = None  # Case.problem_parameters' digest, of the first case
                    for weighting_name, weighting in weightings:
                        for method, gamma, objective in methods:
                            for guess in guesses:
                                random = guess.startswith("random-")
                                case = Case(
                                    index=len(cases), key="", problem_key="",
                                    model=problem["model"], target=target,
                                    x0=tuple(problem["x0"]), a3=problem.get("a3"),
                                    momentum=(tuple(problem["momentum"]) if robot is not None
                                              else None),
                                    robot=robot, robot_digest=robot_digest, T=problem["T"],
                                    harmonics=problem["harmonics"], weighting=weighting,
                                    weighting_name=weighting_name, method=method,
                                    gamma=gamma, tol=float(spec.method.tol),
                                    max_iter=int(spec.method.max_iter),
                                    max_steps=int(spec.method.max_steps), guess=guess,
                                    guess_seed=seed if random else None,
                                    guess_scale=(float(spec.initial_guess.scale) if random
                                                 else None),
                                    rejected=rejected, objective=objective,
                                    constraints=spec.problem.constraints,
                                    limits=spec.problem.limits,
                                    max_coefficients=spec.problem.max_coefficients)
                                if problem_key is None:
                                    problem_key = _digest(case.problem_parameters())
                                case = replace(case, problem_key=problem_key)
                                cases.append(replace(case, key=_digest(case.parameters())))
    return cases


def problem_keys(cases: list[Case]) -> list[str]:
    """The distinct :attr:`Case.problem_key` values, in order of first appearance."""
    return list(dict.fromkeys(case.problem_key for case in cases))
