"""The study file: which planning problems, weightings, methods and initial guesses to run.

A study is a TOML file (read with the standard library's :mod:`tomllib`); every table but
``[study]`` and ``[targets]`` may be left out, and every key but those marked *required* has the
default shown. A list-valued key also takes a single value, meaning a one-element list; lists
must not be empty nor repeat a value (repeats would be the same case twice)::

    [study]
    name = "default"           # required; names the study in reports and its default folder
                               # study_<name>: letters, digits, '.', '_', '-' only
    seed = 2026                # required, integer >= 0; all randomness derives from it
    max_cases = 100000         # the study may expand to at most this many cases

    [problem]
    model = "src"              # "src": the SRC space robot's model (17), the paper's; or a
                               # free-floating robot's MJCF: a shipped name (ssrms) or a path
                               # (relative to the study file), its reduced model derived
    # ee_site = "ee"           # an MJCF robot's end-effector site (default: its example's)
    harmonics = 2              # Fourier harmonics per input, integer >= 0
    max_coefficients = 2000    # s = m (2 harmonics + 1) may be at most this
    x0 = [[0.0, 0.0, 0.39269908169872414]]   # initial states (φ, θ1, θ2); one [φ, θ1, θ2] is
                                             # one state. Default: the paper's (0, 0, π/8);
                                             # an MJCF robot's: its example's
    a3 = [0.02]                # the SRC's angular momenta [kg m²/s]
    # momentum = [[0.02]]      # an MJCF robot's momenta instead (planar: [a3]; spatial: L,
                               # 3 numbers); default: its example's
    T = [20.0]                 # horizons [s], > 0 (an MJCF robot's default: its example's)
    constraints = "auto"       # "auto", as `gljmpa plan`: impose the robot's limits (its
                               # MJCF's joint ranges, its example's [limits]: rate,
                               # clearance; the SRC declares none, its plans unchanged);
                               # "none": the unconstrained plans

    [targets]                  # required (an MJCF robot's: its output y's size; grid and
                               # random for planar robots only)
    kind = "grid"              # required: "grid" | "random" | "list"
    x = [0.3, 0.6, 0.9]        # grid: the Cartesian grid phi × x × y of end-effector targets
    y = [-0.4, 0.0, 0.4]       #       (base frame); points outside the reach become rejected
    phi = [0.0]                # grid, random: target base angles (default [0.0])
    # random: count = 8        # required; points uniform by area in the reach annulus,
    #         phi_range = [-0.3, 0.3]   # each with φ uniform in the range (instead of phi)
    # list:   points = [[0.0, 0.6, 0.0], ...]   # required; [φ, x_e, y_e] each (no phi key)

    [weightings]
    named = "all"              # Table I names, or "all" (the default); [] for none
    random = 0                 # sampled constant weightings (studies.sampler), the same set
                               # for every problem
    families = []              # e.g. [{ family = "AB", alpha = [0.25, 0.5] }], alpha in [0, 1]

    [method]
    kind = ["euler"]           # "euler" (iteration (13)) and/or "flow" (its limit (12))
    gamma = [0.02]             # γ in (0, 1]; Euler only (an error when kind has no "euler")
    tol = 1e-6                 # stop when ‖e‖ <= tol, > 0
    max_iter = 5000            # Euler iteration cap, integer >= 0
    max_steps = 4096           # cap of the sweep's step count; a case needing more stops as
                               # "inaccurate" (λ running away), integer >= 8
    objective = ["none"]       # after ‖e‖ <= tol, the null-space descent of "length",
                               # "energy" or "kinetic" (gljmpa.planner.descent); "none": the
                               # plain plan. Several values are an axis

    [initial_guess]
    kinds = ["paper"]          # "paper", "zero", "random", "elbow-up", "elbow-down" (the
                               # straight line to the branch's nearest end state; the SRC's;
                               # "paper": an MJCF robot's example guess), searches of several
                               # starts, the best converged plan kept (gljmpa.models.end_branch,
                               # the SRC's): "auto" (every branch and winding),
                               # "auto-elbow-up", "auto-elbow-down" (that branch's windings)
    random = 2                 # seeded random λ0 when kinds has "random", integer >= 1
    scale = 0.05               # random λ0 ~ N(0, scale²) per coefficient, > 0

    [optimizer]
    enabled = false            # run the optimiser stage too (the SRC only)
    random_starts = 4          # its random starts, integer >= 0
    plan_starts = 2            # per IK branch, the shortest converged GLJMPA solutions of the
                               # problem to start from, integer >= 0
    lifts = 1                  # straight-line warm starts to the branch's end states with each
                               # joint wound by up to this many turns, integer >= 0

Errors are :class:`StudyFileError` naming the file and the line: tomllib's syntax errors keep
their line; for a value the study cannot use, the line of its ``key =`` (else of its table's
header) is found by scanning the text.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gljmpa.models.names import CONSTRAINT_MODES
from gljmpa.models.paper_values import A3, HARMONICS, X0
from gljmpa.models.paper_values import T as PAPER_T
from gljmpa.planner.checks import check_compile, check_sweep
from gljmpa.planner.input_file import InputFileError, MissingInputFile, read_input
from gljmpa.planner.names import MAX_COEFFICIENTS, OBJECTIVES, TABLE_I
from gljmpa.planner.options import PlanOptions
from gljmpa.planner.tableau import get_tableau

from .sampler import FAMILIES

#: The study shipped with gljmpa (``gljmpa study`` with no file).
DEFAULT_STUDY = Path(__file__).resolve().parent / "default.toml"
#: The studies shipped with gljmpa, by name (``gljmpa study descent``).
SHIPPED_STUDIES = {"default": DEFAULT_STUDY,
                   "descent": Path(__file__).resolve().parent / "descent.toml"}


def study_path(name_or_path: str | Path | None) -> Path:
    """The study file meant: None → the default study; a path that exists; else a shipped
    study's name (``default``, ``descent``); else the path (reading it names the problem)."""
    if name_or_path is None:
        return DEFAULT_STUDY
    path = Path(name_or_path)
    if not path.exists() and str(name_or_path) in SHIPPED_STUDIES:
        return SHIPPED_STUDIES[str(name_or_path)]
    return path

#: The hand-derived model; any other [problem] model names an MJCF robot.
SRC = "src"
TARGET_KINDS = ("grid", "random", "list")
METHODS = ("euler", "flow")
GUESS_KINDS = ("paper", "zero", "random", "elbow-up", "elbow-down", "auto", "auto-elbow-up",
               "auto-elbow-down")
#: [method] objective: "none" or a descent objective of gljmpa.planner.descent.
STUDY_OBJECTIVES = ("none", *OBJECTIVES)

#: The keys of each table; per target kind, the keys that kind takes.
TABLE_KEYS = {
    "study": ("name", "seed", "max_cases"),
    "problem": ("model", "ee_site", "harmonics", "max_coefficients", "x0", "a3", "momentum",
                "T", "constraints"),
    "targets": ("kind", "x", "y", "phi", "count", "phi_range", "points"),
    "weightings": ("named", "random", "families"),
    "method": ("kind", "gamma", "tol", "max_iter", "max_steps", "objective"),
    "initial_guess": ("kinds", "random", "scale"),
    "optimizer": ("enabled", "random_starts", "plan_starts", "lifts"),
}
TARGET_KEYS = {
    "grid": ("kind", "x", "y", "phi"),
    "random": ("kind", "count", "phi", "phi_range"),
    "list": ("kind", "points"),
}
FAMILY_KEYS = ("family", "alpha")

#: Random guesses when kinds has "random" and [initial_guess] random is not given.
DEFAULT_RANDOM_GUESSES = 2


class StudyFileError(ValueError):
    """A study file that cannot be read or used; the message names the file and the line.

    Attributes
    ----------
    source : str     the file (or ``"<string>"``)
    line : int or None   1-based line of the offending value, when known
    reason : str     the message without the location
    """

    def __init__(self, source: str, line: int | None, reason: str):
        self.source, self.line, self.reason = source, line, reason
        where = f"{source}, line {line}" if line is not None else source
        super().__init__(f"{where}: {reason}")


# -- the description --------------------------------------------------------------------------


#: Cases a study may have unless ``[study] max_cases`` says more.
MAX_CASES = 100_000

#: A study's name names its default output folder study_<name>: a plain name only.
PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class StudyInfo:
    name: str  # the study's name: letters, digits, '.', '_', '-' (it names a folder)
    seed: int  # root of all randomness, >= 0
    max_cases: int = MAX_CASES  # the expansion may have at most this many cases


@dataclass(frozen=True)
class ProblemAxes:
    model: str = SRC  # "src", or an MJCF robot as the study file names it
    harmonics: int = HARMONICS  # Fourier harmonics per input, >= 0
    max_coefficients: int = MAX_COEFFICIENTS  # s = m (2 harmonics + 1) may be at most this
    x0: tuple[tuple[float, ...], ...] = (tuple(X0),)  # initial states, each (n,)
    a3: tuple[float, ...] = (A3,)  # the SRC's angular momenta [kg m²/s]
    T: tuple[float, ...] = (PAPER_T,)  # horizons [s], > 0
    momentum: tuple[tuple[float, ...], ...] = ()  # an MJCF robot's momenta, each (1,) or (3,)
    robot: dict | None = None  # an MJCF robot's description (MJCFRobot.to_dict), read once
    constraints: str = CONSTRAINT_MODES[0]  # "auto": the robot's limits imposed; "none"
    limits: dict | None = None  # with "auto", an MJCF robot's example's [limits] table

    @property
    def momenta(self) -> int:
        """How many momenta the study crosses: a3's (the SRC) or momentum's."""
        return len(self.a3) if self.robot is None else len(self.momentum)


@dataclass(frozen=True)
class TargetAxes:
    kind: str  # "grid", "random" or "list"
    phi: tuple[float, ...] = (0.0,)  # grid, random (without phi_range): base angles
    x: tuple[float, ...] = ()  # grid: end-effector x_e values (base frame) [m]
    y: tuple[float, ...] = ()  # grid: end-effector y_e values [m]
    count: int = 0  # random: number of points in the reach annulus
    phi_range: tuple[float, float] | None = None  # random: φ uniform in [lo, hi] per point
    points: tuple[tuple[float, float, float], ...] = ()  # list: (φ, x_e, y_e) targets


@dataclass(frozen=True)
class FamilyAxis:
    family: str  # one of studies.sampler.FAMILIES
    alpha: tuple[float, ...]  # family parameters, each in [0, 1]


@dataclass(frozen=True)
class WeightingAxes:
    named: tuple[str, ...] = TABLE_I  # Table I names
    random: int = 0  # sampled constant weightings, >= 0
    families: tuple[FamilyAxis, ...] = ()


@dataclass(frozen=True)
class MethodAxes:
    kind: tuple[str, ...] = ("euler",)  # "euler" and/or "flow"
    gamma: tuple[float, ...] = (0.02,)  # Euler step γ, each in (0, 1]
    tol: float = 1e-6  # stopping tolerance on ‖e‖, > 0
    max_iter: int = 5000  # Euler iteration cap, >= 0
    max_steps: int = 4096  # cap of the sweep's step count, >= 8
    objective: tuple[str, ...] = ("none",)  # "none" and/or descent objectives


@dataclass(frozen=True)
class GuessAxes:
    kinds: tuple[str, ...] = ("paper",)  # of GUESS_KINDS
    random: int = 0  # random guesses (0 unless kinds has "random")
    scale: float = 0.05  # standard deviation of a random λ0 coefficient, > 0


@dataclass(frozen=True)
class OptimizerSpec:
    enabled: bool = False  # run the optimiser stage
    random_starts: int = 4  # its random starts, >= 0
    plan_starts: int = 2  # per branch, the shortest converged GLJMPA solutions started from
    lifts: int = 1  # straight-line warm starts to end states wound by up to this many turns


@dataclass(frozen=True)
class StudySpec:
    """A parsed, validated study file. Build with :func:`load_study` or :func:`parse_study`."""

    study: StudyInfo
    targets: TargetAxes
    problem: ProblemAxes = ProblemAxes()
    weightings: WeightingAxes = WeightingAxes()
    method: MethodAxes = MethodAxes()
    initial_guess: GuessAxes = GuessAxes()
    optimizer: OptimizerSpec = OptimizerSpec()
    source: str = "<string>"  # where it was read from

    @property
    def case_count(self) -> int:
        """How many cases the study expands to (:func:`gljmpa.studies.cases.expand_cases`),
        counted without building them."""
        t = self.targets
        targets = {"grid": len(t.phi) * len(t.x) * len(t.y), "list": len(t.points),
                   "random": t.count * (1 if t.phi_range is not None else len(t.phi))}[t.kind]
        w = self.weightings
        weightings = len(w.named) + w.random + sum(len(f.alpha) for f in w.families)
        methods = sum(len(self.method.gamma) if kind == "euler" else 1
                      for kind in self.method.kind) * len(self.method.objective)
        guesses = sum(self.initial_guess.random if kind == "random" else 1
                      for kind in self.initial_guess.kinds)
        p = self.problem
        return targets * len(p.x0) * p.momenta * len(p.T) * weightings * methods * guesses

    def to_dict(self) -> dict:
        """JSON-able: nested dicts, tuples as lists (for recording the study with its results)."""
        return dataclasses.asdict(self)


# -- locating lines ---------------------------------------------------------------------------

_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")


def _unquote(name: str) -> str:
    name = name.strip()
    if len(name) >= 2 and name[0] == name[-1] and name[0] in "\"'":
        return name[1:-1]
    return name


class _Locator:
    """Finds the line of a table's header or of a ``key =`` inside it, by scanning the text.

    Only headers of tables that the document really has switch the current table, so a line
    such as ``[0.3]`` inside a multi-line array is not taken for one.
    """

    def __init__(self, text: str, tables):
        self.lines = text.splitlines()
        self.tables = set(tables)

    def _sections(self):
        """Yield (line number, current table or None, line)."""
        current = None
        for number, line in enumerate(self.lines, start=1):
            match = _HEADER.match(line)
            if match and not line.lstrip().startswith("[["):
                name = _unquote(match.group(1))
                if name in self.tables:
                    current = name
                    yield number, current, None
                    continue
            yield number, current, line

    @staticmethod
    def _assigns(line: str, key: str) -> bool:
        return re.match(rf"^\s*[\"']?{re.escape(key)}[\"']?\s*=", line) is not None

    def header(self, table: str) -> int | None:
        for number, current, line in self._sections():
            if line is None and current == table:
                return number
        for number, current, line in self._sections():  # an inline table: `targets = {…}`
            if current is None and line is not None and self._assigns(line, table):
                return number
        return None

    def key(self, table: str, key: str | None = None, inner: str | None = None,
            occurrence: int = 0) -> int | None:
        """Line of ``key =`` in ``table`` (of the ``occurrence``-th ``inner =`` after it, for
        values inside inline tables); the table's header line when not found."""
        if key is None:
            return self.header(table)
        found = None
        for number, current, line in self._sections():
            if line is None:
                continue
            if (current == table and self._assigns(line, key)) or (
                    current is None and self._assigns(line, f"{table}.{key}")):
                found = number
                break
        if found is None:
            return self.header(table)
        if inner is None:
            return found
        seen = 0
        for number, current, line in self._sections():
            if number < found or line is None:
                continue
            if current != table and number > found:
                break
            if re.search(rf"(^|[{{,\s])[\"']?{re.escape(inner)}[\"']?\s*=", line):
                if seen == occurrence:
                    return number
                seen += 1
        return found


# -- reading values ---------------------------------------------------------------------------


class _Reader:
    def __init__(self, text: str, source: str, data: dict):
        self.source = source
        self.locate = _Locator(text, data.keys())
        self.data = data
        self.sizes = (3, 2, 2 * HARMONICS + 1)  # n, m, nb of the problem, set by _problem

    def fail(self, reason: str, table: str, key: str | None = None, **where) -> StudyFileError:
        return StudyFileError(self.source, self.locate.key(table, key, **where), reason)

    def table(self, name: str, *, required: bool = False) -> dict:
        value = self.data.get(name)
        if value is None:
            if required:
                raise StudyFileError(self.source, None, f"missing table [{name}]")
            return {}
        if not isinstance(value, dict):
            raise self.fail(f"[{name}] must be a table, got {type(value).__name__}", name)
        unknown = [key for key in value if key not in TABLE_KEYS[name]]
        if unknown:
            raise self.fail(f"unknown axis {unknown[0]!r} in [{name}]; expected one of "
                            f"{', '.join(TABLE_KEYS[name])}", name, unknown[0])
        return value

    # scalars
    def number(self, value, table: str, key: str, **where) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(f"{key} in [{table}] must be a number, got {value!r}", table, key,
                            **where)
        if not math.isfinite(value):
            raise self.fail(f"{key} in [{table}] must be finite, got {value!r}", table, key,
                            **where)
        return float(value) + 0.0  # + 0.0: −0.0 → 0.0

    def integer(self, value, table: str, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{key} in [{table}] must be an integer, got {value!r}", table, key)
        if value < minimum:
            raise self.fail(f"{key} in [{table}] must be >= {minimum}, got {value}", table, key)
        return value

    def string(self, value, table: str, key: str, choices=None) -> str:
        if not isinstance(value, str):
            raise self.fail(f"{key} in [{table}] must be a string, got {value!r}", table, key)
        if choices is not None and value not in choices:
            raise self.fail(f"unknown {key} {value!r} in [{table}]; expected one of "
                            f"{', '.join(choices)}", table, key)
        return value

    # lists
    def items(self, value, table: str, key: str, *, allow_empty: bool = False) -> list:
        items = value if isinstance(value, list) else [value]
        if not items and not allow_empty:
            raise self.fail(f"{key} in [{table}] must not be an empty list", table, key)
        return items

    def unique(self, items: list, table: str, key: str) -> tuple:
        seen = []
        for item in items:
            if item in seen:
                raise self.fail(f"{key} in [{table}] lists {item!r} twice", table, key)
            seen.append(item)
        return tuple(items)

    def numbers(self, value, table: str, key: str, *, size: int | None = None) -> tuple:
        numbers = [self.number(v, table, key) for v in self.items(value, table, key)]
        if size is not None and len(numbers) != size:
            raise self.fail(f"{key} in [{table}] must have {size} numbers, got {len(numbers)}",
                            table, key)
        return self.unique(numbers, table, key) if size is None else tuple(numbers)

    def vectors(self, value, table: str, key: str, size: int, what: str) -> tuple:
        if isinstance(value, list) and value and not isinstance(value[0], list):
            value = [value]  # one vector
        vectors = []
        for k, vec in enumerate(self.items(value, table, key), start=1):
            if not isinstance(vec, list):
                raise self.fail(f"{key} in [{table}]: entry {k} must be a list of {size} "
                                f"numbers ({what}), got {vec!r}", table, key)
            if len(vec) != size:
                raise self.fail(f"{key} in [{table}]: entry {k} has {len(vec)} numbers; "
                                f"{what} has {size}", table, key)
            vectors.append(tuple(self.number(v, table, key) for v in vec))
        return self.unique(vectors, table, key)

    def strings(self, value, table: str, key: str, choices, *, allow_empty: bool = False,
                normalise=lambda s: s, what: str | None = None) -> tuple:
        out = []
        for item in self.items(value, table, key, allow_empty=allow_empty):
            if not isinstance(item, str):
                raise self.fail(f"{key} in [{table}] must list strings, got {item!r}", table,
                                key)
            if normalise(item) not in choices:
                raise self.fail(f"unknown {what or key} {item!r} in [{table}] {key}; expected "
                                f"one of {', '.join(choices)}", table, key)
            out.append(normalise(item))
        return self.unique(out, table, key)


# -- the tables -------------------------------------------------------------------------------


def _study(rd: _Reader) -> StudyInfo:
    tab = rd.table("study", required=True)
    for key in ("name", "seed"):
        if key not in tab:
            raise rd.fail(f"missing {key} in [study]", "study")
    name = rd.string(tab["name"], "study", "name")
    if not name.strip():
        raise rd.fail("name in [study] must not be empty", "study", "name")
    if not PLAIN_NAME.fullmatch(name):
        raise rd.fail(f"name in [study] must be a plain name (letters, digits, '.', '_', '-', "
                      f"not starting with '.' or '-'): it names the output folder "
                      f"study_<name>, got {name!r}", "study", "name")
    max_cases = rd.integer(tab.get("max_cases", MAX_CASES), "study", "max_cases", 1)
    return StudyInfo(name=name, seed=rd.integer(tab["seed"], "study", "seed", 0),
                     max_cases=max_cases)


def _problem(rd: _Reader) -> ProblemAxes:
    tab = rd.table("problem")
    default = ProblemAxes()
    model = rd.string(tab.get("model", default.model), "problem", "model")
    if model == SRC and "ee_site" in tab:
        raise rd.fail("ee_site in [problem] is an MJCF robot's (the SRC's is fixed)", "problem",
                      "ee_site")
    ee_site = rd.string(tab["ee_site"], "problem", "ee_site") if "ee_site" in tab else None
    constraints = rd.string(tab.get("constraints", default.constraints), "problem",
                            "constraints", CONSTRAINT_MODES)
    robot, example = (None, {}) if model == SRC else _robot(rd, model, ee_site)
    harmonics = rd.integer(tab.get("harmonics", default.harmonics), "problem", "harmonics", 0)
    limit = rd.integer(tab.get("max_coefficients", MAX_COEFFICIENTS), "problem",
                       "max_coefficients", 1)
    m = 2 if robot is None else robot.system.m
    if m * (2 * harmonics + 1) > limit:
        raise rd.fail(f"harmonics = {harmonics} gives s = {m * (2 * harmonics + 1)} "
                      f"coefficients, above the limit of {limit} ([problem] max_coefficients "
                      "raises it)", "problem", "harmonics")
    rd.sizes = (3 if robot is None else robot.system.n, m, 2 * harmonics + 1)
    if robot is not None:  # the SRC's kernels are the package's own, compiled once
        try:
            check_compile(robot.system.n, m * (2 * harmonics + 1), "the study's robot")
        except ValueError as exc:
            raise rd.fail(str(exc), "problem", "harmonics") from None
    T = rd.numbers(tab["T"], "problem", "T") if "T" in tab else default.T
    for value in T:
        if value <= 0:
            raise rd.fail(f"T in [problem] must be > 0, got {value!r}", "problem", "T")
    if robot is None:
        if "momentum" in tab:
            raise rd.fail("momentum in [problem] is an MJCF robot's; the SRC's is a3",
                          "problem", "momentum")
        x0 = (rd.vectors(tab["x0"], "problem", "x0", 3, "the SRC state (φ, θ1, θ2)")
              if "x0" in tab else default.x0)
        a3 = rd.numbers(tab["a3"], "problem", "a3") if "a3" in tab else default.a3
        return ProblemAxes(model=model, harmonics=harmonics, max_coefficients=limit, x0=x0,
                           a3=a3, T=T, constraints=constraints)
    from gljmpa.models.mjcf_example import example_state

    if "a3" in tab:
        raise rd.fail("a3 in [problem] is the SRC's; an MJCF robot's is momentum = [[...]]",
                      "problem", "a3")
    system = robot.system
    n, size = system.n, len(robot.momentum)
    x0 = (rd.vectors(tab["x0"], "problem", "x0", n, f"the state ({', '.join(system.state_labels)})")
          if "x0" in tab else (tuple(example_state(robot, example)),))
    momentum = (rd.vectors(tab["momentum"], "problem", "momentum", size,
                           "the robot's momentum" + (" a3" if size == 1 else " L"))
                if "momentum" in tab else (tuple(robot.momentum),))
    if "T" not in tab and "horizon" in example:
        T = (float(example["horizon"]),)
    limits = dict(example.get("limits") or {}) if constraints == "auto" else None
    if limits is not None:
        _check_limits(rd, robot, x0, limits, "x0" in tab, harmonics)
    return ProblemAxes(model=model, harmonics=harmonics, max_coefficients=limit, x0=x0,
                       a3=(), T=T, momentum=momentum, robot=robot.to_dict(),
                       constraints=constraints, limits=limits)


def _check_limits(rd: _Reader, robot, x0s, limits: dict, x0_given: bool,
                  harmonics: int) -> None:
    """The robot's limits (``constraints = "auto"``) read as a case will read them, and every
    x0 inside them (a start outside cannot give an admissible plan): a one-line error at
    ``x0`` (or ``constraints``) before any planning."""
    from gljmpa.models.robot_constraints import constrained_problem

    for x0 in x0s:  # the target y(x0): reachable, and the limits do not depend on it
        problem = robot.problem(x0=x0, y_d=robot.system.k(np.asarray(x0, dtype=float)), T=1.0,
                                harmonics=harmonics)
        try:
            constrained_problem(problem, "auto", example=limits)
        except ValueError as exc:
            key = "x0" if str(exc).startswith(("x0", "at x0")) and x0_given else "constraints"
            raise rd.fail(f"[problem] constraints = \"auto\": {exc} (constraints = \"none\" "
                          "plans without the robot's limits)", "problem", key) from None


def _robot_system(problem: ProblemAxes):
    """The reduced model of ``problem``'s MJCF robot."""
    from gljmpa.models.robot import model_from_dict

    return model_from_dict(problem.robot).system


def _robot(rd: _Reader, model: str, ee_site: str | None):
    """(The MJCF robot ``model`` names, a shipped name or a path relative to the study file,
    with its example's end-effector site and momentum; that example); a one-line error at
    ``model``."""
    from gljmpa.models.mjcf_example import SHIPPED, model_path, read_example
    from gljmpa.models.mjcf_robot import MJCFRobot

    path = model_path(model)
    if model not in SHIPPED and not path.is_absolute() and rd.source != "<string>":
        path = Path(rd.source).resolve().parent / path
    try:
        example = read_example(path)
        robot = MJCFRobot.from_file(path, ee_site=ee_site or example.get("ee_site", "ee"),
                                    momentum=example.get("momentum"),
                                    name=example.get("name", path.stem))
    except ValueError as exc:
        raise rd.fail(f"model {model!r} in [problem]: {exc}", "problem", "model") from None
    return robot, example


def _targets(rd: _Reader, problem: ProblemAxes) -> TargetAxes:
    tab = rd.table("targets", required=True)
    if "kind" not in tab:
        raise rd.fail(f"missing kind in [targets]; expected one of {', '.join(TARGET_KINDS)}",
                      "targets")
    kind = rd.string(tab["kind"], "targets", "kind", TARGET_KINDS)
    for key in tab:
        if key not in TARGET_KEYS[kind]:
            raise rd.fail(f"{key!r} does not apply to [targets] kind = {kind!r}, which takes "
                          f"{', '.join(TARGET_KEYS[kind])}", "targets", key)
    required = {"grid": ("x", "y"), "random": ("count",), "list": ("points",)}[kind]
    for key in required:
        if key not in tab:
            raise rd.fail(f"missing {key} in [targets] (kind = {kind!r})", "targets", "kind")
    phi = rd.numbers(tab["phi"], "targets", "phi") if "phi" in tab else (0.0,)
    system = None if problem.robot is None else _robot_system(problem)
    if kind != "list" and system is not None and system.model.spatial:
        raise rd.fail(f'a spatial robot\'s targets are a list: kind = "list", points = '
                      f"[[{', '.join(system.output_labels)}], ...] (grid and random span a "
                      "planar robot's (φ, x_e, y_e))", "targets", "kind")
    if kind == "grid":
        return TargetAxes(kind=kind, phi=phi, x=rd.numbers(tab["x"], "targets", "x"),
                          y=rd.numbers(tab["y"], "targets", "y"))
    if kind == "list":
        what = ("a target (φ, x_e, y_e)" if system is None
                else f"a target ({', '.join(system.output_labels)})")
        points = rd.vectors(tab["points"], "targets", "points", 3 if system is None
                            else system.r, what)
        return TargetAxes(kind=kind, phi=(), points=points)
    count = rd.integer(tab["count"], "targets", "count", 1)
    phi_range = None
    if "phi_range" in tab:
        if "phi" in tab:
            raise rd.fail("give phi or phi_range in [targets], not both", "targets",
                          "phi_range")
        lo, hi = rd.numbers(tab["phi_range"], "targets", "phi_range", size=2)
        if lo > hi:
            raise rd.fail(f"phi_range in [targets] must be [lo, hi] with lo <= hi, got "
                          f"[{lo!r}, {hi!r}]", "targets", "phi_range")
        phi_range, phi = (lo, hi), ()
    return TargetAxes(kind=kind, phi=phi, count=count, phi_range=phi_range)


def _weightings(rd: _Reader, problem: ProblemAxes) -> WeightingAxes:
    from gljmpa.planner.weights import defined_inverses

    tab = rd.table("weightings")
    named = tab.get("named", "all")
    n, m = (3, 2) if problem.robot is None else (_robot_system(problem).n,
                                                  _robot_system(problem).m)
    defined = defined_inverses(n, m)
    if isinstance(named, str) and named.lower() == "all":
        names = tuple(defined)  # Table I's, for the SRC; those it defines, for another robot
    else:
        if isinstance(named, list) and "all" in named:
            raise rd.fail('"all" in [weightings] named stands alone: named = "all"',
                          "weightings", "named")
        names = rd.strings(named, "weightings", "named", TABLE_I, allow_empty=True,
                           normalise=str.upper, what="inverse")
        undefined = [name for name in names if name not in defined]
        if undefined:
            raise rd.fail(f"{undefined[0]} in [weightings] named is not defined for this "
                          f"robot (n = {n}, m = {m}); Table I defines {', '.join(defined)}",
                          "weightings", "named")
    random = rd.integer(tab.get("random", 0), "weightings", "random", 0)
    families = []
    entries = rd.items(tab.get("families", []), "weightings", "families", allow_empty=True)
    for k, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise rd.fail(f"families in [weightings]: entry {k + 1} must be a table "
                          f"{{ family = ..., alpha = [...] }}, got {entry!r}", "weightings",
                          "families")
        for key in entry:
            if key not in FAMILY_KEYS:
                raise rd.fail(f"unknown axis {key!r} in [weightings] families entry {k + 1}; "
                              f"expected one of {', '.join(FAMILY_KEYS)}", "weightings",
                              "families", inner=key, occurrence=k)
        for key in FAMILY_KEYS:
            if key not in entry:
                raise rd.fail(f"families in [weightings]: entry {k + 1} has no {key}",
                              "weightings", "families")
        family = entry["family"]
        if not isinstance(family, str) or family.upper() not in FAMILIES:
            raise rd.fail(f"unknown family {family!r} in [weightings] families entry {k + 1}; "
                          f"expected one of {', '.join(FAMILIES)}", "weightings", "families",
                          inner="family", occurrence=k)
        where = {"inner": "alpha", "occurrence": k}
        alphas = []
        for alpha in rd.items(entry["alpha"], "weightings", "families"):
            value = rd.number(alpha, "weightings", "families", **where)
            if not 0.0 <= value <= 1.0:
                raise rd.fail(f"alpha of family {family!r} in [weightings] must lie in [0, 1] "
                              f"(admissible only there), got {alpha!r}", "weightings",
                              "families", **where)
            if value in alphas:
                raise rd.fail(f"alpha of family {family!r} in [weightings] lists {alpha!r} "
                              "twice", "weightings", "families", **where)
            alphas.append(value)
        axis = FamilyAxis(family=family.upper(), alpha=tuple(alphas))
        if any(f.family == axis.family for f in families):
            raise rd.fail(f"family {axis.family!r} appears twice in [weightings] families; "
                          "list all its alpha values in one entry", "weightings", "families",
                          inner="family", occurrence=k)
        families.append(axis)
    if not names and random == 0 and not families:
        raise rd.fail("[weightings] selects no weighting: give named, random or families",
                      "weightings")
    return WeightingAxes(named=tuple(names), random=random, families=tuple(families))


def _method(rd: _Reader) -> MethodAxes:
    tab = rd.table("method")
    default = MethodAxes()
    kinds = (rd.strings(tab["kind"], "method", "kind", METHODS, what="method") if "kind" in tab
             else default.kind)
    if "gamma" in tab:
        if "euler" not in kinds:
            raise rd.fail('gamma in [method] applies to kind "euler" only, which is not '
                          "selected", "method", "gamma")
        gammas = rd.numbers(tab["gamma"], "method", "gamma")
    else:
        gammas = default.gamma
    for gamma in gammas:
        if not 0.0 < gamma <= 1.0:
            raise rd.fail(f"gamma in [method] must lie in (0, 1], got {gamma!r}", "method",
                          "gamma")
    if "euler" not in kinds:
        gammas = ()
    tol = rd.number(tab.get("tol", default.tol), "method", "tol")
    if tol <= 0:
        raise rd.fail(f"tol in [method] must be > 0, got {tol!r}", "method", "tol")
    max_iter = rd.integer(tab.get("max_iter", default.max_iter), "method", "max_iter", 0)
    max_steps = rd.integer(tab.get("max_steps", default.max_steps), "method", "max_steps", 8)
    for gamma in gammas or (default.gamma[0],):  # the planner's own checks, e.g. tol vs sweep_tol
        try:
            PlanOptions(gamma=gamma, tol=tol, max_iter=max_iter)
        except ValueError as exc:
            raise rd.fail(f"[method]: {exc}", "method", "tol") from None
    objectives = (rd.strings(tab["objective"], "method", "objective", STUDY_OBJECTIVES,
                             what="objective") if "objective" in tab else default.objective)
    return MethodAxes(kind=kinds, gamma=gammas, tol=tol, max_iter=max_iter,
                      max_steps=max_steps, objective=objectives)


def _initial_guess(rd: _Reader, problem: ProblemAxes) -> GuessAxes:
    tab = rd.table("initial_guess")
    default = GuessAxes()
    kinds = (rd.strings(tab["kinds"], "initial_guess", "kinds", GUESS_KINDS,
                        what="guess kind") if "kinds" in tab
             else default.kinds)
    branches = [kind for kind in kinds if kind.startswith(("elbow-", "auto"))]
    if branches and problem.robot is not None:
        raise rd.fail(f"guess kind {branches[0]!r} in [initial_guess] aims at an SRC "
                      "inverse-kinematics branch; an MJCF robot's branches are not known",
                      "initial_guess", "kinds")
    with_random = "random" in kinds
    for key in ("random", "scale"):
        if key in tab and not with_random:
            raise rd.fail(f'{key} in [initial_guess] applies to random guesses, but kinds has '
                          'no "random"', "initial_guess", key)
    random = (rd.integer(tab.get("random", DEFAULT_RANDOM_GUESSES), "initial_guess", "random",
                         1) if with_random else 0)
    scale = rd.number(tab.get("scale", default.scale), "initial_guess", "scale")
    if scale <= 0:
        raise rd.fail(f"scale in [initial_guess] must be > 0, got {scale!r}", "initial_guess",
                      "scale")
    return GuessAxes(kinds=kinds, random=random, scale=scale)


def _optimizer(rd: _Reader, problem: ProblemAxes) -> OptimizerSpec:
    tab = rd.table("optimizer")
    default = OptimizerSpec()
    enabled = tab.get("enabled", default.enabled)
    if not isinstance(enabled, bool):
        raise rd.fail(f"enabled in [optimizer] must be true or false, got {enabled!r}",
                      "optimizer", "enabled")
    if enabled and problem.robot is not None:
        raise rd.fail("the optimizer stage compares with the SRC's inverse-kinematics "
                      "branches: enabled = true needs model = \"src\"", "optimizer", "enabled")
    starts = rd.integer(tab.get("random_starts", default.random_starts), "optimizer",
                        "random_starts", 0)
    plan_starts = rd.integer(tab.get("plan_starts", default.plan_starts), "optimizer",
                             "plan_starts", 0)
    lifts = rd.integer(tab.get("lifts", default.lifts), "optimizer", "lifts", 0)
    return OptimizerSpec(enabled=enabled, random_starts=starts, plan_starts=plan_starts,
                         lifts=lifts)


# -- entry points -----------------------------------------------------------------------------

_TOML_AT = re.compile(r"\(at line (\d+), column (\d+)\)")


def parse_study(text: str, source: str = "<string>") -> StudySpec:
    """Parse and validate the text of a study file (schema: module docstring).

    Parameters
    ----------
    text : str
        TOML.
    source : str
        Names the file in error messages.

    Raises
    ------
    StudyFileError
        A TOML syntax error, an unknown table or key, a wrong type, an empty list, a value out
        of range, an unknown name; the message names ``source`` and the line.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        match = _TOML_AT.search(message)
        if match:
            line = int(match.group(1))
            reason = f"TOML syntax error: {message[:match.start()].rstrip()} (column " \
                     f"{match.group(2)})"
        else:
            line = max(1, len(text.splitlines()))
            reason = f"TOML syntax error: {message}"
        raise StudyFileError(source, line, reason) from None
    except RecursionError:  # tomllib recurses once per level of nesting
        raise StudyFileError(source, None, "arrays or tables nested too deeply to read") from None
    rd = _Reader(text, source, data)
    for name, value in data.items():
        if name not in TABLE_KEYS:
            what = f"table [{name}]" if isinstance(value, dict) else f"top-level key {name!r}"
            raise StudyFileError(source, rd.locate.header(name),
                                 f"unknown {what}; expected the tables "
                                 f"{', '.join(f'[{t}]' for t in TABLE_KEYS)}")
    info, problem = _study(rd), _problem(rd)
    spec = StudySpec(study=info, targets=_targets(rd, problem), problem=problem,
                     weightings=_weightings(rd, problem), method=_method(rd),
                     initial_guess=_initial_guess(rd, problem), optimizer=_optimizer(rd, problem),
                     source=source)
    if spec.case_count > spec.study.max_cases:
        raise rd.fail(f"the study expands to {spec.case_count:,} cases, above the limit of "
                      f"{spec.study.max_cases:,} ([study] max_cases raises it)", "study",
                      "max_cases" if "max_cases" in data.get("study", {}) else None)
    n, m, nb = rd.sizes
    stages = int(get_tableau(PlanOptions.integrator).b.size)
    try:  # one plan per worker: a case's sweeps fit the machine (planner.checks' model)
        check_sweep(n, m, nb, spec.method.max_steps, stages, 1, "a case of the study")
    except ValueError as exc:
        reason = str(exc).replace("--steps / --max-steps or --harmonics",
                                  "[method] max_steps or [problem] harmonics")
        raise rd.fail(reason, "method", "max_steps"
                      if "max_steps" in data.get("method", {}) else None) from None
    return spec


def load_study(path: str | Path) -> StudySpec:
    """Read and validate the study file at ``path`` (see :func:`parse_study`).

    Raises
    ------
    StudyFileError
        The file does not exist, is not a regular file, is larger than a study may be
        (:data:`~gljmpa.planner.input_file.LIMITS`), cannot be read as UTF-8, or
        :func:`parse_study` rejects it.
    """
    path = Path(path)
    try:
        data = read_input(path, "study")
    except MissingInputFile:
        raise StudyFileError(str(path), None, "study file not found") from None
    except InputFileError as exc:
        raise StudyFileError(str(path), None, exc.reason) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StudyFileError(str(path), None, f"not UTF-8 text ({exc.reason} at byte "
                             f"{exc.start})") from None
    return parse_study(text, source=str(path))

