"""Cell means of the DEM on the FVM grid, and the probe and profile cells of the scene."""
import numpy as np
import pytest

from grainheat.clients.fvm.grid import Grid
from grainheat.clients.scenes.validation.sampling import CellSampler, nearest_index
from grainheat.clients.scenes.validation.scene import profile_cells


def test_cell_means_of_a_linear_field_and_the_probe_and_profile_cells():
    """Four disks about each cell centre in two opposite pairs of weights 1 and 3 (so the
    weighted centroid is the centre): the cell mean of T = a + b x + c y is T at the
    centre, exactly; an inactive disk changes nothing;
    the probe cell and the four profiles are the nearest rows and columns (ties: lower)."""
    grid = Grid.uniform(2.0, 0.5, 8, 4)
    xc, yc = np.meshgrid(grid.xc, grid.yc)
    offsets = np.array([[0.05, 0.02], [-0.05, -0.02], [0.05, -0.02], [-0.05, 0.02]])
    x = (np.column_stack([xc.ravel(), yc.ravel()])[:, None, :] + offsets).reshape(-1, 2)
    x = np.vstack([x, [[0.1, 0.1]]])
    weight = np.r_[np.tile([1.0, 1.0, 3.0, 3.0], grid.n), 5.0]
    active = np.r_[np.ones(len(x) - 1, bool), False]
    sampler = CellSampler(x, weight, grid.x_faces, grid.y_faces, active)
    field = sampler.field(3.0 + 5.0 * x[:, 0] - 7.0 * x[:, 1])
    assert field == pytest.approx(3.0 + 5.0 * xc - 7.0 * yc, rel=1e-13)
    values = np.arange(len(x), dtype=float)
    cell = grid.nearest_cell(1.0, 0.4)  # x = 1.0 is a face: the tie goes to column 3
    assert cell == 3 * 8 + 3
    w4 = np.array([1.0, 1.0, 3.0, 3.0])
    assert sampler.field(values)[3, 3] == pytest.approx(
        values[4 * cell:4 * cell + 4] @ w4 / w4.sum())
    probes = {"A": (1.0, 0.4), "B": (0.08, 0.4)}
    prof = profile_cells(grid, probes, 0.5)
    assert prof["vertical_A"][1].tolist() == [3] * 4
    assert prof["vertical_B"][1].tolist() == [0] * 4
    assert prof["horizontal_mid"][0].tolist() == [1] * 8  # y = 0.25 is a face: row 1
    assert prof["horizontal_AB"][0].tolist() == [3] * 8
    assert nearest_index(np.array([0.0, 1.0]), 0.5) == 0
    assert sampler.mean(values) == pytest.approx(values[:-1] @ weight[:-1] / weight[:-1].sum())
