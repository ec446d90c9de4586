"""Studies: many independent planning cases, described, run on Dask, and tabulated.

- :mod:`gljmpa.studies.spec` — the study file (TOML): :func:`load_study`, :func:`parse_study`;
- :mod:`gljmpa.studies.cases` — its expansion into :class:`Case` objects: :func:`expand_cases`;
- :mod:`gljmpa.studies.sampler` — random admissible weightings, the AB family, JSON weighting specs;
- :mod:`gljmpa.studies.engine`, :mod:`gljmpa.studies.table` — running tasks, writing their rows.
"""

from .cases import Case, expand_cases, problem_keys
from .sampler import (
    FAMILIES,
    family_weights,
    sample_weights,
    weighting_from_spec,
    weighting_spec,
)
from .spec import StudyFileError, StudySpec, load_study, parse_study

__all__ = [
    "StudySpec", "StudyFileError", "load_study", "parse_study",
    "Case", "expand_cases", "problem_keys",
    "FAMILIES", "sample_weights", "family_weights", "weighting_spec", "weighting_from_spec",
]
