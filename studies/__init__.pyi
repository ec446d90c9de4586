# The names of this package, loaded on first use (lazy_loader reads this stub;
# type checkers and IDEs see ordinary imports).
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
