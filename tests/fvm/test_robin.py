"""The convective (Robin) side and the wall-graded grid (issue 22): a Robin slab against its
series solution in every time scheme, the steady series-resistance answers to round-off, the
wall-normal K of each side in the Robin term, the discrete maximum principle with T∞ as a
bound, and the graded grid's convergence on the semi-infinite erfc problem."""
import math

import numpy as np
import pytest

from grainheat.clients.fvm.analytic import (
    robin_eigenvalues,
    robin_slab_temperature,
    semi_infinite_temperature,
)
from grainheat.clients.fvm.grid import Grid, wall_layer
from grainheat.clients.fvm.operators import BoundaryCondition as BC
from grainheat.clients.fvm.operators import assemble
from grainheat.clients.fvm.scene import Scene, load_scene, microstructure_of
from grainheat.clients.fvm.simulation import run_scene
from grainheat.clients.fvm.solver import TransientSolver, solve_steady

from .test_scene_and_coupling import SCENES

# ---------------------------------------------------------------- the transient Robin slab
# L = 0.1 m, k = 2 W/(mK), ρc_p = 1e6 J/(m³K) (α = 2e-6 m²/s, L²/α = 5000 s), h = 40 W/(m²K)
# (Bi = 2), from 0 K toward T∞ = 100 K; compared at t = 1000 s (Fo = 0.2) in every cell.
L_SLAB, K_SLAB, RC_SLAB, H_SLAB, T_INF = 0.1, 2.0, 1e6, 40.0, 100.0
T_END = 1000.0
# Tolerances from the schemes' orders. The error is C_x Δ² + C_t dt^p: second order in space
# (two-point fluxes, the film and the half cell in series), p = 1 (Euler) or 2 (CN, BDF2).
# Refining Δ and dt together by 2 must then cut it by 2^p: an observed order >= p − 0.1
# (0.1: the pre-asymptotic part, measured 1.09 for Euler and 2.00 for CN and BDF2). A wrong
# boundary term — the film alone without the half cell Δ/(2K) — is an O(Δ) error at the
# wall: the order falls to 1 and the second-order schemes fail. The absolute bound at the
# finer level (ny = 80, dt = 2.5 s) is the measured error with 10 % margin: 1.35e-3 K for
# CN and BDF2 (all but 1e-5 K of it spatial: 1.36e-3 K at dt → 0, i.e. C_x ≈ 8.7 K at
# Δ = L/ny) and 1.99e-2 K for Euler, whose C_t dt term (C_t ≈ 7.4e-3 K/s) dominates.
ORDER = {"euler": 1, "crank-nicolson": 2, "bdf2": 2}
BOUND = {"euler": 0.022, "crank-nicolson": 1.5e-3, "bdf2": 1.5e-3}
SPACE_80 = 1.5e-3  # K, the spatial error at ny = 80 (dt → 0), with its 10 %


def _slab(ny: int, dt: float, scheme: str, along: str = "y", tolerance: float | None = None):
    """The slab's error (K, max over cells) at T_END: along y (insulated bottom, Robin top,
    K_xx = 50 K_yy so a wrong component shows) or along x as the symmetric half of a 2L slab
    with Robin on both sides (left and right; K_yy = 50 K_xx)."""
    if along == "y":
        grid = Grid.uniform(0.01, L_SLAB, 1, ny)
        k = [50 * K_SLAB, K_SLAB, 0.0]
        bcs = {"left": BC(), "right": BC(), "bottom": BC(),
               "top": BC("convective", T_INF, H_SLAB)}
    else:
        grid = Grid.uniform(2 * L_SLAB, 0.01, 2 * ny, 1)
        k = [K_SLAB, 50 * K_SLAB, 0.0]
        bcs = {"left": BC("convective", T_INF, H_SLAB), "right": BC("convective", T_INF, H_SLAB),
               "bottom": BC(), "top": BC()}
    solver = TransientSolver(grid, RC_SLAB, k, bcs, 0.0, dt, scheme)
    if tolerance is None:
        solver.march(int(round(T_END / dt)))
    else:
        solver.integrate_adaptive(T_END, tolerance, first_step=dt)
    x, y = grid.centres()
    distance = y if along == "y" else np.abs(x - L_SLAB)  # from the insulated (mid) plane
    exact = robin_slab_temperature(distance, T_END, L_SLAB, K_SLAB / RC_SLAB,
                                   H_SLAB * L_SLAB / K_SLAB, 0.0, T_INF)
    return float(np.abs(solver.temperature - exact).max())


def test_the_eigenvalues_solve_lambda_tan_lambda_equals_biot():
    lam = robin_eigenvalues(2.0, 200)
    # to round-off: λ tan λ's slope at a root is ≈ λ + Bi²/λ, so λ's own rounding (ε λ,
    # λ < 630) shows as ≈ ε λ² ≈ 1e-10 in the product
    assert lam * np.tan(lam) == pytest.approx(np.full(200, 2.0), rel=1e-9)
    assert np.all(np.diff(lam) > 0) and lam[0] == pytest.approx(1.0768739863, abs=1e-9)
    # the series is the initial state at t = 0+ away from the wall (200 terms: within 1e-3)
    y = np.linspace(0, 0.8 * L_SLAB, 9)
    assert robin_slab_temperature(y, 1e-3, L_SLAB, 2e-6, 2.0, 0.0, 100.0) == pytest.approx(
        np.zeros(9), abs=1e-3)


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("along", ["y", "x"])
@pytest.mark.parametrize("scheme", ["euler", "crank-nicolson", "bdf2"])
def test_robin_slab_matches_the_series_at_the_schemes_order(scheme, along):
    coarse, fine = _slab(40, 5.0, scheme, along), _slab(80, 2.5, scheme, along)
    order = math.log2(coarse / fine)
    assert order >= ORDER[scheme] - 0.1, (coarse, fine)
    assert fine <= BOUND[scheme]


def test_robin_slab_with_error_controlled_steps():
    """The controller (local error 1e-4 K per step) adds at most a few tolerances to the
    spatial error: measured 1.387e-3 K against 1.36e-3 K at dt → 0."""
    assert _slab(80, 1.0, "euler", tolerance=1e-4) <= SPACE_80 + 3e-4


# ---------------------------------------------------------------- steady: resistances in series
def test_steady_two_resistances_in_series_are_exact():
    """Bottom at 100 K, top 20 K behind h = 40 W/(m²K), K = 2, L = 0.1 m: the flux is
    ΔT/(L/K + 1/h) and T is linear; the film and the half cell in series reproduce it to
    round-off, and the heat in at the bottom equals the heat out at the top."""
    grid = Grid.uniform(0.05, 0.1, 2, 10)
    bcs = {"left": BC(), "right": BC(), "bottom": BC("temperature", 100.0),
           "top": BC("convective", 20.0, 40.0)}
    t = solve_steady(grid, [2.0, 2.0, 0.0], bcs)
    q = 80.0 / (0.1 / 2.0 + 1 / 40.0)
    _, y = grid.centres()
    assert t == pytest.approx(100.0 - q * y / 2.0, abs=1e-11)
    assert assemble(grid, [2.0, 2.0, 0.0], bcs).boundary_heat_flow(t) == pytest.approx(
        0.0, abs=1e-9)


def test_steady_film_layers_film_is_exact():
    """Robin on both sides of two layers (interface on a face): q = ΔT/(1/h₁ + L₁/K₁ +
    L₂/K₂ + 1/h₂), T piecewise linear; a contact resistance R is h = 1/R."""
    grid = Grid.uniform(0.1, 1.0, 1, 20)
    _, y = grid.centres()
    k = np.where(y < 0.5, 1.0, 10.0)
    bcs = {"left": BC(), "right": BC(), "bottom": BC("convective", 100.0, 4.0),
           "top": BC.contact(0.0, 0.2)}
    assert bcs["top"] == BC("convective", 0.0, 5.0)
    t = solve_steady(grid, np.column_stack([k, k, 0 * k]), bcs)
    q = 100.0 / (1 / 4.0 + 0.5 / 1.0 + 0.5 / 10.0 + 0.2)
    wall = 100.0 - q / 4.0
    exact = np.where(y < 0.5, wall - q * y, wall - q * 0.5 - q * (y - 0.5) / 10.0)
    assert t == pytest.approx(exact, abs=1e-11)


@pytest.mark.parametrize("wall", ["top", "right"])
def test_the_wall_normal_conductivity_enters_the_robin_term(wall):
    """2-D, K_xx = 50, K_yy = 2: a horizontal wall's film is in series with K_yy's half cell,
    a vertical wall's with K_xx's; the 1-D answer q = ΔT/(L/K_nn + 1/h) holds in every cell
    to round-off. Using the other component would miss it by a factor ~2 in the film term."""
    k = [50.0, 2.0, 0.0]
    hot = BC("temperature", 100.0)
    robin = BC("convective", 20.0, 40.0)
    if wall == "top":
        grid = Grid.uniform(0.3, 0.1, 6, 10)
        bcs = {"left": BC(), "right": BC(), "bottom": hot, "top": robin}
        k_nn, coord = 2.0, grid.centres()[1]
    else:
        grid = Grid.uniform(0.1, 0.3, 10, 6)
        bcs = {"left": hot, "right": robin, "bottom": BC(), "top": BC()}
        k_nn, coord = 50.0, grid.centres()[0]
    t = solve_steady(grid, k, bcs)
    q = 80.0 / (0.1 / k_nn + 1 / 40.0)
    assert t == pytest.approx(100.0 - q * coord / k_nn, abs=1e-10)


def test_h_along_a_side_is_per_segment_by_the_cell_centres():
    """h = [10, 20, 30, 40] on a bottom of 8 cells: two cells per segment; on a graded x the
    cells take the segment holding their centre. Each face conducts a h/(1 + h Δ/(2K))."""
    h = [10.0, 20.0, 30.0, 40.0]
    bcs = {"left": BC(), "right": BC(), "bottom": BC("convective", 0.0, h), "top": BC()}
    uniform, graded = Grid.uniform(2.0, 0.5, 8, 3), Grid.graded(2.0, 0.5, 8, 3, ratio_x=1.3)
    for grid, expected in ((uniform, [10, 10, 20, 20, 30, 30, 40, 40]),
                           (graded, np.asarray(h)[np.searchsorted([0.5, 1.0, 1.5], graded.xc)])):
        op = assemble(grid, [3.0, 5.0, 0.0], bcs)
        expected = np.asarray(expected, dtype=float)
        assert op.boundary_cell.tolist() == list(range(8))
        assert op.boundary_conductance == pytest.approx(
            grid.dx * expected / (1 + expected * grid.dy[0] / (2 * 5.0)), rel=1e-14)
    assert len(set(np.searchsorted([0.5, 1.0, 1.5], graded.xc))) == 4  # graded: not 2 each


def test_robin_with_a_full_tensor_keeps_the_energy_balance():
    """K_xy ≠ 0 (the cross part one-sided at the Robin walls): each implicit Euler step's
    stored heat equals dt × the boundary heat flow at the new field, to round-off."""
    grid = Grid.uniform(1.0, 0.5, 10, 6)
    bcs = {"left": BC("convective", 50.0, [5.0, 50.0]), "right": BC(),
           "bottom": BC("temperature", 100.0), "top": BC("convective", 0.0, 20.0)}
    solver = TransientSolver(grid, 1e5, [3.0, 2.0, 0.8], bcs, 10.0, 5.0)
    for _ in range(5):
        before = solver.temperature.copy()
        solver.step()
        stored = solver.stored_heat(before)
        assert stored == pytest.approx(5.0 * solver.operator.boundary_heat_flow(
            solver.temperature), rel=1e-10)


@pytest.mark.parametrize("bad, match", [
    ({"kind": "convective", "value": 1.0}, "needs h"),
    ({"kind": "temperature", "value": 1.0, "h": 3.0}, "for a convective side"),
    ({"kind": "convective", "value": 1.0, "h": -1.0}, "h must be"),
    ({"kind": "convective", "value": 1.0, "h": []}, "h must be"),
    ({"kind": "conv", "value": 1.0}, "kind must be one of")])
def test_a_bad_condition_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        BC(**bad)


# ---------------------------------------------------------------- scenes
def _scene(boundary: dict, grid: dict | None = None, end: float = 200.0, **extra) -> Scene:
    data = {"domain": {"lx": 0.4, "ly": 0.2}, "grid": grid or {"nx": 8, "ny": 4},
            "microstructure": {"kind": "uniform", "porosity": 0.13},
            "conductivity": {"provider": "field", "kxx": 26.0, "kyy": 26.0},
            "boundary": boundary, "time": {"dt": 1.0, "end": end, **extra},
            "probes": [{"name": "A", "x": 0.2, "y": 0.1}]}
    return Scene.model_validate(data)


@pytest.mark.parametrize("extra", [{}, {"scheme": "bdf2"}, {"tolerance": 0.01}])
def test_the_maximum_principle_counts_t_infinity_as_a_bound(extra):
    """From 0 K with only a convective side at 80 K: the bounds are [0, 80] K (not [0, 0])
    and they hold in every scheme; the run warms toward T∞ without passing it."""
    scene = _scene({"top": {"kind": "convective", "value": 80.0, "h": [100.0, 400.0]}},
                   **extra)
    result = run_scene(scene, SCENES)
    mp = result["maximum_principle"]
    assert mp["checked"] and mp["bounds_k"] == [0.0, 80.0] and mp["held"]
    assert 0.0 < mp["max_k"] < 80.0 and not result["warnings"]


def test_a_scene_file_with_a_convective_side_and_a_wall_layer(tmp_path):
    text = (SCENES / "baseline_isotropic.toml").read_text()
    text = text.replace("ny = 16", 'ny = 16\ngrade = {side = "bottom", first = 0.002, '
                                   'ratio = 1.4}')
    text += '\n[boundary.top]\nkind = "convective"\nvalue = 20.0\nh = [10.0, 25.0]\n'
    text = text.replace("end = 5000.0", "end = 20.0").replace(
        "times = [500.0, 1000.0, 2000.0, 5000.0]", "times = [10.0, 20.0]")
    (tmp_path / "scene.toml").write_text(text)
    scene, base = load_scene(tmp_path / "scene.toml")
    grid = scene.grid.build(scene.domain.lx, scene.domain.ly)
    assert grid.dy[0] == pytest.approx(0.002) and grid.dy[1] == pytest.approx(0.0028)
    assert scene.boundary["top"].h == [10.0, 25.0]
    result = run_scene(scene, base)
    assert result["maximum_principle"]["held"] and result["maximum_principle"]["bounds_k"] == [
        0.0, 100.0]


@pytest.mark.parametrize("boundary, grid, match", [
    ({"top": {"kind": "convective", "value": 1.0}}, None, "needs its surface conductance"),
    ({"top": {"kind": "flux", "value": 1.0, "h": 2.0}}, None, "only a convective side"),
    ({"top": {"kind": "convective", "value": 1.0, "h": [1.0, -2.0]}}, None, "h: values"),
    ({}, {"nx": 8, "ny": 4, "grade": {"side": "top", "first": 0.06}}, "smaller than the"),
    ({}, {"nx": 8, "ny": 4, "grade": {"side": "top", "first": 1e-4, "ratio": 1.1}},
     "reach only"),
    ({}, {"nx": 8, "ny": 4, "grading_y": 1.1, "grade": {"side": "top", "first": 0.01}},
     "grading_y"),
    ({}, {"nx": 8, "ny": 4, "grade": [{"side": "top", "first": 0.01},
                                      {"side": "bottom", "first": 0.01}]}, "one side per axis"),
])
def test_a_bad_scene_is_refused_naming_the_field(boundary, grid, match):
    with pytest.raises(ValueError, match=match):
        _scene(boundary, grid)


# ---------------------------------------------------------------- the wall-graded grid
def test_a_wall_layer_grows_by_its_ratio_into_an_even_rest():
    w = wall_layer(0.5077, 16, 0.002, 1.4)
    assert w.sum() == pytest.approx(0.5077, rel=1e-15) and w[0] == pytest.approx(0.002)
    assert np.all(np.diff(w) >= -1e-15) and np.max(w[1:] / w[:-1]) <= 1.4 + 1e-12
    assert np.ptp(w[-5:]) < 1e-15  # the rest is even
    grid = _scene({}, {"nx": 8, "ny": 4, "grade": {"side": "left", "first": 0.01,
                                                   "ratio": 1.5}}).grid.build(0.4, 0.2)
    assert grid.dx[0] == pytest.approx(0.01) and grid.dx[::-1][0] > grid.dx[0]


def test_sub_regions_map_onto_graded_cells_by_their_centres():
    """1 × 2 sub-regions (bottom η = 0.1, top 0.2) on a grid graded to the bottom: a cell is
    in the top sub-region exactly when its centre is above mid-height."""
    scene = _scene({}, {"nx": 2, "ny": 6, "grade": {"side": "bottom", "first": 0.005,
                                                    "ratio": 1.8}})
    grid = scene.grid.build(0.4, 0.2)
    micro = microstructure_of(scene.microstructure.model_copy(update={
        "kind": "subregions", "porosity": [[0.1], [0.2]], "fabric": 0.0}), grid, 100.0, SCENES)
    _, y = grid.centres()
    assert micro.porosity == pytest.approx(np.where(y > 0.1, 0.2, 0.1))
    # 5 of the 6 rows lie in the bottom sub-region (3 on a uniform grid); the fifth row,
    # 0.059–0.112 m, straddles the border and takes the bottom's value whole
    assert np.sum(y < 0.1) == 10 and grid.y_faces[4] < 0.1 < grid.y_faces[5]


# Near the validation scene's material: K = 26 W/(mK), ρc_p = 230 550 J/(m³K) (α = 1.13e-4
# m²/s, √(αt) = 10.6 mm at 1 s), a 0.5077 m deep column from 0 K, bottom held at 100 K: at
# t = 1 s it is a half-space (depth/√(αt) ≈ 48), T = 100 erfc(y/(2√(αt))).
K_DEEP, RC_DEEP, DEPTH = 26.0, 230550.0, 0.5077


def _erfc_errors(dy, t: float = 1.0, dt: float = 1e-3) -> tuple[float, float]:
    """(max over cell centres of |T − T_exact| in K, relative error of the heat taken up)
    at t; BDF2 at dt = 1 ms, whose time error (1e-5 K) is far below the grid's."""
    grid = Grid.from_widths([0.1], dy)
    bcs = {"left": BC(), "right": BC(), "bottom": BC("temperature", 100.0), "top": BC()}
    solver = TransientSolver(grid, RC_DEEP, [K_DEEP, K_DEEP, 0.0], bcs, 0.0, dt, "bdf2")
    solver.march(int(round(t / dt)))
    _, y = grid.centres()
    alpha = K_DEEP / RC_DEEP
    exact = semi_infinite_temperature(y, t, alpha)
    heat = float(np.sum(grid.dy * solver.temperature))
    heat_exact = 100.0 * 2 * math.sqrt(alpha * t / math.pi)
    return float(np.abs(solver.temperature - exact).max()), heat / heat_exact - 1


def test_the_graded_grid_converges_on_the_erfc_boundary_layer():
    """Each level halves the first cell, takes the ratio's square root and doubles the cells
    (each cell split in two, geometrically): the error at t = 1 s falls at least first order
    in the first cell size — measured 1.72, 1.94, 1.96, second order as the scheme's."""
    levels = [(0.004 / 2**m, 1.4 ** (0.5**m), 16 * 2**m) for m in range(4)]
    errors = [_erfc_errors(wall_layer(DEPTH, n, first, ratio))[0]
              for first, ratio, n in levels]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert min(orders) >= 1.5, (errors, orders)
    assert errors[-1] < 0.02


def test_a_wall_layer_of_the_same_cell_count_takes_up_the_first_second():
    """16 cells either way: the uniform 31.7 mm first cell misses 47 % of the heat taken up
    in the first second and is 10 K off; a layer from 2 mm (ratio 1.4) is within 1.5 % and
    0.42 K — the same cells and matrix band, so the same cost per step."""
    uniform = _erfc_errors(np.full(16, DEPTH / 16))
    graded = _erfc_errors(wall_layer(DEPTH, 16, 0.002, 1.4))
    assert uniform[0] > 5.0 and uniform[1] < -0.4
    assert graded[0] < 0.05 * uniform[0] and abs(graded[1]) < 0.02
