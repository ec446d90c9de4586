"""Robots as data: the SRC free-floating space robot (parameters, reduced model (17), MJCF,
inverse kinematics) as a :class:`RobotModel`, and the paper's problem (Sec. V)."""

import lazy_loader

# imports on first use (the names are in __init__.pyi): importing one module of the package
# does not load the others
__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
