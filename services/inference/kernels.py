"""The two numba kernels around the network on the hot path (one pass over the batch each);
their numpy references are ``ValidityRegion.contains`` and ``k·K̃`` (tests/inference)."""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def pack_inputs(porosity: np.ndarray, f: np.ndarray, normal: np.ndarray, offset: np.ndarray,
                x: np.ndarray, inside: np.ndarray) -> int:
    """Fill the network's float32 input x [n, 2] with (η, f) and inside [n] with the hull
    test n·p ≥ c over every edge; returns how many items are outside."""
    outside = 0
    for i in range(porosity.size):
        eta, fi = porosity[i], f[i]
        x[i, 0] = eta
        x[i, 1] = fi
        ok = True
        for e in range(offset.size):
            if normal[e, 0] * eta + normal[e, 1] * fi < offset[e]:
                ok = False
                break
        inside[i] = ok
        if not ok:
            outside += 1
    return outside


@numba.njit(cache=True, nogil=True)
def scale_diagonal(kt: np.ndarray, k: np.ndarray, out: np.ndarray) -> float:
    """out [3, n] = (k·K̃xx, k·K̃yy, 0) W/(m·K), column after column, with k [n] or [1];
    returns min K̃ (NaN-safe: a NaN gives −inf)."""
    lowest = np.inf
    one = k.size == 1
    for i in range(kt.shape[0]):
        a, b = kt[i, 0], kt[i, 1]
        least = min(a, b) if (a == a and b == b) else -np.inf
        if least < lowest:
            lowest = least
        ki = k[0] if one else k[i]
        out[0, i] = ki * a
        out[1, i] = ki * b
        out[2, i] = 0.0
    return lowest


@numba.njit(cache=True, nogil=True)
def within(values: np.ndarray, low: float, high: float) -> bool:
    """Every value finite and low < v < high (NaN and ±inf fail)."""
    for v in values:
        if not low < v < high:  # NaN fails every comparison, ±inf the bounds
            return False
    return True
