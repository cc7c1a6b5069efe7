"""Stability stress tests (issue 7): time steps over nine decades, conductivity contrasts of
10⁶ between cells, anisotropy ratios of 100; and where non-diagonal K loses monotonicity."""
import logging
import math

import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.solver import SCHEMES, TransientSolver, solve_steady

BCS = {"left": BC(), "right": BC("temperature", 20.0), "top": BC(),
       "bottom": BC("temperature", 100.0)}


def _checkerboard(grid, low, high):
    j, i = np.divmod(np.arange(grid.n), grid.nx)
    return np.where((i // 3 + j // 3) % 2 == 0, low, high)


@pytest.mark.parametrize("dt", [1e-3, 1e-1, 1e1, 1e3, 1e6])
@pytest.mark.parametrize("contrast", [1.0, 1e3, 1e6])
@pytest.mark.parametrize("anisotropy", [1.0, 100.0])
def test_diagonal_k_stays_within_initial_and_boundary_values(dt, contrast, anisotropy):
    """Implicit Euler with an M-matrix: the discrete maximum principle, for any dt."""
    grid = Grid.uniform(1.0, 0.4, 24, 10)
    kxx = _checkerboard(grid, 1.0, contrast)
    k = np.column_stack([kxx, kxx / anisotropy, np.zeros(grid.n)])
    solver = TransientSolver(grid, 2e5, k, BCS, 50.0, dt)
    assert solver.operator.monotone
    rec = solver.march(30, range(grid.n))
    assert np.all(np.isfinite(rec["probes"]))
    assert rec["probes"].min() >= 20.0 - 1e-9 and rec["probes"].max() <= 100.0 + 1e-9


@pytest.mark.parametrize("scheme", SCHEMES)
def test_all_schemes_finite_at_extreme_steps(scheme):
    grid = Grid.uniform(1.0, 0.4, 12, 6)
    k = np.column_stack([_checkerboard(grid, 1e-3, 1e3), _checkerboard(grid, 1e3, 1e-3),
                         np.zeros(grid.n)])
    for dt in (1e-3, 1e6):
        solver = TransientSolver(grid, 2e5, k, BCS, 50.0, dt, scheme=scheme)
        rec = solver.march(20, range(grid.n))
        assert np.all(np.isfinite(rec["probes"]))
        if scheme != "crank-nicolson":  # CN is not L-stable: at dt = 1e6 s it rings
            assert rec["probes"][-1].min() >= 20.0 - 1e-6
            assert rec["probes"][-1].max() <= 100.0 + 1e-6


def _rotated(k1, k2, theta):
    c, s = math.cos(theta), math.sin(theta)
    return [k1 * c * c + k2 * s * s, k1 * s * s + k2 * c * c, (k1 - k2) * c * s]


def test_weak_cross_terms_are_flagged_but_stay_in_bounds():
    """Anisotropy 1.25 at 0.3 rad (|Kxy| = 6 % of √(Kxx Kyy)): the stencil is flagged (any
    Kxy ≠ 0 is), with positive couplings of a few % of the diagonal, and no overshoot shows."""
    grid = Grid.uniform(1.0, 1.0, 10, 10)
    solver = TransientSolver(grid, 2e5, _rotated(10.0, 8.0, 0.3), BCS, 50.0, 100.0)
    assert not solver.operator.monotone and solver.stats.warnings
    assert solver.operator.positive_coupling < 0.05
    rec = solver.march(50, range(grid.n))
    assert rec["probes"].min() >= 20.0 - 1e-9 and rec["probes"].max() <= 100.0 + 1e-9


CORNER = {"left": BC("temperature", 100.0), "right": BC("temperature", 0.0),
          "top": BC("temperature", 0.0), "bottom": BC("temperature", 0.0)}


@pytest.mark.parametrize("anisotropy", [10.0, 100.0, 1000.0])
def test_strong_anisotropy_off_axes_warns_and_stays_finite(caplog, anisotropy):
    """Anisotropy at 45°, left side at 100 K, the others at 0 K, 16 × 16 cells: the solver
    warns that the nine-point stencil is not monotone, and stays finite and below 100 K."""
    grid = Grid.uniform(1.0, 1.0, 16, 16)
    with caplog.at_level(logging.WARNING):
        solver = TransientSolver(grid, 2e5, _rotated(anisotropy, 1.0, math.pi / 4), CORNER, 0.0,
                                 1e4)
    assert not solver.operator.monotone and solver.operator.wrong_sign_cells.size > 0
    assert any("non-monotone" in r.message for r in caplog.records)
    rec = solver.march(50, range(grid.n))  # SuperLU: the matrix is not diagonally dominant
    assert np.all(np.isfinite(rec["probes"]))
    assert rec["probes"].max() <= 100.0


@pytest.mark.parametrize("anisotropy", [10.0, 100.0])
def test_the_undershoot_vanishes_under_refinement(anisotropy):
    """The continuous problem obeys the maximum principle (T ≥ 0 K here); a consistent scheme
    converges to it, so the discrete undershoot below 0 K must shrink as the grid is refined:
    at every halving of h, and by more than 100× from 16² to 128² cells (steady state; at
    anisotropy 100 the first halving is still pre-asymptotic, so no fixed rate per step)."""
    undershoot = []
    for n in (16, 32, 64, 128):
        grid = Grid.uniform(1.0, 1.0, n, n)
        t = solve_steady(grid, _rotated(anisotropy, 1.0, math.pi / 4), CORNER)
        undershoot.append(max(-t.min(), 0.0))
    assert undershoot[0] > 0  # the coarse grid does undershoot
    assert all(b < a for a, b in zip(undershoot, undershoot[1:]))
    assert undershoot[-1] < undershoot[0] / 100
