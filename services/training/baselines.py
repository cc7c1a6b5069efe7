"""Baselines for run time against error: a piecewise-linear interpolant on the Delaunay
triangulation of the training (η, f) points (the source mentions it) and a least-squares
quadratic polynomial in (η, f). Both numpy/scipy."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import LinearNDInterpolator, NearestNDInterpolator


class DelaunayLinear:
    """Linear on the Delaunay triangles; nearest training value outside their hull."""

    name = "Delaunay piecewise-linear"

    def __init__(self, x: np.ndarray, y: np.ndarray):
        self.linear = LinearNDInterpolator(x, y)
        self.nearest = NearestNDInterpolator(x, y)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = self.linear(x)
        missing = np.any(np.isnan(out), axis=1)
        if np.any(missing):
            out[missing] = self.nearest(x[missing])
        return out


class Quadratic:
    """y ≈ c0 + c1 η + c2 f + c3 η² + c4 η f + c5 f² per output (least squares)."""

    name = "quadratic polynomial"

    def __init__(self, x: np.ndarray, y: np.ndarray):
        self.coef, *_ = np.linalg.lstsq(self._features(x), y, rcond=None)

    @staticmethod
    def _features(x):
        eta, f = x[:, 0], x[:, 1]
        return np.column_stack([np.ones_like(eta), eta, f, eta**2, eta * f, f**2])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._features(x) @ self.coef
