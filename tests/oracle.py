"""The test suite's oracle of the sweep: scipy's DOP853 on the equations of NOTES.md.

It lives in :mod:`planner.oracle` so that ``gljmpa bench`` can time it too; it shares no code
with the compiled kernel.
"""

from planner.oracle import oracle_sweep, weight_blocks

__all__ = ["oracle_sweep", "weight_blocks"]
