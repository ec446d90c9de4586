"""Names the models accept, importable without numba or MuJoCo (the command line's choices)."""

#: MuJoCo's integrators a robot's MJCF may name (``<option integrator=…>``).
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")

#: ``--end-branch``: the windings a branch name and ``auto`` try by default, each joint up to
#: this many turns beyond the nearest lift (3 × 3 end states per branch of a two-joint arm).
WINDINGS = 1
#: More is refused: (2 k + 1)^n end states per branch grow fast, and a turn costs length.
MAX_WINDINGS = 3


def check_windings(windings) -> int:
    """``windings`` as an int in [0, MAX_WINDINGS], or a ValueError naming the problem."""
    if isinstance(windings, bool) or not hasattr(windings, "__index__") \
            or not 0 <= windings <= MAX_WINDINGS:
        raise ValueError(f"windings must be a whole number of turns from 0 to {MAX_WINDINGS}, "
                         f"got {windings!r}")
    return int(windings)

#: ``--constraints``: ``auto`` imposes what the robot declares; ``none`` ignores it all.
CONSTRAINT_MODES = ("auto", "none")
#: The floating bases gljmpa can give a URDF robot's root link (``--base``,
#: :mod:`gljmpa.models.urdf`): a free joint, or slide x, slide y and a hinge about z.
BASES = ("free", "planar")
