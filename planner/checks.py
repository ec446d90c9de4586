"""Input checks shared by the public API: one message style for bad vectors."""

from __future__ import annotations

import numpy as np


def finite_vector(value, size: int, what: str) -> np.ndarray:
    """``value`` as a new float array of shape (size,), or a ValueError naming ``what``."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a vector of {size} numbers: {exc}") from None
    if arr.shape != (size,):
        raise ValueError(f"{what} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {arr.tolist()}")
    return arr
