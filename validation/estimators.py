"""The least squares a free-floating tree's identification may use (no heavy imports: the
command line's choices). ``plain`` is the default; ``corrected`` subtracts the measurement
noise's share of the normal matrix (:mod:`gljmpa.validation.tree_identification`: errors in
variables)."""

ESTIMATORS = ("plain", "corrected")
