"""Command-line options shared by the commands that plan: the problem and the iteration."""

from __future__ import annotations

import argparse
import math
import re

from gljmpa.models import paper_values as paper
from gljmpa.models.names import BASES, CONSTRAINT_MODES, WINDINGS, check_windings
from gljmpa.planner.names import INTEGRATORS, MAX_COEFFICIENTS, OBJECTIVES, TABLE_I
from gljmpa.planner.options import PlanOptions

#: What a negative number looks like, in every way ``float`` reads one: ``-1``, ``-.5``,
#: ``-1e-4``, ``-1E+3``, ``-inf``, ``-nan``. argparse's own pattern, ``^-\d+$|^-\d*\.\d+$``,
#: takes ``-1e-4`` for an option, so that the value never reached the option's check.
NEGATIVE_NUMBER = re.compile(
    r"^-(?:(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?|inf(?:inity)?|nan)$", re.IGNORECASE)


class Parser(argparse.ArgumentParser):
    """The command line's parser (its subcommands' too): a negative number, however written,
    is a value; an error is one line, like every other error of gljmpa."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} "
                     f"(see {self.prog} --help)\n")


def inverses(value: str) -> list[str]:
    """``--inverse``: a Table I name, a comma-separated list, or ``all``."""
    if value.lower() == "all":
        return list(TABLE_I)
    names = [v.strip().upper() for v in value.split(",") if v.strip()]
    unknown = [v for v in names if v not in TABLE_I]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown inverse {', '.join(unknown) or value!r}; choose from {', '.join(TABLE_I)} "
            "or 'all'")
    return names


def finite(value: str) -> float:
    """A finite float (argparse type)."""
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{value!r} is not a finite number")
    return number


def _windings(value: str) -> int:
    """``--windings``: whole turns, 0 to MAX_WINDINGS (argparse type)."""
    try:
        number = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a whole number") from None
    try:
        return check_windings(number)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def positive(value: str) -> float:
    """A finite float > 0 (argparse type)."""
    number = finite(value)
    if not number > 0:
        raise argparse.ArgumentTypeError(f"{value!r} must be > 0")
    return number


def add_problem_arguments(parser: argparse.ArgumentParser, *, descent: bool = True,
                          torque: bool = True) -> None:
    """Options that define the planning problem and the iteration (shared by subcommands);
    ``descent`` adds those of the null-space descent and the end branch, ``torque`` the
    constraints' ``--torque-limit`` (``execute`` has its own: the plant's motor limit)."""
    g = parser.add_argument_group("problem (defaults: the paper's experiment, Sec. V)")
    g.add_argument("--model", metavar="FILE.xml|FILE.urdf|NAME", default=None,
                   help="a free-floating robot's MJCF or URDF (or a shipped robot: src, ssrms, "
                        "spot), its reduced model derived by gljmpa; with no other option its "
                        "example problem (FILE.example.toml beside it). Default: the SRC's "
                        "hand-derived model (17) and the paper's problem")
    g.add_argument("--base", choices=BASES, default=None,
                   help="--model FILE.urdf: the floating base gljmpa gives the URDF's root "
                        "link: a free joint, or planar (slide x, slide y, hinge z); default: "
                        "the example's")
    g.add_argument("--ee-site", default=None,
                   help="--model: the end-effector site, for a URDF the link whose origin it "
                        "is (default: the example's, else 'ee')")
    g.add_argument("--momentum", nargs="+", type=finite, default=None, metavar="A",
                   help="--model: the momentum about the centre of mass (planar: a3; spatial: "
                        "3 numbers; default: the example's, else 0)")
    g.add_argument("--target", nargs="+", type=finite, metavar="Y", default=None,
                   help="desired output y_d (default: 0 0.6 0, the paper's: φ, x_e, y_e)")
    g.add_argument("--x0", nargs="+", type=finite, metavar="X", default=None,
                   help="initial state (default: 0 0 pi/8, the paper's: φ, θ1, θ2)")
    g.add_argument("--a3", type=finite, default=paper.A3,
                   help="the SRC's angular momentum a3 [kg m^2/s] (default: 0.02)")
    g.add_argument("--horizon", type=finite, default=None,
                   help="horizon T [s] (default 20, or the example's)")
    g.add_argument("--harmonics", type=int, default=paper.HARMONICS,
                   help="Fourier harmonics per control (default: 2)")
    g.add_argument("--orthonormal", action="store_true",
                   help="use the orthonormal Fourier basis (λ0 mapped to the same u0)")
    g.add_argument("--max-coefficients", type=int, default=MAX_COEFFICIENTS,
                   help="the largest number of control coefficients s accepted "
                        "(default %(default)s)")
    a = parser.add_argument_group("iteration (13)")
    a.add_argument("--inverse", type=inverses, default=None,
                   help="a Table I name, a comma-separated list, or 'all' (default: all)")
    a.add_argument("--gamma", type=finite, default=None,
                   help="γ (default: the paper's 0.02, or the --model example's)")
    a.add_argument("--tol", type=finite, default=1e-6, help="stop at ‖e‖ <= tol (1e-6)")
    a.add_argument("--max-iter", type=int, default=PlanOptions.max_iter,
                   help="iteration cap (default: %(default)s)")
    a.add_argument("--method", choices=("euler", "flow"), default="euler",
                   help="euler: the paper's iteration (13) with γ; flow: the limit of the "
                        "continuation flow (12), independent of γ (default: euler)")
    a.add_argument("--flow-rtol", type=finite, default=1e-8,
                   help="tolerance of the flow's adaptive path integration (1e-8)")
    a.add_argument("--integrator", choices=INTEGRATORS, default=PlanOptions.integrator,
                   help="fixed-step Runge-Kutta scheme of the sweep (default: dop853)")
    a.add_argument("--steps", type=int, default=None,
                   help="sweep steps N (default: chosen for 1e-10 accuracy)")
    a.add_argument("--max-steps", type=int, default=PlanOptions.max_steps,
                   help="cap of the sweep's step count (default %(default)s)")
    a.add_argument("--workers", type=int, default=None,
                   help="inverses planned in parallel threads (default: one per core)")
    add_constraint_arguments(parser, torque=torque)
    if descent:
        add_descent_arguments(parser)
    parser.set_defaults(check=check_problem_arguments)


def joint_range(value: str) -> tuple[str, float, float]:
    """``--joint-range NAME=LO:HI`` in degrees: (name, lo, hi) in radians, lo < hi."""
    name, sep, bounds = value.partition("=")
    lo_text, sep2, hi_text = bounds.partition(":")
    if not (name and sep and sep2):
        raise argparse.ArgumentTypeError(f"expected NAME=LO:HI (degrees), got {value!r}")
    lo, hi = finite(lo_text), finite(hi_text)
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"the range of joint {name!r} is empty: "
                                         f"{lo:g} >= {hi:g}")
    return name, math.radians(lo), math.radians(hi)


def joint_limit(value: str) -> tuple[str | None, float]:
    """``V`` (every arm joint) or ``NAME=V``, V > 0: a value of ``--rate-limit`` [rad/s] or
    ``--torque-limit`` [N m]."""
    name, sep, number = value.rpartition("=")
    return (name if sep else None), positive(number)


def per_joint(values, option: str):
    """A repeatable ``[NAME=]V`` option's values as one number (every arm joint), a
    {name: number} table, or None; ValueError when both forms are given."""
    table = dict(values or [])
    every = table.pop(None, None)
    if every is not None and table:
        raise ValueError(f"give {option} either once for every joint or per joint by name")
    return every if every is not None else (table or None)


#: The options that ask for constraints (``--constraints auto`` needed).
CONSTRAINT_OPTIONS = ("joint_range", "rate_limit", "joint_torque_limit", "clearance")


def add_constraint_arguments(parser: argparse.ArgumentParser, *, torque: bool = True) -> None:
    """What a plan must respect (gljmpa.models.limits; docs/conventions.md §16)."""
    c = parser.add_argument_group("constraints (joint ranges, joint rates, torques, clearance)")
    c.add_argument("--constraints", choices=CONSTRAINT_MODES, default="auto",
                   help="auto: impose what the robot's MJCF and its example's [limits] declare "
                        "(joint ranges, rate limits, the clearance of the collision pairs; the "
                        "default: the SRC declares none), and replay with MuJoCo's contacts "
                        "and limits on; none: ignore them all (the unconstrained plan)")
    c.add_argument("--joint-range", type=joint_range, action="append", default=None,
                   metavar="NAME=LO:HI", help="with --constraints auto: limit an arm joint to "
                                               "[LO, HI] degrees (repeatable)")
    c.add_argument("--rate-limit", type=joint_limit, action="append", default=None,
                   metavar="[NAME=]R", help="with --constraints auto: |joint rate| <= R "
                                            "[rad/s], every arm joint or the one named")
    c.add_argument("--clearance", type=positive_or_zero, default=None, metavar="D",
                   help="with --constraints auto: the distance [m] every collision pair "
                        "keeps (default: the example's)")
    if torque:
        c.add_argument("--torque-limit", type=joint_limit, action="append", default=None,
                       metavar="[NAME=]T", dest="joint_torque_limit",
                       help="with --constraints auto: |joint torque| <= T [N m], every arm "
                            "joint or the one named (planned, and checked by MuJoCo's inverse "
                            "dynamics for every plan)")


def positive_or_zero(value: str) -> float:
    """A finite number >= 0."""
    number = finite(value)
    if number < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return number


def constrained(args: argparse.Namespace, problem):
    """``problem`` with the constraints the options ask for (``--constraints auto``): the
    robot's declared limits, its example's ``[limits]``, then the command line's
    (:func:`gljmpa.models.robot_constraints.constrained_problem`, as a study's cases); ValueError
    naming a bad value, before any planning."""
    mode = getattr(args, "constraints", "none")
    given = any(getattr(args, k, None) is not None for k in CONSTRAINT_OPTIONS)
    if mode == "none":
        if given:
            raise ValueError("--joint-range, --rate-limit, --torque-limit and --clearance "
                             "need --constraints auto")
        return problem
    from gljmpa.models.robot_constraints import constrained_problem

    if problem.system.model is None:
        raise ValueError("--constraints auto needs a robot (the SRC or --model)")
    if not (given or problem.system.model.declares_limits):
        return problem  # nothing to read (and MuJoCo not loaded for it)
    ranges = {name: (lo, hi) for name, lo, hi in (args.joint_range or [])}
    torque = per_joint(getattr(args, "joint_torque_limit", None), "--torque-limit")
    return constrained_problem(problem, mode, joint_range=ranges or None,
                               rate=per_joint(args.rate_limit, "--rate-limit"), torque=torque,
                               clearance=args.clearance,
                               example=example_value(args, "limits") if getattr(
                                   args, "model", None) else None)


def add_descent_arguments(parser: argparse.ArgumentParser) -> None:
    """--objective, --eta, --objective-tol, --max-descent, --end-branch."""
    d = parser.add_argument_group(
        "null-space descent (after ‖e‖ <= tol, a local minimum on the solution set)")
    d.add_argument("--objective", dest="descent_objective", choices=OBJECTIVES, default=None,
                   help="minimise the length ∫‖x'‖dt, the energy ∫‖u‖²dt or ∫‖x'‖²dt "
                        "(kinetic) in the null space of J, in the inverse's metric "
                        "(default: none, the paper's plain plan)")
    d.add_argument("--eta", type=positive, default=PlanOptions.eta,
                   help="the descent's gain: its first trial step, then a line search "
                        "(default: %(default)s)")
    d.add_argument("--objective-tol", type=positive, default=PlanOptions.objective_tol,
                   help="stop when the projected gradient ‖(I - J#J) W^-1 grad‖ <= this "
                        "(default: %(default)s)")
    d.add_argument("--max-descent", type=int, default=PlanOptions.max_descent,
                   help="descent steps at most (default: %(default)s)")
    d.add_argument("--end-branch", default=None, metavar="BRANCH",
                   help="aim the initial guesses at an inverse-kinematics branch, elbow-up or "
                        "elbow-down (the SRC's), each of its windings planned in parallel and "
                        "the shortest converged plan kept; auto: every branch so; nearest: the "
                        "one end state closest to x0; default: the problem's λ0")
    d.add_argument("--windings", type=_windings, default=None, metavar="K",
                   help="with --end-branch BRANCH or auto: the windings tried, each joint up "
                        "to K turns beyond the nearest lift (0: the nearest lift alone; "
                        f"default: {WINDINGS})")


def problem_from_args(args: argparse.Namespace):
    """The problem the options describe: the paper's (the SRC's model (17)) or, with
    ``--model``, the example of the robot of that MJCF with the options given instead. The
    command's inverses are fitted to its system (:func:`fit_inverses`)."""
    check_problem_arguments(args)
    if getattr(args, "model", None) is not None:
        from gljmpa.models.mjcf_example import mjcf_problem

        if getattr(args, "end_branch", None) is not None:  # before the model is built
            from gljmpa.models.end_branch import check_branch_choice
            from gljmpa.models.mjcf_robot import MJCFRobot

            check_branch_choice(MJCFRobot.branches, args.end_branch,
                                f"the MJCF robot {args.model!r}")

        problem = mjcf_problem(args.model, x0=args.x0, target=args.target,
                               momentum=args.momentum, horizon=args.horizon,
                               ee_site=args.ee_site, base=args.base, harmonics=args.harmonics,
                               orthonormal=args.orthonormal,
                               max_coefficients=args.max_coefficients)
        fit_inverses(args, problem.system)
        _check_sizes(args, problem)
        return constrained(args, _checked_end_branch(args, problem))
    from gljmpa.models import paper_problem

    problem = paper_problem(a3=args.a3, T=paper.T if args.horizon is None else args.horizon,
                            x0=paper.X0 if args.x0 is None else args.x0,
                            y_d=paper.Y_D if args.target is None else args.target,
                            harmonics=args.harmonics, orthonormal=args.orthonormal,
                            max_coefficients=args.max_coefficients)
    _check_sizes(args, problem)
    return constrained(args, _checked_end_branch(args, problem))


def check_problem_arguments(args: argparse.Namespace) -> None:
    """The checks of the problem's and the iteration's options that need no robot model: the
    command line runs them before the command starts, so that bad input is refused at once,
    before numba, scipy or MuJoCo are loaded. The iteration's options are checked by
    :class:`PlanOptions` itself (with the paper's γ standing in for a ``--model`` example's,
    which is checked where it is read)."""
    _check_windings_use(args)
    if args.harmonics < 0:
        raise ValueError(f"--harmonics must be >= 0, got {args.harmonics}")
    if args.max_coefficients < 1:
        raise ValueError(f"--max-coefficients must be >= 1, got {args.max_coefficients}")
    if not args.flow_rtol > 0:  # its upper bound is FlowOptions' (imports the numerics)
        raise ValueError(f"--flow-rtol must be > 0, got {args.flow_rtol:g}")
    if args.horizon is not None and not args.horizon > 0:
        raise ValueError(f"--horizon: the horizon T must be positive, got {args.horizon:g}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    _plan_options(args, paper.GAMMA if args.gamma is None else args.gamma)
    if getattr(args, "model", None) is None:
        _check_src_arguments(args)


def _check_src_arguments(args: argparse.Namespace) -> None:
    """The options that the SRC robot (no ``--model``) does not take, or takes 3 numbers of."""
    for option, value in (("--ee-site", args.ee_site), ("--momentum", args.momentum),
                          ("--base", getattr(args, "base", None))):
        if value is not None:
            raise ValueError(f"{option} applies to --model robots (the SRC's momentum is --a3)")
    for option, value in (("--target", args.target), ("--x0", args.x0)):
        if value is not None and len(value) != 3:
            raise ValueError(f"{option} takes 3 numbers for the SRC robot, got {len(value)}")


def _check_sizes(args: argparse.Namespace, problem) -> None:
    """The run's compile and sweeps fit the machine's time and memory, before any work
    (:mod:`gljmpa.planner.checks`: the growth model and the limits)."""
    from gljmpa.planner.checks import check_compile, check_sweep
    from gljmpa.planner.parallel import default_workers
    from gljmpa.planner.tableau import get_tableau

    system, what = problem.system, "the problem"
    if getattr(args, "model", None) is not None:
        check_compile(system.n, problem.s, what)
    steps = args.steps if getattr(args, "steps", None) is not None else args.max_steps
    inverses = len(getattr(args, "inverse", None) or [None])
    parallel = getattr(args, "workers", None) or default_workers(inverses)
    check_sweep(system.n, system.m, problem.basis.size, steps,
                int(get_tableau(args.integrator).b.size), min(parallel, inverses), what)


def _check_windings_use(args: argparse.Namespace) -> None:
    """``--windings`` only where it chooses starts: with a branch name or ``auto``."""
    if getattr(args, "windings", None) is None:
        return
    if getattr(args, "end_branch", None) is None:
        raise ValueError("--windings applies with --end-branch (the windings of the end "
                         "states it tries)")
    if args.end_branch == "nearest":
        raise ValueError("--windings does not apply to --end-branch nearest (one end state); "
                         "give a branch name or auto")


def _checked_end_branch(args: argparse.Namespace, problem):
    """``problem``, once ``--end-branch`` (if given) is known to be one of its robot's."""
    if getattr(args, "end_branch", None) is not None:
        from gljmpa.models.end_branch import check_end_branch

        check_end_branch(problem.system.model, args.end_branch)
    return problem


def example_value(args: argparse.Namespace, key: str):
    """A default the ``--model`` robot's example sets (``gamma``, ``timestep``), or None."""
    if getattr(args, "model", None) is None:
        return None
    from gljmpa.models.mjcf_example import model_path, read_example

    return read_example(model_path(args.model)).get(key)


def fit_inverses(args: argparse.Namespace, system) -> None:
    """``--inverse`` for ``system``: not given or ``all``, the inverses Table I defines for its
    (n, m); a named one it does not define fails here, before any planning."""
    from gljmpa.planner.weights import defined_inverses, named_weights

    if not hasattr(args, "inverse"):
        return
    if args.inverse == list(TABLE_I):  # not given, or 'all'
        args.inverse = defined_inverses(system.n, system.m)
        return
    for name in args.inverse:
        named_weights(name, system.n, system.m)  # ValueError naming the inverse


def options_from_args(args: argparse.Namespace) -> PlanOptions:
    gamma = args.gamma if args.gamma is not None else example_value(args, "gamma")
    return _plan_options(args, paper.GAMMA if gamma is None else gamma)


def _plan_options(args: argparse.Namespace, gamma: float) -> PlanOptions:
    """The iteration's options the command line gives, with ``gamma`` (validated)."""
    descent = {}
    if getattr(args, "descent_objective", None) is not None:
        descent = dict(objective=args.descent_objective, eta=args.eta,
                       objective_tol=args.objective_tol, max_descent=args.max_descent)
    return PlanOptions(gamma=gamma, tol=args.tol, max_iter=args.max_iter,
                       integrator=args.integrator, steps=args.steps, max_steps=args.max_steps,
                       **descent)


def add_output_arguments(parser: argparse.ArgumentParser, *, json_help: str | None) -> None:
    """--out, --json, --quiet (``json_help`` None hides --json)."""
    parser.add_argument("--out", default="out", help="output folder (default: out/)")
    parser.add_argument("--json", action="store_true",
                        help=json_help if json_help is not None else argparse.SUPPRESS)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
