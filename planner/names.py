"""The planner's names and size limits, importable without numba or scipy.

The command line builds its options and help from these (``gljmpa --help`` loads no numerics);
the modules that implement them import them from here.
"""

#: Names of the six inverses of Table I, in the paper's order (:mod:`gljmpa.planner.weights`).
TABLE_I = ("JP", "LJI", "GLJI1", "GLJI2", "GLJI3", "GLJI_AB")

#: Plot labels of the Table I inverses, the paper's notation.
LABELS = {
    "JP": r"$J^{JP\#}$",
    "LJI": r"$J^{LJI\#}$",
    "GLJI1": r"$J_1^{GLJI\#}$",
    "GLJI2": r"$J_2^{GLJI\#}$",
    "GLJI3": r"$J_3^{GLJI\#}$",
    "GLJI_AB": r"$J_4^{GLJI\#}$ (AB)",
}


def label_of(name: str) -> str:
    """Plot label of an inverse: the paper's notation for Table I names, else the name."""
    return LABELS.get(name, name)


#: Fixed-step Runge–Kutta schemes of the sweep (:mod:`gljmpa.planner.tableau`).
INTEGRATORS = ("dop853", "rk4")

#: The smallest step count N of a sweep chosen by step doubling (:mod:`gljmpa.planner.steps`).
N_MIN = 8

#: What :func:`gljmpa.planner.optimal.optimize` can minimise (see that package's docstring),
#: and the scipy.optimize.minimize methods it can use (:mod:`gljmpa.planner.optimal.options`).
OBJECTIVES = ("length", "energy", "kinetic")
OPTIMIZERS = ("SLSQP", "trust-constr")

#: Coefficients s = m · nb a problem may have unless ``max_coefficients`` says more: W alone
#: holds s² numbers, and every sweep step O(n s²) operations (:mod:`gljmpa.planner.problem`).
MAX_COEFFICIENTS = 2000
