"""gljmpa: the General Lagrangian Jacobian Motion Planning Algorithm (Tchoń & Ratajczak).

One import root over four layers, each importing only those below it:

- :mod:`gljmpa.planner` — GLJMPA for any control-affine system (pure numerics);
- :mod:`gljmpa.models` — robots as data: the SRC space robot's reduced model (17), its MJCF;
- :mod:`gljmpa.validation` — plans replayed in MuJoCo and audited; videos;
  :mod:`gljmpa.studies` — many planning cases on Dask, journaled and resumable;
- :mod:`gljmpa.app` — the ``gljmpa`` command line, bench, report tables and figures.

Importing :mod:`gljmpa` itself loads nothing else.
"""

__version__ = "0.2.0"
