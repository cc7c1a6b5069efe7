"""Boundary values that vary along a side and in time (issue 24, item 3): a list along the
side (equal segments, each boundary cell takes the segment that holds its centre), a time
table {times, values} (linear in time, constant beyond its ends), or both ([time][segment]).
They enter only the right-hand side, so nothing is re-factorized.

Exact answers: (i) steady layered columns, each an independent 1-D problem, to round-off;
(ii) a wall rising linearly in time, T_w = a t, on a deep slab against 4 a t i²erfc(y/(2√(αt)))
at the grid's order and the schemes' time orders; (iii) a flux switched on by a time table:
the heat taken up equals each scheme's quadrature of ∫q dt · length to round-off (the exact
integral for Crank–Nicolson and the error controller); (iv) the discrete maximum principle
with the min and max over space and time of the boundary values."""
import math

import numpy as np
import pytest
from scipy.special import erfc

from grainheat.clients.fvm.grid import Grid, wall_layer
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.operators import assemble
from grainheat.clients.fvm.scene import Scene, SceneError, load_scene
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import TransientSolver, solve_steady

from .test_scene_and_coupling import SCENES

TINY = 1e-30  # W/(mK): the conductivity across the columns; its coupling (~1e-30 of the
              # one along them) is far below round-off, so each column is its own 1-D problem


# ---------------------------------------------------------------- (i) steady layered columns
def _column_answer(k_layers, widths, bottom, top):
    """T at the cell centres of a layered 1-D column held at ``bottom`` and ``top``: the
    resistances in series, R(y) = Σ dy/k below the centre, T = T_b + (T_t − T_b) R/R_total."""
    r_faces = np.concatenate([[0.0], np.cumsum(widths / k_layers)])
    r_centres = r_faces[:-1] + 0.5 * widths / k_layers
    return bottom + (top - bottom) * r_centres / r_faces[-1]


@pytest.mark.parametrize("along", ["y", "x"])
def test_steady_columns_with_values_along_the_sides_are_exact(along):
    """8 columns of 6 layered cells (K along them 1, 3, 0.5, 2, 7, 0.25 W/(mK), graded
    widths): the two ends hold lists of 4 values (2 columns a segment) and 8 values (one a
    column). Each column's piecewise-linear profile is exact at the centres, to 1e-12 K (the
    round-off of 100 K answers is ~1e-14 K)."""
    n_cols, n_rows = 8, 6
    k_layers = np.array([1.0, 3.0, 0.5, 2.0, 7.0, 0.25])
    widths = np.array([0.01, 0.02, 0.015, 0.03, 0.01, 0.025])
    low = [10.0, 20.0, -30.0, 40.0]                      # 4 segments: 2 columns each
    high = [100.0, 0.0, 50.0, -20.0, 5.0, 75.0, 60.0, 1.0]  # one per column
    col_low = np.repeat(low, 2)
    if along == "y":  # columns along y: bottom and top hold the lists
        grid = Grid.from_widths(np.full(n_cols, 0.05), widths)
        k = np.column_stack([np.full(grid.n, TINY), np.repeat(k_layers, n_cols),
                             np.zeros(grid.n)])
        bcs = {"left": BC(), "right": BC(), "bottom": BC("temperature", low),
               "top": BC("temperature", high)}
    else:  # rows along x: left and right hold them
        grid = Grid.from_widths(widths, np.full(n_cols, 0.05))
        k = np.column_stack([np.tile(k_layers, n_cols), np.full(grid.n, TINY),
                             np.zeros(grid.n)])
        bcs = {"bottom": BC(), "top": BC(), "left": BC("temperature", low),
               "right": BC("temperature", high)}
    t = solve_steady(grid, k, bcs)
    t = t.reshape(n_rows, n_cols) if along == "y" else t.reshape(n_cols, n_rows).T
    for c in range(n_cols):
        exact = _column_answer(k_layers, widths, col_low[c], high[c])
        assert np.abs(t[:, c] - exact).max() < 1e-12, c


SCENE_TOML = """
[domain]
lx = 0.8
ly = 0.2

[grid]
nx = 8
ny = 2

[microstructure]
kind = "uniform"
porosity = 0.13

[conductivity]
provider = "field"
kxx = 26.0
kyy = 26.0

[boundary.bottom]
kind = "temperature"
value = [10.0, 20.0, 30.0]

[boundary.left]
kind = "flux"
value = {times = [0, 10], values = [0, 50]}

[boundary.right]
kind = "convective"
h = 5.0
value = {times = [0, 10], values = [[0, 1], [2, 3]]}

[time]
dt = 1.0
end = 20.0

[output]
times = [10.0, 20.0]
"""


def test_a_scene_list_along_a_side_takes_the_segment_of_each_cell_centre(tmp_path):
    """A scene file's forms: 3 values on the 8 uniform cells of the bottom split it at 1/3
    and 2/3: the centres 1/16, 3/16, 5/16 | 7/16, 9/16 | 11/16 … give 3, 2 and 3 cells; a
    time table is linear between its times and held beyond them; a [time][segment] table
    is both. The scene runs (the flux side: no maximum principle)."""
    (tmp_path / "scene.toml").write_text(SCENE_TOML)
    scene, base = load_scene(tmp_path / "scene.toml")
    grid = scene.grid.build(scene.domain.lx, scene.domain.ly)
    bcs = {s: BC(**b.model_dump()) for s, b in scene.boundary.items()}
    along_x = (grid.xc, 0.0, grid.x_faces[-1])
    along_y = (grid.yc, 0.0, grid.y_faces[-1])
    assert bcs["bottom"].values_along(*along_x).tolist() == [10.0] * 3 + [20.0] * 2 + [30.0] * 3
    assert bcs["left"].times == (0.0, 10.0) and not bcs["bottom"].varies_in_time
    assert bcs["left"].values_along(*along_y, 4.0) == pytest.approx([20.0, 20.0], rel=1e-15)
    assert bcs["right"].values_along(*along_y, 5.0) == pytest.approx([1.0, 2.0], rel=1e-15)
    assert bcs["right"].values_along(*along_y, 99.0).tolist() == [2.0, 3.0]  # held after
    assert bcs["right"].values_along(*along_y, -1.0).tolist() == [0.0, 1.0]  # and before
    result = run_scene(scene, base)
    assert result["maximum_principle"]["checked"] is False and result["steps"] == 20


# ---------------------------------------------------------------- (ii) a linearly rising wall
# The validation scene's material near the wall: K = 26 W/(mK), ρc_p = 230 550 J/(m³K)
# (α = 1.13e-4 m²/s, √(αt) = 10.6 mm at 1 s), a 0.5077 m deep column from 0 K whose bottom
# rises as T_w = a t (a = 100 K/s: the table {times = [0, 1], values = [0, 100]}): at 1 s a
# half-space (depth/√(αt) ≈ 48), T = 4 a t i²erfc(y/(2√(αt))) (Carslaw & Jaeger §2.5).
K_DEEP, RC_DEEP, DEPTH, RATE = 26.0, 230550.0, 0.5077, 100.0
RISING = {"times": [0.0, 1.0], "values": [0.0, RATE]}


def i2erfc(z):
    """The second repeated integral of erfc: ((1 + 2z²) erfc z − 2z e^{−z²}/√π)/4."""
    z = np.asarray(z, dtype=float)
    return ((1 + 2 * z**2) * erfc(z) - 2 * z * np.exp(-z**2) / math.sqrt(math.pi)) / 4


def _rising(dy, dt: float, scheme: str, tolerance: float | None = None, t: float = 1.0):
    """(T at the centres, exact T there, solver) at t for the rising wall."""
    grid = Grid.from_widths([0.1], dy)
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", RISING)}
    solver = TransientSolver(grid, RC_DEEP, [K_DEEP, K_DEEP, 0.0], bcs, 0.0, dt, scheme)
    if tolerance is None:
        solver.march(int(round(t / dt)))
    else:
        solver.integrate_adaptive(t, tolerance, first_step=dt)
    _, y = grid.centres()
    exact = 4 * RATE * t * i2erfc(y / (2 * math.sqrt(K_DEEP / RC_DEEP * t)))
    return solver.temperature, exact, solver


def test_i2erfc_is_the_second_integral_of_erfc():
    """i²erfc(0) = 1/4, and its second derivative is erfc (central differences, to 1e-6)."""
    assert i2erfc(0.0) == pytest.approx(0.25, abs=1e-15)
    z, h = np.linspace(0.1, 3.0, 30), 1e-3
    second = (i2erfc(z + h) - 2 * i2erfc(z) + i2erfc(z - h)) / h**2
    assert np.abs(second - erfc(z)).max() < 1e-6


def test_a_linearly_rising_wall_converges_to_the_i2erfc_answer():
    """BDF2 at dt = 1 ms / 2^m (its time error, ~1e-5 K, far below the grid's) on wall
    layers that halve the first cell, take the ratio's square root and double the cells:
    the error (max over centres, of a 100 K wall) falls at the grid's second order —
    measured 1.18, 0.363, 0.100, 0.0264 K, orders 1.70, 1.86, 1.93; required ≥ 1.5 and the
    finest ≤ 0.03 K. The matrix is factorized once per scheme matrix (2 for BDF2: its Euler
    start and its own), not once per step."""
    errors = []
    for m in range(4):
        dy = wall_layer(DEPTH, 16 * 2**m, 0.004 / 2**m, 1.4 ** (0.5**m))
        t, exact, solver = _rising(dy, 1e-3 / 2**m, "bdf2")
        errors.append(float(np.abs(t - exact).max()))
        assert solver.stats.factorizations == 2 and solver.stats.assemblies == 1
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert min(orders) >= 1.5 and errors[-1] <= 0.03, (errors, orders)


@pytest.mark.parametrize("scheme, order", [("euler", 1), ("crank-nicolson", 2), ("bdf2", 2)])
def test_the_rising_wall_is_taken_at_each_schemes_time_order(scheme, order):
    """On one 32-cell wall layer, the difference from a dt = 1/6400 s BDF2 run (the space
    error cancels) at dt = 1/100, 1/200, 1/400 s falls at the scheme's order p: observed
    ≥ p − 0.1 (measured 0.998/0.999 Euler, 1.996/1.984 Crank–Nicolson, 2.005/2.006 BDF2).
    Evaluating the wall at the wrong time — t^n for BDF2, or only t^{n+1} in
    Crank–Nicolson — is an O(dt) error and drops the order to 1."""
    dy = wall_layer(DEPTH, 32, 0.002, 1.4**0.5)
    reference, _, _ = _rising(dy, 1 / 6400, "bdf2")
    errors = [float(np.abs(_rising(dy, 1 / (100 * 2**m), scheme)[0] - reference).max())
              for m in range(3)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert min(orders) >= order - 0.1, (errors, orders)


def test_the_error_controller_sees_the_rising_wall_at_its_own_times():
    """The controller at 1e-3 K on the finest wall layer: within 0.03 K of i²erfc (the
    grid's 0.0264 K; measured 0.02637 K), with a handful of factorizations (one per rung:
    measured 10 for 249 steps, at most 20 allowed)."""
    dy = wall_layer(DEPTH, 128, 0.0005, 1.4**0.125)
    t, exact, solver = _rising(dy, 1e-4, "euler", tolerance=1e-3)
    assert np.abs(t - exact).max() <= 0.03
    assert solver.stats.factorizations <= 20 and solver.stats.assemblies == 1


# ---------------------------------------------------------------- (iii) a flux switched on
# A 0.3 × 0.1 m plate of 6 × 4 cells (graded in y, K_xy ≠ 0 so every coupling is there), all
# sides insulated but the bottom: from 0 at t0 = 20 s its flux ramps to 400 W/m² on the
# left half and 1000 W/m² on the right at 30 s, and holds. Heat taken up to 60 s, exactly
# (per m of depth): ∫ q dt · length = 0.15 (400 + 1000)(10/2 + 30) = 7350 J.
T0_ON, T_FULL, T_END = 20.0, 30.0, 60.0
Q_LEFT, Q_RIGHT, LX = 400.0, 1000.0, 0.3
SWITCH = {"times": [T0_ON, T_FULL], "values": [[0.0, 0.0], [Q_LEFT, Q_RIGHT]]}
FULL_POWER = 0.5 * LX * (Q_LEFT + Q_RIGHT)  # W, once on
HEAT = FULL_POWER * (0.5 * (T_FULL - T0_ON) + (T_END - T_FULL))  # 7350 J


def _plate(scheme: str, dt: float, tolerance: float | None = None):
    grid = Grid.graded(LX, 0.1, 6, 4, 1.0, 0.8)  # the halves split at a face
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("flux", SWITCH)}
    solver = TransientSolver(grid, 2e5, [3.0, 1.0, 0.8], bcs, 0.0, dt, scheme)
    if tolerance is None:
        record = solver.march(int(round(T_END / dt)))
    else:
        record = solver.integrate_adaptive(T_END, tolerance, first_step=dt, steady_stop=False)
    return solver.stored_heat(np.zeros(grid.n)), solver, record


def _bdf2_heat(dt: float) -> float:
    """BDF2's own quadrature: with 1ᵀA = 0 its energy steps D_n = E_n − E_{n−1} obey
    D_1 = dt Q(t_1) (the Euler start) and 1.5 D_{n+1} − 0.5 D_n = dt Q(t_{n+1})."""
    def power(t):
        return FULL_POWER * min(max((t - T0_ON) / (T_FULL - T0_ON), 0.0), 1.0)
    steps = int(round(T_END / dt))
    d = [dt * power(dt)]
    for n in range(1, steps):
        d.append((dt * power((n + 1) * dt) + 0.5 * d[-1]) / 1.5)
    return float(sum(d))


@pytest.mark.parametrize("scheme, dt, expected", [
    # implicit Euler takes b at each step's end (the right-endpoint rule): over the ramp
    # (a whole number of steps) that is Q_full dt/2 more than the integral, exactly
    ("euler", 2.0, HEAT + FULL_POWER * 2.0 / 2),
    ("euler", 0.5, HEAT + FULL_POWER * 0.5 / 2),
    ("crank-nicolson", 2.0, HEAT),  # the trapezoid rule: exact for b linear over each step
    ("crank-nicolson", 0.5, HEAT),
    ("bdf2", 2.0, None), ("bdf2", 0.5, None)])
def test_a_switched_on_flux_puts_in_its_integral_to_round_off(scheme, dt, expected):
    """The stored heat Σ C T equals the heat put in, to 1e-12 relative: for Euler HEAT +
    Q_full dt/2, for Crank–Nicolson HEAT = 7350 J exactly, for BDF2 its own quadrature
    (its start-up transient decays by 1/3 a step: within 1e-9 of HEAT here, measured 2e-10
    at dt = 2 s)."""
    stored, solver, _ = _plate(scheme, dt)
    if expected is None:
        expected = _bdf2_heat(dt)
        assert expected == pytest.approx(HEAT, rel=1e-9)
    assert stored == pytest.approx(expected, rel=1e-12, abs=0)
    assert solver.operator.flux_inflow == 0.0  # b(0): the flux is off at t = 0
    assert solver.operator.flux_inflow_at(T_END) == pytest.approx(FULL_POWER, rel=1e-14)


def test_the_error_controller_puts_in_the_exact_integral():
    """Its accepted step 2 T½ − T₁ takes in h·Q(t + h/2) — the midpoint rule, exact for the
    piecewise-linear Q when the steps land on the table's times (20 s and 30 s): the stored
    heat is HEAT = 7350 J to 1e-12 relative. Evaluating both half steps at t + h, or
    stepping across the kinks, breaks it. (A first step of 0.3 s: its ladder of steps
    0.3·2^k alone cannot reach 20 s.)"""
    stored, solver, record = _plate("euler", 0.3, tolerance=1e-3)
    assert stored == pytest.approx(HEAT, rel=1e-12, abs=0)
    assert {T0_ON, T_FULL} <= set(record["times"].tolist()) and solver.stats.steps > 10


def test_the_steady_stop_waits_for_the_boundary_to_settle():
    """From 0 K with the bottom held at 0 K until 500 s and then rising to 50 K at 600 s:
    at the start nothing changes at all, yet the controller must not stop there; it runs
    on and the bottom cell ends near 50 K (within 5 K at 2000 s)."""
    grid = Grid.uniform(0.1, 0.1, 1, 5)
    table = {"times": [0.0, 500.0, 600.0], "values": [0.0, 0.0, 50.0]}
    bcs = {"left": BC(), "right": BC(), "top": BC(), "bottom": BC("temperature", table)}
    solver = TransientSolver(grid, 1e5, [10.0, 10.0, 0.0], bcs, 0.0, 1.0)
    record = solver.integrate_adaptive(2000.0, 0.01, first_step=1.0, steady_stop=True)
    assert solver.temperature[0] > 45.0
    stop = record["counts"]["steady_state_stop_s"]
    assert stop is None or stop >= 600.0


# ---------------------------------------------------------------- (iv) the maximum principle
def _scene(boundary: dict, end: float = 200.0, **extra) -> Scene:
    data = {"domain": {"lx": 0.4, "ly": 0.2}, "grid": {"nx": 8, "ny": 4},
            "microstructure": {"kind": "uniform", "porosity": 0.13},
            "conductivity": {"provider": "field", "kxx": 26.0, "kyy": 26.0},
            "initial": {"temperature": 20.0},
            "boundary": boundary, "time": {"dt": 1.0, "end": end, **extra},
            "output": {"times": [50.0, 100.0, 200.0]},
            "probes": [{"name": "A", "x": 0.2, "y": 0.02}]}
    return Scene.model_validate(data)


@pytest.mark.parametrize("extra", [{}, {"scheme": "bdf2"}, {"tolerance": 0.01}])
def test_the_maximum_principle_bounds_by_the_values_over_space_and_time(extra):
    """From 20 K: the bottom held at a table that rises 0 → 80 K by 50 s and falls to 30 K
    at 100 s, the top a convective T∞ of [10, −5] K along it behind h = 50: the bounds are
    [−5, 80] K (min and max over space and time, not the values at t = 0), they hold, and
    the run does go above every value of t = 0 (the bottom probe passes 40 K)."""
    scene = _scene({"bottom": {"kind": "temperature",
                               "value": {"times": [0.0, 50.0, 100.0],
                                         "values": [0.0, 80.0, 30.0]}},
                    "top": {"kind": "convective", "value": [10.0, -5.0], "h": 50.0}}, **extra)
    result = run_scene(scene, SCENES, keep_arrays=True)
    mp = result["maximum_principle"]
    assert mp["checked"] and mp["bounds_k"] == [-5.0, 80.0] and mp["held"], mp
    assert mp["max_k"] > 40.0 and not result["warnings"]
    assert mp["guaranteed"] == (not extra)
    assert result["arrays"]["probes"]["A"].max() > 40.0


def test_a_time_varying_flux_side_is_not_checked():
    """A flux table that is 0 at t = 0 but not later adds heat: no maximum principle."""
    scene = _scene({"bottom": {"kind": "flux",
                               "value": {"times": [0.0, 10.0], "values": [0.0, 100.0]}}})
    assert not run_scene(scene, SCENES)["maximum_principle"]["checked"]


def test_a_varying_boundary_changes_only_the_right_hand_side():
    """A run with a time table factorizes once and assembles once (implicit Euler,
    SuperLU: the banded path's compiled loop takes one b), and b(t) is b(0) where the
    table starts, b(t_end) where it ends."""
    grid = Grid.uniform(0.4, 0.2, 8, 4)
    table = {"times": [0.0, 10.0], "values": [[0.0, 5.0], [100.0, 50.0]]}
    bcs = {"left": BC(), "right": BC("temperature", 1.0), "top": BC(),
           "bottom": BC("temperature", table)}
    solver = TransientSolver(grid, 1e5, [5.0, 2.0, 1.0], bcs, 0.0, 1.0)
    solver.march(20)
    assert solver.stats.factorizations == 1 and solver.stats.assemblies == 1
    steady = dict(bcs, bottom=BC("temperature", [100.0, 50.0]))
    at_end = assemble(grid, [5.0, 2.0, 1.0], steady)
    assert np.allclose(solver.operator.source_at(10.0), at_end.source, rtol=1e-13,
                       atol=1e-12 * np.abs(at_end.source).max())
    assert np.allclose(solver.operator.source_at(99.0), at_end.source, rtol=1e-13,
                       atol=1e-12 * np.abs(at_end.source).max())
    start = assemble(grid, [5.0, 2.0, 1.0], dict(bcs, bottom=BC("temperature", [0.0, 5.0])))
    assert np.array_equal(solver.operator.source_at(0.0), start.source)
    # faces in the order left, right, bottom, top: the right side's 4, then the bottom's 8
    assert solver.operator.boundary_temperature_at(5.0)[4:].tolist() == [50.0] * 4 + [27.5] * 4


def test_the_heat_balance_holds_with_varying_held_and_convective_sides():
    """Crank–Nicolson with a bottom held at a [time][segment] table and a top T∞ table
    behind h = [20, 80] (K_xy ≠ 0): each step's stored heat is the trapezoid rule of the
    boundary inflow at its two ends, dt (H(T^n, t^n) + H(T^{n+1}, t^{n+1}))/2, to 1e-12 of
    the heat stored (the round-off of the difference); the inflow needs its time once a value
    varies."""
    grid = Grid.graded(0.4, 0.2, 8, 4, 1.1, 0.9)
    bcs = {"left": BC(), "right": BC(),
           "bottom": BC("temperature", {"times": [0.0, 30.0], "values": [[0.0, 10.0],
                                                                         [90.0, 40.0]]}),
           "top": BC("convective", {"times": [5.0, 25.0], "values": [0.0, -60.0]},
                     [20.0, 80.0])}
    solver = TransientSolver(grid, 1e5, [5.0, 2.0, 1.0], bcs, 10.0, 1.0, "crank-nicolson")
    op = solver.operator
    total = 0.0
    for n in range(40):
        before, t_before = solver.stored_heat(np.zeros(grid.n)), solver.time
        inflow_before = op.boundary_heat_flow(solver.temperature, t_before)
        solver.step()
        inflow = 0.5 * (inflow_before + op.boundary_heat_flow(solver.temperature, solver.time))
        change = solver.stored_heat(np.zeros(grid.n)) - before
        assert abs(change - inflow) <= 1e-12 * max(abs(before), abs(change)), (n, change, inflow)
        total += abs(change)
    assert total > 1e4  # J moved: 1.3e4
    with pytest.raises(ValueError, match="needs t"):
        op.boundary_heat_flow(solver.temperature)


# ---------------------------------------------------------------- refusals
@pytest.mark.parametrize("value, match", [
    ({"times": [0.0, 10.0, 10.0], "values": [0.0, 1.0, 2.0]}, "value.times: must increase"),
    ({"times": [10.0, 0.0], "values": [0.0, 1.0]}, "value.times: must increase"),
    ({"times": [-1.0, 10.0], "values": [0.0, 1.0]}, r"value.times: .* ≥ 0"),
    ({"times": [0.0, 10.0], "values": [0.0, 1.0, 2.0]}, "value.values: one entry per time"),
    ({"times": [0.0, 10.0], "values": [[0.0, 1.0], [2.0]]}, "value.values: a table"),
    ({"times": [0.0, 10.0], "values": [0.0, 2e5]}, r"value.values: \|200000\| is beyond"),
    ({"times": [0.0], "values": [float("nan")]}, "finite number"),
    ({"times": [], "values": []}, "at least 1"),
    ([1.0, float("inf")], "finite number"),
    ([], "value: a number, a non-empty list"),
    ([0.0, -2e5], r"value: \|-200000\| is beyond"),
    ({"times": [0.0, 1.0], "vals": [0.0, 1.0]}, "value"),
    ({"times": [0.0, 1.0], "values": [0.0, 1.0], "expression": "20 + t"}, "value"),
    ("20 + 0.1*t", "value"),  # no expressions
])
def test_a_bad_boundary_value_is_refused_naming_the_field(value, match):
    with pytest.raises(ValueError, match=match):
        _scene({"bottom": {"kind": "temperature", "value": value}})


def test_a_flux_table_beyond_the_flux_limit_is_refused(tmp_path):
    scene = (SCENES / "baseline_isotropic.toml").read_text()
    scene += ('\n[boundary.left]\nkind = "flux"\n'
              'value = {times = [0, 1], values = [[0, 2e9], [0, 0]]}\n')
    (tmp_path / "scene.toml").write_text(scene)
    with pytest.raises(SceneError, match=r"boundary.left: value.values: \|2e\+09\| is beyond"):
        load_scene(tmp_path / "scene.toml")


@pytest.mark.parametrize("bad, match", [
    ({"kind": "temperature", "value": {"times": [0, 1], "values": [1.0]}}, "one entry per"),
    ({"kind": "temperature", "value": {"times": [1, 0], "values": [1.0, 2.0]}},
     "increase strictly"),
    ({"kind": "temperature", "value": [[1.0, 2.0]]}, "needs times"),
    ({"kind": "temperature", "value": [1.0, float("nan")]}, "must be finite"),
    ({"kind": "flux", "value": {"times": [0, 1], "values": [[1.0], [1.0, 2.0]]}},
     "all of one length"),
    ({"kind": "flux", "value": {"times": [0], "values": [1.0]}, "times": (0.0,)},
     "no separate times"),
    ({"kind": "flux", "value": "20 + t"}, "a number, a list"),
])
def test_a_bad_condition_value_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        BC(**bad)


def test_the_documented_value_forms_are_accepted():
    """Each ``value = …`` line of docs/formats.md's block of varying values is a valid
    temperature side, and its string counterexample is refused."""
    import re
    import tomllib
    from pathlib import Path

    from grainheat.clients.fvm.scene import BoundarySpec

    text = (Path(__file__).resolve().parents[2] / "docs" / "formats.md").read_text()
    block = text[text.index("**Boundary values that vary.**"):]
    block = re.search(r"```toml\n(.*?)```", block, re.S).group(1)
    lines = [line.split("#")[0] for line in block.splitlines() if line.startswith("value")]
    assert len(lines) == 4
    for line in lines:
        spec = BoundarySpec.model_validate({"kind": "temperature",
                                            **tomllib.loads(line)}, strict=True)
        BC(**spec.model_dump())
    with pytest.raises(ValueError, match="value"):
        BoundarySpec.model_validate({"kind": "temperature", "value": "20 + 0.1*t"},
                                    strict=True)
