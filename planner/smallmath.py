"""Small dense arithmetic, compiled, shared by the Python iteration and the compiled one.

The iteration (13) runs either step by step from Python (:func:`gljmpa.planner.plan` with
``loop="python"``) or wholly compiled (:mod:`gljmpa.planner.kernel_template`, the default). Both
compute ‖e‖₂, J = C Z and the step norms with these functions, so that the two give the same
iterates to the last bit; numpy's and numba's own routines may round differently.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def norm2(v):
    """‖v‖₂ of a vector, summed in order."""
    acc = 0.0
    for i in range(v.size):
        acc += v[i] * v[i]
    return math.sqrt(acc)


@numba.njit(cache=True, nogil=True)
def matmul(a, b):
    """a @ b for small matrices (r × n) @ (n × s), summed in order."""
    rows, inner = a.shape
    cols = b.shape[1]
    out = np.zeros((rows, cols))
    for i in range(rows):
        for k in range(inner):
            aik = a[i, k]
            for j in range(cols):
                out[i, j] += aik * b[k, j]
    return out
