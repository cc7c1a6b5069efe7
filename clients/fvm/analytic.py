"""Closed-form solutions used to verify the FVM (tests and benchmarks)."""
from __future__ import annotations

import math

import numpy as np


def slab_temperature(y: np.ndarray, t: float, length: float, diffusivity: float,
                     hot: float = 100.0, terms: int = 400) -> np.ndarray:
    """1D slab, T = ``hot`` at y = 0, insulated at y = ``length``, T(0) = 0 (K).

    T(y, t) = hot·[1 − Σ_m 4/((2m+1)π) sin(λ_m y) exp(−α λ_m² t)], λ_m = (2m+1)π/(2L);
    y in m, t in s, α in m²/s.
    """
    y = np.asarray(y, dtype=float)
    total = np.zeros_like(y)
    for m in range(terms):
        lam = (2 * m + 1) * math.pi / (2 * length)
        total += 4 / ((2 * m + 1) * math.pi) * np.sin(lam * y) * math.exp(-diffusivity * lam**2 * t)
    return hot * (1 - total)
