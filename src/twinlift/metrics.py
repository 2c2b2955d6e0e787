"""Run metrics with one definition for a recorded series and the streaming batch kernel.

``error_magnitude`` is the norm ``|z|`` of the 8 error norms (docs/equations.md §7, the vector
z); ``settling_update`` is one streaming step of the settling time and ``settling_time`` the
same number from a whole (n, 8) series. ``Result.summary`` and ``simulate_batch`` both use
these, so a batch row equals the summary of the same run bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def error_magnitude(err):
    """``|z|`` of the 8 error norms (8,), summed as NumPy's pairwise sum of 8 terms does.

    ``((z0² + z1²) + (z2² + z3²)) + ((z4² + z5²) + (z6² + z7²))``, so that it equals
    ``np.linalg.norm(errors, axis=1)`` bit for bit (tested).
    """
    return np.sqrt(((err[0] * err[0] + err[1] * err[1]) + (err[2] * err[2] + err[3] * err[3]))
                   + ((err[4] * err[4] + err[5] * err[5]) + (err[6] * err[6] + err[7] * err[7])))


@njit(cache=True, nogil=True)
def settling_update(z, k, z_max, last_above, fraction):
    """One streaming step of the settling time: returns the new ``(z_max, last_above)``.

    ``last_above`` is the last sample k with ``z_k > fraction · max_{i≤k} z_i``. This equals
    the last k with ``z_k > fraction · max_i z_i`` over the whole run: at the sample where the
    final maximum is first reached the two thresholds coincide and ``z_k`` exceeds its own
    fraction; after it they are the same; earlier samples are superseded by it.
    """
    if z > z_max:
        z_max = z
    if z > fraction * z_max:
        last_above = k
    return z_max, last_above


@njit(cache=True, nogil=True)
def settling_index(error_array, fraction):
    """Index of the settling sample of an (n, 8) error series; −1 if none, ``n`` if never."""
    n = error_array.shape[0]
    z_max = 0.0
    last_above = -1
    for k in range(n):
        z_max, last_above = settling_update(error_magnitude(error_array[k]), k, z_max,
                                            last_above, fraction)
    return last_above + 1


def settling_time(error_array: np.ndarray, t: np.ndarray, fraction: float = 0.02) -> float | None:
    """First time after which ``|z(t)| ≤ fraction · max_t |z(t)|`` holds for good (s).

    ``error_array`` (n, 8) error norms at the times ``t`` (n,); ``z`` is their 8-vector.
    ``None`` if the run never settles (or is empty). The batch kernel computes the same number
    with the same functions while streaming (:func:`settling_update`).
    """
    error_array = np.ascontiguousarray(error_array, dtype=float)
    n = error_array.shape[0]
    if n == 0:
        return None
    k = settling_index(error_array, float(fraction))
    return None if k >= n else float(np.asarray(t)[k])
