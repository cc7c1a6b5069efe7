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


def robin_eigenvalues(biot: float, terms: int) -> np.ndarray:
    """The first ``terms`` roots λ_n of λ tan λ = Bi (Bi > 0), one in each (nπ, nπ + π/2),
    found as the sign change of λ sin λ − Bi cos λ (no poles) by bisection to round-off."""
    if not biot > 0:
        raise ValueError(f"need Bi > 0, got {biot}")
    lo = math.pi * np.arange(terms, dtype=float)
    hi = lo + 0.5 * math.pi

    def f(lam):
        return lam * np.sin(lam) - biot * np.cos(lam)

    f_lo = f(lo)
    for _ in range(60):  # the brackets are π/2 wide: 2⁻⁶⁰ of that is below round-off
        mid = 0.5 * (lo + hi)
        same = np.sign(f(mid)) == np.sign(f_lo)
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
        f_lo = np.where(same, f(mid), f_lo)
    return 0.5 * (lo + hi)


def robin_slab_temperature(y: np.ndarray, t: float, length: float, diffusivity: float,
                           biot: float, initial: float, ambient: float,
                           terms: int = 200) -> np.ndarray:
    """1D slab, insulated at y = 0, convective at y = ``length`` (−k ∂T/∂y = h (T − T∞),
    Bi = h L / k), T(y, 0) = ``initial``, T∞ = ``ambient`` (K).

    (T − T∞)/(T0 − T∞) = Σ_n C_n cos(λ_n y/L) exp(−λ_n² α t/L²), λ_n tan λ_n = Bi,
    C_n = 4 sin λ_n / (2λ_n + sin 2λ_n) (Carslaw & Jaeger §3.10; Incropera Eq. 5.42).
    The terms fall as exp(−n²π² α t/L²): 200 are ample for α t/L² ≳ 10⁻⁴."""
    y = np.asarray(y, dtype=float)
    lam = robin_eigenvalues(biot, terms)
    coeff = 4 * np.sin(lam) / (2 * lam + np.sin(2 * lam))
    decay = np.exp(-lam**2 * diffusivity * t / length**2)
    theta = np.cos(np.outer(y / length, lam)) @ (coeff * decay)
    return ambient + (initial - ambient) * theta


def semi_infinite_temperature(y: np.ndarray, t: float, diffusivity: float,
                              wall: float = 100.0) -> np.ndarray:
    """A half-space y > 0 at 0 K whose wall is held at ``wall`` from t = 0:
    T = wall · erfc(y / (2√(α t)))."""
    from scipy.special import erfc  # noqa: PLC0415 (scipy.special only for this answer)

    return wall * erfc(np.asarray(y, dtype=float) / (2.0 * math.sqrt(diffusivity * t)))
