"""Names the models accept, importable without numba or MuJoCo (the command line's choices)."""

#: MuJoCo's integrators a robot's MJCF may name (``<option integrator=…>``).
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")
