"""The least squares a free-floating tree's identification may use (no heavy imports: the
command line's choices). ``plain`` is the default; ``corrected`` subtracts the measurement
noise's share of the normal matrix (:mod:`gljmpa.validation.tree_identification`: errors in
variables)."""

ESTIMATORS = ("plain", "corrected")


def check_estimator(name: str) -> None:
    """ValueError naming ``name`` unless it is one of ESTIMATORS."""
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r}; choose one of {', '.join(ESTIMATORS)}")
