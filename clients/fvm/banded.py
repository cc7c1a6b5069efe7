"""Banded LU without pivoting and a compiled time-marching loop: the FVM's fast path when
K_xy ≠ 0 makes the matrix non-symmetric (diagonal K takes :mod:`.cholesky`, without numba).

Ordering the cells with the shorter grid direction fastest gives the 5-point (9-point with
K_xy) matrix a bandwidth of min(nx, ny) (+1). A strictly diagonally dominant matrix — what
implicit Euler gives for diagonal K, ``C/dt + A`` with A an M-matrix — factorizes stably
without pivoting; the solver checks dominance and falls back to SuperLU otherwise. One step
costs 4·n·w flops, and many steps run in one compiled call.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit


def to_band(matrix: sp.spmatrix, width: int) -> np.ndarray:
    """Dense band storage [n, 2w + 1]: band[i, w + j − i] = M[i, j]."""
    coo = matrix.tocoo()
    n = matrix.shape[0]
    band = np.zeros((n, 2 * width + 1))
    offset = coo.col - coo.row
    if np.any(np.abs(offset) > width):
        raise ValueError("the matrix is wider than the band")
    np.add.at(band, (coo.row, width + offset), coo.data)
    return band


@njit(cache=True)
def band_lu(band, width):
    """In-place LU (Doolittle, no pivoting) of a band matrix; L's unit diagonal implied."""
    n = band.shape[0]
    w = width
    for k in range(n):
        pivot = band[k, w]
        for i in range(k + 1, min(k + w + 1, n)):
            factor = band[i, w + k - i] / pivot
            band[i, w + k - i] = factor
            for j in range(k + 1, min(k + w + 1, n)):
                band[i, w + j - i] -= factor * band[k, w + j - k]


@njit(cache=True)
def split_factors(lu, width):
    """Column-wise copies of the LU band for axpy-form substitutions.

    Returns (lower [n, w]: lower[k, m] = L[k + 1 + m, k]; upper [n, w]: upper[i, m] =
    U[i − 1 − m, i]; inverse diagonal [n]). Entries outside the matrix are 0.
    """
    n = lu.shape[0]
    w = width
    lower = np.zeros((n, w))
    upper = np.zeros((n, w))
    inv_diag = np.empty(n)
    for i in range(n):
        inv_diag[i] = 1.0 / lu[i, w]
        for m in range(w):
            r = i + 1 + m
            if r < n:
                lower[i, m] = lu[r, w + i - r]
            r = i - 1 - m
            if r >= 0:
                upper[i, m] = lu[r, w + i - r]
    return lower, upper, inv_diag


@njit(cache=True, inline="always")
def _band_solve(lower, upper, inv_diag, x):
    """Solve L U x = rhs in place (x holds rhs): column-oriented, contiguous axpys."""
    n = x.shape[0]
    w = lower.shape[1]
    for k in range(n):
        xk = x[k]
        top = min(w, n - 1 - k)
        for m in range(top):
            x[k + 1 + m] -= lower[k, m] * xk
    for i in range(n - 1, -1, -1):
        xi = x[i] * inv_diag[i]
        x[i] = xi
        top = min(w, i)
        for m in range(top):
            x[i - 1 - m] -= upper[i, m] * xi


@njit(cache=True)
def march(n_steps, lower, upper, inv_diag, c_dt, source, temperature, probes, weights,
          probe_out, mean_out, snapshot_steps, snapshots):
    """Implicit-Euler steps T ← (C/dt + A)⁻¹ (C/dt T + b), all in permuted order.

    Records the probe cells and the weighted mean after every step (``probe_out`` [steps, p],
    ``mean_out`` [steps]) and the whole field at ``snapshot_steps`` (1-based step numbers)
    into ``snapshots`` [k, n].
    """
    n = temperature.shape[0]
    rhs = np.empty(n)
    snap = 0
    total_weight = weights.sum()
    for step in range(n_steps):
        for i in range(n):
            rhs[i] = c_dt[i] * temperature[i] + source[i]
        _band_solve(lower, upper, inv_diag, rhs)
        mean = 0.0
        for i in range(n):
            temperature[i] = rhs[i]
            mean += weights[i] * rhs[i]
        for p in range(probes.shape[0]):
            probe_out[step, p] = temperature[probes[p]]
        mean_out[step] = mean / total_weight
        if snap < snapshot_steps.shape[0] and snapshot_steps[snap] == step + 1:
            snapshots[snap, :] = temperature
            snap += 1
