"""Studies: many independent planning cases, described, run on Dask, and tabulated.

- :mod:`gljmpa.studies.spec` — the study file (TOML): :func:`load_study`, :func:`parse_study`;
- :mod:`gljmpa.studies.cases` — its expansion into :class:`Case` objects: :func:`expand_cases`;
- :mod:`gljmpa.studies.sampler` — random admissible weightings, the AB family, JSON weighting specs;
- :mod:`gljmpa.studies.engine`, :mod:`gljmpa.studies.table` — running tasks, writing their rows.
"""

import lazy_loader

# imports on first use (the names are in __init__.pyi): importing one module of the package
# does not load the others
__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
