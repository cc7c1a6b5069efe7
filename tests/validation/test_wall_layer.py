"""The wall layer's resistance (clients/scenes/validation/wall_layer.py) on a lattice whose
answer is known by hand.

N rows × M columns of equal disks (radius r) at spacing a < 2r between two flat walls held at
1 K and 0 K, the centre-to-wall distance h < r. Eq. 11 gives G = k c/a per disk–disk contact
(c = 2√(r² − a²/4)) and G_w = k 2√(r² − h²)/h per wall contact, so per unit wall area the
network's resistance is a (2/G_w + (N − 1)/G), the whole box's R_net. A row i (from 0 at the
bottom) sits at T_i = 1 − q'' (a/G_w + i a/G).

* With the bulk network's K = G (per metre of depth; one vertical contact per cell a²): the
  continuum's resistance is ((N − 1) a + 2h)/G, so R_ex = 2 (a/G_w − h/G), and up to any row
  the layer's R is a/G_w + i a/G − (h + i a)/G = a/G_w − h/G, whatever the row.
* With Eq. 17 over the sub-regions of the box (the wall gaps inside them): K_yy = G (N − 1) a/H
  (H = (N − 1) a + 2h), so R_ex = a (2/G_w + (N − 1)/G) − H²/(G (N − 1) a).

The FVM is exact for a layered box, so both hold to round-off on any grid, graded or not.
"""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid, aligned_wall_layer
from grainheat.clients.fvm.grid import wall_layer as graded_widths
from grainheat.clients.scenes.validation.scene import (
    ValidationSettings,
    grid_spec,
    probe_points,
    probe_window_cells,
)
from grainheat.clients.scenes.validation.wall_layer import (
    network_vertical_solve,
    subregion_cells,
    wall_layer,
)
from grainheat.services.rve.homogenize import contact_pairs
from grainheat.services.rve.subregions import homogenize_subregions

K, R, A, H_WALL = 100.0, 0.005, 0.009, 0.0048  # W/(m·K), m, m, m (h > a/2: R_wall > 0)
ROWS, COLUMNS = 9, 20  # odd rows: the sub-regions' mid-height falls between contact rows
ROUND_OFF = 1e-9  # relative: sparse direct solves of ~200 unknowns


def _lattice(h_wall: float = H_WALL):
    i, j = np.meshgrid(np.arange(COLUMNS), np.arange(ROWS), indexing="xy")
    x = np.column_stack([(i.ravel() + 0.5) * A, h_wall + j.ravel() * A])
    r = np.full(len(x), R)
    height = (ROWS - 1) * A + 2 * h_wall
    walls = np.array([0.0, COLUMNS * A, 0.0, height])
    candidates = np.column_stack(np.triu_indices(len(x), 1))
    return x, r, walls, contact_pairs(x, r, candidates)


def _g():
    return K * 2 * np.sqrt(R**2 - (A / 2) ** 2) / A


def _g_wall(h_wall: float = H_WALL):
    return K * 2 * np.sqrt(R**2 - h_wall**2) / h_wall


def _grids(width: float, height: float):
    yield Grid.uniform(width, height, 20, 6)
    cell = height / 6
    k, m = aligned_wall_layer(cell, 0.002, 1.3)
    dy = np.concatenate([graded_widths(k * cell, m, 0.002, 1.3), np.full(6 - k, cell)])
    yield Grid.from_widths(np.full(20, width / 20), dy)


@pytest.mark.parametrize("graded", [False, True])
def test_the_lattice_against_its_bulk_k_gives_the_hand_resistance(graded):
    """K = G everywhere: R_ex = 2 (a/G_w − h/G) and the heated wall's layer a/G_w − h/G, the
    same up to any row (here the band two diameters in, rows 1 and 2)."""
    x, r, walls, pairs = _lattice()
    grid = list(_grids(walls[1], walls[3]))[graded]
    k_cells = np.tile([_g(), _g(), 0.0], (grid.n, 1))
    layer = wall_layer(x, r, walls, pairs, K, grid, k_cells, depth=4 * R, columns=10)
    by_hand = A / _g_wall() - H_WALL / _g()
    assert by_hand > 0
    assert layer.excess_resistance == pytest.approx(2 * by_hand, rel=ROUND_OFF)
    assert layer.layer_resistance == pytest.approx(by_hand, rel=ROUND_OFF)
    assert layer.column_layer == pytest.approx([by_hand] * 10, rel=ROUND_OFF)
    assert layer.conductance == pytest.approx(1 / by_hand, rel=ROUND_OFF)
    assert layer.wall_contact_conductance[0] == pytest.approx(COLUMNS * _g_wall() / walls[1])


def test_a_wall_on_the_lattice_mirror_plane_adds_nothing():
    """h = a/2: the wall contact is half a disk–disk contact (G_w = 2G), the wall a mirror
    plane of the lattice, and against the bulk K nothing is left: R = 0, the wall held."""
    x, r, walls, pairs = _lattice(A / 2)
    grid = Grid.uniform(walls[1], walls[3], 20, 6)
    k_cells = np.tile([_g(), _g(), 0.0], (grid.n, 1))
    layer = wall_layer(x, r, walls, pairs, K, grid, k_cells, depth=4 * R)
    assert abs(layer.excess_resistance) < ROUND_OFF * A / _g()
    assert abs(layer.layer_resistance) < ROUND_OFF * A / _g()


def test_against_eq17_of_the_sub_regions_the_wall_gaps_dilute_k():
    """Eq. 17 over the box's 2 × 10 sub-regions (wall gaps included) gives K_yy = G (N−1) a/H
    and the whole box's excess a (2/G_w + (N − 1)/G) − H²/(G (N − 1) a)."""
    x, r, walls, pairs = _lattice()
    height = walls[3]
    maps = homogenize_subregions(x, r, pairs, tuple(walls), 2, 10)
    k_yy = _g() * (ROWS - 1) * A / height
    assert K * maps.conductivity[..., 1] == pytest.approx(np.full((2, 10), k_yy),
                                                          rel=ROUND_OFF)
    for grid in _grids(walls[1], height):
        k_cells = K * subregion_cells(grid, np.asarray(maps.conductivity))
        layer = wall_layer(x, r, walls, pairs, K, grid, k_cells, depth=4 * R)
        network = A * (2 / _g_wall() + (ROWS - 1) / _g())
        assert layer.excess_resistance == pytest.approx(
            network - height**2 / (_g() * (ROWS - 1) * A), rel=ROUND_OFF)


def test_the_network_solve_is_the_series_of_its_contacts():
    """Row i at 1 − q'' (a/G_w + i a/G), the wall's flow per column 1/(2/G_w + (N−1)/G)."""
    x, r, walls, pairs = _lattice()
    t, graph = network_vertical_solve(x, r, walls, pairs, K)
    per_column = 1 / (2 / _g_wall() + (ROWS - 1) / _g())
    rows = np.rint((x[:, 1] - H_WALL) / A).astype(int)
    expected = 1 - per_column * (1 / _g_wall() + rows / _g())
    assert t == pytest.approx(expected, rel=ROUND_OFF, abs=ROUND_OFF)


def test_the_graded_scene_grid_keeps_the_probe_windows_physical_squares():
    """On the paper's box the validation grid replaces the bottom cells only: A's and B's
    3 × 3 windows cover the same squares as on the uniform 80 × 16 grid (the windows are by
    cell index, the cells above the layer are the same)."""
    w, h = 2.5384, 0.5077

    def squares(settings):
        grid = grid_spec(w, h, settings).build(w, h)
        out = []
        for p in probe_points(w, h, settings).values():
            cells = probe_window_cells(grid, grid.nearest_cell(*p), settings.probe_window)
            i, j = cells % grid.nx, cells // grid.nx
            out.append([grid.x_faces[i.min()], grid.x_faces[i.max() + 1],
                        grid.y_faces[j.min()], grid.y_faces[j.max() + 1]])
        return grid, np.array(out)

    graded, on_graded = squares(ValidationSettings(nx=80, ny=16))
    uniform, on_uniform = squares(ValidationSettings(nx=80, ny=16, grade_first=None))
    assert graded.ny > uniform.ny and graded.dy[0] < uniform.dy[0] / 3
    np.testing.assert_allclose(on_graded, on_uniform, rtol=0, atol=1e-12)
