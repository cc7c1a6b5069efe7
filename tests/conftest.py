"""Shared fixtures and the named tolerance table (STYLE.md practice 14)."""
from __future__ import annotations

import numpy as np
import pytest

# Named tolerances, each with its reason. float64 throughout.
TOLERANCE = {
    # round-off of sums of O(n) float64 terms of size O(1): n * eps with margin
    "roundoff": 1e-12,
    # leapfrog: energy error O((ω dt)²) over a contact; dt = 0.02 · 2/ω gives ~1e-3 at most
    "leapfrog_energy": 2e-3,
    # contact duration resolved to one step of dt = T_c / 500 -> 2 / 500 relative
    "contact_time": 5e-3,
    # forward Euler vs exact exponential at dt = τ/1000 over a few τ: O(dt/τ) relative
    "explicit_heat": 2e-3,
}


@pytest.fixture
def tol():
    return TOLERANCE


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
