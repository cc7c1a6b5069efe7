"""The FVM against known answers (docs/method.md §5): the 1D slab series solution and its
convergence orders, a rotated anisotropic manufactured solution, the energy balance."""
import math

import numpy as np
import pytest

from grainheat.clients.fvm.analytic import slab_temperature
from grainheat.clients.fvm.grid import Grid
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.solver import SCHEMES, TransientSolver, solve_steady

RHO_CP = 230550.0
K = 26.0
ALPHA = K / RHO_CP
L = 0.5077
T_HOT = 100.0
SLAB = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", T_HOT)}


def slab_exact(y, t):
    return slab_temperature(y, t, L, ALPHA, T_HOT)


def slab_run(ny, dt, t_end=2000.0, scheme="euler"):
    grid = Grid.uniform(0.1, L, 1, ny)
    s = TransientSolver(grid, RHO_CP, [K, K, 0.0], SLAB, 0.0, dt, scheme=scheme)
    for _ in range(int(round(t_end / dt))):
        s.step()
    return grid, s.temperature


def slab_error(ny, dt, t_end=2000.0, scheme="euler"):
    grid, temperature = slab_run(ny, dt, t_end, scheme)
    return float(np.max(np.abs(temperature - slab_exact(grid.yc, t_end))))


def _order(h, e):
    return np.polyfit(np.log(h), np.log(e), 1)[0]


def test_slab_matches_series_solution():
    assert slab_error(64, 1.0, scheme="bdf2") < 0.05  # K, of 100 K


def test_slab_second_order_in_space():
    """BDF2 at dt = 0.5 s keeps the time error far below the spatial one on these grids."""
    sizes = np.array([8, 16, 32])
    errors = [slab_error(n, 0.5, scheme="bdf2") for n in sizes]
    assert _order(1.0 / sizes, errors) == pytest.approx(2.0, abs=0.15)


def test_slab_first_order_in_time_implicit_euler():
    """On 256 cells the spatial error (≈1e-4 K) is far below Euler's time error."""
    dts = np.array([40.0, 20.0, 10.0])
    errors = [slab_error(256, dt) for dt in dts]
    assert _order(dts, errors) == pytest.approx(1.0, abs=0.1)


def _decaying_mode(dt, scheme, ny=64, t_end=2000.0):
    """T(0) = 50 sin(πy/2L), T = 0 at y = 0, insulated top: a smooth start (Crank–Nicolson is
    not L-stable: from a jump its stiff modes ring, so its order shows only on smooth data)."""
    grid = Grid.uniform(0.1, L, 1, ny)
    bcs = dict(SLAB, bottom=BC("temperature", 0.0))
    t0 = 50.0 * np.sin(np.pi * grid.yc / (2 * L))
    s = TransientSolver(grid, RHO_CP, [K, K, 0.0], bcs, t0, dt, scheme=scheme)
    for _ in range(int(round(t_end / dt))):
        s.step()
    return s.temperature


@pytest.mark.parametrize("scheme", ["bdf2", "crank-nicolson"])
def test_second_order_schemes_converge_at_second_order_in_time(scheme):
    """Time error alone: against the same grid stepped at dt = 0.5 s with the same scheme."""
    reference = _decaying_mode(0.5, scheme)
    dts = np.array([100.0, 50.0, 25.0])
    errors = [np.max(np.abs(_decaying_mode(dt, scheme) - reference)) for dt in dts]
    assert _order(dts, errors) == pytest.approx(2.0, abs=0.15)


def _mms(n, k):
    """T = sin(πx) sin(πy) on the unit square, T = 0 on the sides, constant tensor K:
    q = −∇·(K∇T) = π² (Kxx + Kyy) T − 2 Kxy π² cos(πx) cos(πy)."""
    grid = Grid.uniform(1.0, 1.0, n, n)
    x, y = grid.centres()
    exact = np.sin(np.pi * x) * np.sin(np.pi * y)
    q = np.pi**2 * ((k[0] + k[1]) * exact - 2 * k[2] * np.cos(np.pi * x) * np.cos(np.pi * y))
    zero = {side: BC("temperature", 0.0) for side in ("left", "right", "bottom", "top")}
    return float(np.max(np.abs(solve_steady(grid, k, zero, q) - exact)))


def test_rotated_anisotropic_manufactured_solution_second_order():
    theta, k1, k2 = 0.4, 10.0, 1.0  # principal conductivities, rotated by θ
    c, s = math.cos(theta), math.sin(theta)
    k = [k1 * c * c + k2 * s * s, k1 * s * s + k2 * c * c, (k1 - k2) * c * s]
    sizes = np.array([16, 32, 64])
    errors = [_mms(n, k) for n in sizes]
    assert errors[-1] < 2e-3
    assert _order(1.0 / sizes, errors) == pytest.approx(2.0, abs=0.2)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_energy_balance_to_round_off(scheme, rng):
    """Heat in through the boundary (fixed-T and flux sides) = heat stored, every step,
    with a random anisotropic K field (interior fluxes must cancel exactly)."""
    grid = Grid.graded(1.0, 0.5, 12, 7, ratio_x=1.1, ratio_y=0.9)
    k = np.column_stack([rng.uniform(1, 50, grid.n), rng.uniform(1, 50, grid.n),
                         rng.uniform(-0.5, 0.5, grid.n)])
    bcs = {"left": BC("flux", 300.0), "right": BC(), "bottom": BC("temperature", 100.0),
           "top": BC("temperature", 20.0)}
    s = TransientSolver(grid, rng.uniform(1e5, 3e5, grid.n), k, bcs, 0.0, 5.0, scheme=scheme)
    history = [s.temperature.copy()]
    for _ in range(40):
        s.step()
        history.append(s.temperature.copy())
    c, op, dt = s.capacity, s.operator, s.dt
    inflow = np.array([op.boundary_heat_flow(t) for t in history])
    for n in range(1, len(history)):
        if scheme == "euler" or (scheme == "bdf2" and n == 1):
            stored, expected = c @ (history[n] - history[n - 1]), dt * inflow[n]
        elif scheme == "bdf2":
            stored = c @ (1.5 * history[n] - 2 * history[n - 1] + 0.5 * history[n - 2])
            expected = dt * inflow[n]
        else:
            stored = c @ (history[n] - history[n - 1])
            expected = dt * 0.5 * (inflow[n] + inflow[n - 1])
        assert stored == pytest.approx(expected, rel=1e-10, abs=1e-9 * abs(dt * inflow[1]))


def test_amg_solver_matches_direct():
    """The iterative path (for grids too large to factorize) agrees with SuperLU."""
    grid = Grid.uniform(1.0, 0.5, 40, 20)
    k = [5.0, 20.0, 0.0]
    a = TransientSolver(grid, 2e5, k, SLAB, 0.0, 10.0, scheme="bdf2")
    b = TransientSolver(grid, 2e5, k, SLAB, 0.0, 10.0, scheme="bdf2", linear_solver="amg")
    for _ in range(20):
        a.step()
        b.step()
    assert b.temperature == pytest.approx(a.temperature, abs=1e-6)
