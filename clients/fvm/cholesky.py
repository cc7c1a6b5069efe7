"""The FVM's fast path for diagonal K, without numba: LAPACK's banded Cholesky (dpbtrf) of
``C/dt + A`` (symmetric positive definite: an M-matrix plus a positive diagonal) and one
banded back-substitution (dpbtrs) per step, in the bandwidth order of :mod:`.banded`.

A process that only marches diagonal-K scenes then never imports or initializes numba
(~0.7 s of a 5000-step run's 1.5 s); one step of 80 × 16 cells costs ~25 µs either way.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack


def bandwidth_order(nx: int, ny: int) -> np.ndarray:
    """Permutation ``perm`` (new → old cell index) with the shorter direction fastest."""
    idx = np.arange(nx * ny).reshape(ny, nx)
    return idx.T.ravel() if ny < nx else idx.ravel()


def strictly_diagonally_dominant(matrix: sp.spmatrix) -> bool:
    a = abs(matrix.tocsr())
    diag = a.diagonal()
    return bool(np.all(diag > np.asarray(a.sum(axis=1)).ravel() - diag))


def cholesky_band(matrix: sp.spmatrix, width: int) -> np.ndarray | None:
    """The upper banded Cholesky factor [width + 1, n] of a symmetric matrix, or None if it
    is not positive definite."""
    coo = sp.triu(matrix).tocoo()
    n = matrix.shape[0]
    ab = np.zeros((width + 1, n))
    ab[width + coo.row - coo.col, coo.col] = coo.data
    chol, info = lapack.dpbtrf(ab, lower=0)
    return chol if info == 0 else None


def march(n_steps: int, chol: np.ndarray, c_dt: np.ndarray, source: np.ndarray,
          temperature: np.ndarray, probes: np.ndarray, weights: np.ndarray,
          probe_out: np.ndarray, mean_out: np.ndarray, snapshot_steps: np.ndarray,
          snapshots: np.ndarray) -> None:
    """Implicit-Euler steps T ← (C/dt + A)⁻¹ (C/dt T + b) in permuted order, recording as
    :func:`.banded.march` does (``temperature`` is updated in place)."""
    total = weights.sum()
    wanted = {int(s): k for k, s in enumerate(snapshot_steps)}
    state = temperature
    for step in range(n_steps):
        state, info = lapack.dpbtrs(chol, c_dt * state + source, lower=0)
        if info != 0:
            raise FloatingPointError(f"the banded solve failed (LAPACK info {info})")
        probe_out[step] = state[probes]
        mean_out[step] = weights @ state / total
        if step + 1 in wanted:
            snapshots[wanted[step + 1]] = state
    temperature[:] = state
