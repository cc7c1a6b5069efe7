"""The numba kernels around the network on the hot path (one pass over the batch each); their
numpy references are ``ValidityRegion.contains`` / ``contains_inputs``, the stress and
coordination columns of docs/inference.md and ``k·K̃`` (tests/inference)."""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def in_hull(eta: float, f: float, normal: np.ndarray, offset: np.ndarray) -> bool:
    """The hull test n·(η, f) ≥ c over every edge (ValidityRegion.half_planes)."""
    for e in range(offset.size):
        if normal[e, 0] * eta + normal[e, 1] * f < offset[e]:
            return False
    return True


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
        ok = in_hull(eta, fi, normal, offset)
        inside[i] = ok
        if not ok:
            outside += 1
    return outside


STRESS_ANISOTROPY, LOG_MEAN_STRESS, COORDINATION = 2, 3, 4  # their index in card.COLUMNS


@numba.njit(cache=True, nogil=True)
def pack_state(porosity: np.ndarray, f: np.ndarray, cos2: np.ndarray, sin2: np.ndarray,
               stress: np.ndarray, coordination: np.ndarray, codes: np.ndarray,
               normal: np.ndarray, offset: np.ndarray, low: np.ndarray, high: np.ndarray,
               x: np.ndarray, inside: np.ndarray) -> int:
    """Fill the network's float32 input x [n, d] of a model whose columns go beyond (η, f):
    x[:, 0] = η, x[:, 1] = f, and column j ≥ 2 by ``codes[j]``:

    * :data:`STRESS_ANISOTROPY`: s = (σ'xx − σ'yy)/(σ'xx + σ'yy) of the stress rotated into
      the fabric's principal frame (angle θ), = (cos 2θ (σxx − σyy) + 2 sin 2θ σxy)/(σxx + σyy);
    * :data:`LOG_MEAN_STRESS`: ln p, p = (σxx + σyy)/2 in Pa (p > 0: checked before);
    * :data:`COORDINATION`: z as given (≥ 0: checked before; a count, frame-free).

    ``stress`` [n, 3] (σxx, σyy, σxy) Pa and ``coordination`` [n]: each read only where a
    code asks for it (an unused one may be any array, e.g. [1, 3] and [1]); ``cos2``,
    ``sin2`` [n] (cos 2θ, sin 2θ), or [1] for one frame for the batch. inside [n]: the hull
    test n·(η, f) ≥ c over every edge and low[j] ≤ x[i, j] ≤ high[j] for j ≥ 2 (on the
    float64 values); returns how many items are outside."""
    outside = 0
    one = cos2.size == 1
    d = codes.size
    for i in range(porosity.size):
        eta, fi = porosity[i], f[i]
        x[i, 0] = eta
        x[i, 1] = fi
        ok = in_hull(eta, fi, normal, offset)
        for j in range(2, d):
            code = codes[j]
            if code == STRESS_ANISOTROPY:
                c2 = cos2[0] if one else cos2[i]
                s2 = sin2[0] if one else sin2[i]
                sxx, syy, sxy = stress[i, 0], stress[i, 1], stress[i, 2]
                v = (c2 * (sxx - syy) + 2.0 * s2 * sxy) / (sxx + syy)
            elif code == LOG_MEAN_STRESS:
                v = np.log(0.5 * (stress[i, 0] + stress[i, 1]))
            else:
                v = coordination[i]
            x[i, j] = v
            if not low[j] <= v <= high[j]:
                ok = False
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
